// SVO static/dynamic segregation (vbct/structures/svo/segregation.py): the affected nodes of one depth, from a
// range of its nodes (the static level, then its dynamic chunks). Each occupied node reads its cell's byte of
// the level's affected-cell mask (r8ui; bit 0: its value changes -- re-inject a leaf, re-mip an interior node;
// bit 1: its brick changes -- the values of it or of one of its 26 neighbours) and appends itself to the
// matching lists. u_all: every occupied node (first build, a light changed). List order is the atomics': each
// listed node is one thread's work, whatever the order.
#define SVO_BUILD
#include "structures/svo.glsl"
layout(local_size_x = 256) in;
layout(std430, binding = 0) readonly buffer NodeCell { uint node_cell[]; };
layout(std430, binding = 1) buffer SelectCount { uint select_count[]; };  // per depth: [2 d] values, [2 d + 1] bricks
layout(std430, binding = 6) writeonly buffer ValueList { uint value_list[]; };
layout(std430, binding = 7) writeonly buffer BrickList { uint brick_list[]; };
layout(r8ui, binding = 6) uniform readonly uimage3D u_mask;
uniform uint u_first;      // first node of the range
uniform uint u_count;      // nodes in the range
uniform uint u_list_base;  // the depth's segment of both lists
uniform int u_level;
uniform int u_all;

void main() {
    uint i = svo_thread_index(256u);
    if (i >= u_count) return;
    uint n = u_first + i;
    if ((node_child[n] & SVO_OCCUPIED) == 0u) return;
    uint m = 3u;
    if (u_all == 0) {
        uint p = node_cell[n];
        m = imageLoad(u_mask, ivec3(uvec3(p >> 20, p >> 10, p) & 0x3FFu)).r;
    }
    if ((m & 1u) != 0u) value_list[u_list_base + atomicAdd(select_count[2 * u_level], 1u)] = n;
    if ((m & 2u) != 0u) brick_list[u_list_base + atomicAdd(select_count[2 * u_level + 1], 1u)] = n;
}
