// SVO construction, allocation of one level by an exclusive prefix sum over its nodes' occupied flags (pool
// order = Morton order, so ranks give the reference's Morton-ordered chunk allocation without a sort, and
// without atomics or locks: barriers inside a work group only, which llvmpipe and SIMT GPUs both honour).
//   SCAN_PHASE 0: per block of 1024 nodes, the number occupied -> block_sums[block]
//   SCAN_PHASE 1: one work group turns block_sums into exclusive block offsets; the total -> level_occupied
//   SCAN_PHASE 2: each occupied node gets rank = block offset + rank in block and is initialised:
//                 interior: child pointer 1 + 8 * (u_chunk_base + rank), its 8 new children zeroed;
//                 leaf: leaf index = rank.
#define SVO_BUILD
#include "structures/svo.glsl"
layout(local_size_x = 256) in;
layout(std430, binding = 6) buffer BlockSums { uint block_sums[]; };
layout(std430, binding = 7) buffer LevelOccupied { uint level_occupied[]; };
uniform uint u_offset;      // first node of the level
uniform uint u_count;       // nodes in the level
uniform uint u_blocks;      // blocks of 1024 nodes
uniform uint u_chunk_base;  // first chunk owned by this level
uniform int u_is_leaf;
uniform int u_result;       // level_occupied slot for the total

shared uint s_sum[256];

// Inclusive scan of s_sum (Hillis-Steele); returns this thread's exclusive prefix and the group total.
uint group_scan(uint value, out uint total) {
    uint t = gl_LocalInvocationIndex;
    s_sum[t] = value;
    barrier();
    for (uint step = 1u; step < 256u; step <<= 1) {
        uint add = t >= step ? s_sum[t - step] : 0u;
        barrier();
        s_sum[t] += add;
        barrier();
    }
    total = s_sum[255];
    uint exclusive = s_sum[t] - value;
    barrier();
    return exclusive;
}

bool occupied(uint i) { return i < u_count && (node_child[u_offset + i] & SVO_OCCUPIED) != 0u; }

void main() {
    uint t = gl_LocalInvocationIndex;
#if SCAN_PHASE == 0
    uint base = gl_WorkGroupID.x * 1024u + t * 4u;
    uint n = 0u;
    for (uint k = 0u; k < 4u; ++k) n += occupied(base + k) ? 1u : 0u;
    uint total;
    group_scan(n, total);
    if (t == 0u) block_sums[gl_WorkGroupID.x] = total;
#elif SCAN_PHASE == 1
    uint per = (u_blocks + 255u) / 256u;
    uint first = t * per;
    uint n = 0u;
    for (uint k = 0u; k < per; ++k) if (first + k < u_blocks) n += block_sums[first + k];
    uint total;
    uint running = group_scan(n, total);
    for (uint k = 0u; k < per; ++k) {
        if (first + k < u_blocks) {
            uint v = block_sums[first + k];
            block_sums[first + k] = running;
            running += v;
        }
    }
    if (t == 0u) level_occupied[u_result] = total;
#else
    uint base = gl_WorkGroupID.x * 1024u + t * 4u;
    uint n = 0u;
    for (uint k = 0u; k < 4u; ++k) n += occupied(base + k) ? 1u : 0u;
    uint total;
    uint rank = block_sums[gl_WorkGroupID.x] + group_scan(n, total);
    for (uint k = 0u; k < 4u; ++k) {
        if (!occupied(base + k)) continue;
        uint node = u_offset + base + k;
        if (u_is_leaf != 0) {
            node_child[node] = SVO_OCCUPIED | rank;
        } else {
            uint first_child = 1u + 8u * (u_chunk_base + rank);
            node_child[node] = SVO_OCCUPIED | first_child;
            for (uint c = 0u; c < 8u; ++c) node_child[first_child + c] = 0u;
        }
        ++rank;
    }
#endif
}
