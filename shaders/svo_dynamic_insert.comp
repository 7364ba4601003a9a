// SVO static/dynamic segregation (vbct/structures/svo/segregation.py): the dynamic fragments inserted into the
// kept static octree, without locks (SVO_INSERT_PHASE):
//   3 (table, once per static build): per cell of depth u_table_depth (K), the deepest static node on the path
//     from the root to it, with its depth (node | depth << 27): the walk starts there instead of at the root,
//     and ends where a descent from the root ends (below a static node that does not exist, nothing does);
//   2 (walk): each fragment descends through occupied nodes as far as they go, from its cell's table entry, and
//     keeps the deepest node reached with its depth (the sums' pass, svo_leaf_accumulate.comp SVO_DESCEND,
//     continues from there: a fragment whose leaf existed reads it at once). One whose leaf does not exist yet enters its leaf position into a hash set (open
//     addressing, atomicCompSwap per slot: each probe either claims a slot or finds a key, so it is lock-free),
//     and the one that entered it is appended to the pending list with the depth it stopped at: one fragment per
//     new leaf (a mover's fine mesh gives hundreds of records a leaf). After the insertion every fragment
//     reaches its leaf (svo_leaf_accumulate.comp SVO_DESCEND finds it for the sums);
//   then per depth u_level, over the pending fragments only:
//   0 (flag): each steps from its node at u_level - 1 to its cell's node and marks it with one
//     atomicCompSwap 0 -> SVO_MARKED (an unoccupied static node, or a node of a dynamic chunk); occupied nodes
//     are left as they are;
//   1 (allocate): of the fragments on a marked node, the one whose atomicCompSwap SVO_MARKED -> SVO_CLAIMED
//     wins allocates: interior depths a chunk of 8 nodes from the dynamic region after the static nodes (parent
//     pointers of the 8 children set), the leaf depth a leaf index after the static leaves. The others
//     return: nobody waits on another invocation (no spinning, so llvmpipe's SIMD lanes cannot deadlock).
// Allocation order is whatever the atomics give: dynamic nodes are compared with a rebuild by position.
// Past the reserved room the winner records an overflow and the caller rebuilds with more room.
#define SVO_BUILD
#include "structures/svo.glsl"
layout(local_size_x = 256) in;
layout(std430, binding = 1) buffer DynamicCount { uint dyn_count[]; };  // [0] chunks, [1] leaves, [2] overflow,
                                                                       // [3] pending fragments
layout(std430, binding = 6) buffer Pending { uint pending[]; };  // fragment index | stop depth << 27
layout(std430, binding = 7) buffer LeafSet { uint leaf_set[]; };  // walk: leaf position + 1, 0 = free slot
uniform uint u_set_mask;     // hash set slots - 1 (a power of two, at least twice the fragments)
layout(std430, binding = 2) readonly buffer FragmentList { uvec4 fragments[]; };
layout(std430, binding = 5) buffer FragmentNode { uint frag_node[]; };  // node | depth << 27
layout(std430, binding = 0) buffer DescentTable { uint descent_table[]; };  // per depth-K cell: node | depth << 27
uniform int u_table_depth;   // K, at most the leaf depth
uniform uint u_count;        // walk: fragments in this list; flag / allocate: its pending fragments
uniform uint u_pending_base; // this list's first pending entry
uniform int u_level;         // depth of the nodes marked / allocated, 1 .. D
uniform uint u_first_node;   // first node of the dynamic region (the static node count, 1 + 8 static chunks)
uniform uint u_chunk_cap;    // dynamic chunks reserved
uniform uint u_leaf_base;    // static leaves: dynamic leaf indices follow
uniform uint u_leaf_cap;     // dynamic leaves reserved

#define SVO_MARKED 0xFFFFFFFFu
#define SVO_CLAIMED 0xFFFFFFFEu

uvec3 fragment_position(uint i) {
    uint packed_position = fragments[i].x & 0x3FFFFFFFu;
    return uvec3(packed_position >> 20, packed_position >> 10, packed_position) & 0x3FFu;
}

// From `node` at depth `d`, down through occupied nodes towards leaf cell `pos` (as far as they go).
void descend(inout uint node, inout int d, uvec3 pos, int last) {
    for (; d < last; ++d) {
        uvec3 o = (pos >> uint(u_svo_depth - d - 1)) & 1u;
        uint child = (node_child[node] & SVO_PTR) + (o.x | (o.y << 1) | (o.z << 2));
        if ((node_child[child] & SVO_OCCUPIED) == 0u) break;
        node = child;
    }
}

