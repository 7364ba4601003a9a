// SVO static/dynamic segregation (vbct/structures/svo/segregation.py): the dynamic fragments inserted into the
// kept static octree at depth u_level, in two passes per level (SVO_INSERT_PHASE), without locks:
//   0 (flag): each fragment steps from its node at u_level - 1 to its cell's node and marks it with one
//     atomicCompSwap 0 -> SVO_MARKED (an unoccupied static node, or a node of a dynamic chunk); occupied nodes
//     are left as they are;
//   1 (allocate): of the fragments on a marked node, the one whose atomicCompSwap SVO_MARKED -> SVO_CLAIMED
//     wins allocates: interior depths a chunk of 8 nodes from the dynamic region after the static nodes (parent
//     pointers and cells of the 8 children set), the leaf depth a leaf index after the static leaves. The others
//     return: nobody waits on another invocation (no spinning, so llvmpipe's SIMD lanes cannot deadlock).
// Allocation order is whatever the atomics give: dynamic nodes are compared with a rebuild by position.
// Past the reserved room the winner records an overflow and the caller rebuilds with more room.
#define SVO_BUILD
#include "structures/svo.glsl"
layout(local_size_x = 256) in;
layout(std430, binding = 0) buffer NodeCell { uint node_cell[]; };  // packed cell at the node's depth
layout(std430, binding = 1) buffer DynamicCount { uint dyn_count[]; };  // [0] chunks, [1] leaves, [2] overflow
layout(std430, binding = 2) readonly buffer FragmentList { uvec4 fragments[]; };
layout(std430, binding = 5) buffer FragmentNode { uint frag_node[]; };
uniform uint u_count;        // fragments in this list
uniform int u_level;         // depth of the nodes marked / allocated, 1 .. D
uniform uint u_first_node;   // first node of the dynamic region (the static node count, 1 + 8 static chunks)
uniform uint u_chunk_cap;    // dynamic chunks reserved
uniform uint u_leaf_base;    // static leaves: dynamic leaf indices follow
uniform uint u_leaf_cap;     // dynamic leaves reserved

#define SVO_MARKED 0xFFFFFFFFu
#define SVO_CLAIMED 0xFFFFFFFEu

uint pack_cell(uvec3 c) { return (c.x << 20) | (c.y << 10) | c.z; }

void main() {
    uint i = svo_thread_index(256u);
    if (i >= u_count) return;
    uint packed_position = fragments[i].x & 0x3FFFFFFFu;
    uvec3 pos = uvec3(packed_position >> 20, packed_position >> 10, packed_position) & 0x3FFu;
#if SVO_INSERT_PHASE == 0
    uint parent = u_level == 1 ? 0u : frag_node[i];
    uvec3 o = (pos >> uint(u_svo_depth - u_level)) & 1u;
    uint node = (node_child[parent] & SVO_PTR) + (o.x | (o.y << 1) | (o.z << 2));
    atomicCompSwap(node_child[node], 0u, SVO_MARKED);
    frag_node[i] = node;
#else
    uint node = frag_node[i];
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
    uvec3 cell = pos >> uint(u_svo_depth - u_level);
    for (uint c = 0u; c < 8u; ++c) {
        node_child[first + c] = 0u;
        node_parent[first + c] = node;
        node_cell[first + c] = pack_cell(2u * cell + uvec3(c & 1u, (c >> 1) & 1u, c >> 2));
    }
    atomicExchange(node_child[node], SVO_OCCUPIED | first);
#endif
}