uint table_cell(uvec3 c) {
    uint side = 1u << uint(u_table_depth);
    return c.x + side * (c.y + side * c.z);
}

void main() {
    uint t = svo_thread_index(256u);
    if (t >= u_count) return;
#if SVO_INSERT_PHASE == 3
    uint side = 1u << uint(u_table_depth);
    uvec3 c = uvec3(t % side, (t / side) % side, t / (side * side));
    uint node = 0u;
    int d = 0;
    descend(node, d, c << uint(u_svo_depth - u_table_depth), u_table_depth);
    descent_table[t] = node | (uint(d) << SVO_AT_DEPTH_SHIFT);
    return;
#elif SVO_INSERT_PHASE == 2
    uint i = t;
    uvec3 pos = fragment_position(i);
    uint start = descent_table[table_cell(pos >> uint(u_svo_depth - u_table_depth))];
    uint node = start & SVO_AT_NODE;
    int d = int(start >> SVO_AT_DEPTH_SHIFT);
    descend(node, d, pos, u_svo_depth);  // one test past a path that ended above K
    frag_node[i] = node | (uint(d) << SVO_AT_DEPTH_SHIFT);
    if (d == u_svo_depth) return;
    uint key = ((pos.x << 20) | (pos.y << 10) | pos.z) + 1u;
    // murmur3's finaliser: every key bit reaches the low bits the mask keeps (a plain multiplicative hash's low
    // bits see only z, and the leaves of one mover share a few z: long probe chains).
    uint h = key ^ (key >> 16);
    h *= 0x85ebca6bu;
    h ^= h >> 13;
    h *= 0xc2b2ae35u;
    uint slot = (h ^ (h >> 16)) & u_set_mask;
    for (uint probe = 0u; probe <= u_set_mask; ++probe) {
        // A plain read first: the hundreds of records of one leaf find its key without contending for the slot.
        uint found = leaf_set[slot];
        if (found == 0u) found = atomicCompSwap(leaf_set[slot], 0u, key);
        if (found == key) return;  // another fragment of this leaf entered it
        if (found == 0u) break;
        slot = (slot + 1u) & u_set_mask;
    }
    pending[u_pending_base + atomicAdd(dyn_count[3], 1u)] = i | (uint(d) << 27);
    return;
#else
    uint e = pending[u_pending_base + t];
    uint i = e & 0x7FFFFFFu;
    if (u_level <= int(e >> 27)) return;  // its node at this depth exists
    uvec3 pos = fragment_position(i);
#endif
#if SVO_INSERT_PHASE == 0
    uint parent = frag_node[i] & SVO_AT_NODE;
    uvec3 o = (pos >> uint(u_svo_depth - u_level)) & 1u;
    uint node = (node_child[parent] & SVO_PTR) + (o.x | (o.y << 1) | (o.z << 2));
    if (node_child[node] == 0u) atomicCompSwap(node_child[node], 0u, SVO_MARKED);
    frag_node[i] = node | (uint(u_level) << SVO_AT_DEPTH_SHIFT);
#elif SVO_INSERT_PHASE == 1
    uint node = frag_node[i] & SVO_AT_NODE;
    if (node_child[node] != SVO_MARKED) return;
    if (atomicCompSwap(node_child[node], SVO_MARKED, SVO_CLAIMED) != SVO_MARKED) return;
    if (u_level == u_svo_depth) {
        uint j = atomicAdd(dyn_count[1], 1u);
        if (j >= u_leaf_cap) { atomicOr(dyn_count[2], 1u); atomicExchange(node_child[node], 0u); return; }
        atomicExchange(node_child[node], SVO_OCCUPIED | (u_leaf_base + j));
        return;
    }
    uint k = atomicAdd(dyn_count[0], 1u);
    if (k >= u_chunk_cap) { atomicOr(dyn_count[2], 1u); atomicExchange(node_child[node], 0u); return; }
    uint first = u_first_node + 8u * k;
    for (uint c = 0u; c < 8u; ++c) {
        node_child[first + c] = 0u;
        node_parent[first + c] = node;
    }
    atomicExchange(node_child[node], SVO_OCCUPIED | first);
#endif
}
