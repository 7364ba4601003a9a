// SVO static/dynamic segregation (vbct/structures/svo/segregation.py): the affected nodes of one depth, as two
// node lists (bit 0: its value changes -- re-inject a leaf, re-mip an interior node; bit 1: its brick changes --
// the values of it or of one of its 26 neighbours). List order is the atomics': each listed node is one
// thread's work, whatever the order.
//
// SVO_SELECT_CELLS (an update): one thread per marked cell of the depth (vbct/structures/svo/affected.py
// ``marked_cells``: the cell packed 10 bits per axis, its two bits above), descending from the root through the
// child words to the cell's node, listed when occupied: the work follows the marked cells, not the pool's
// nodes. Otherwise (first build, a light changed): every occupied node of a range of the depth's nodes.
#define SVO_BUILD
#include "structures/svo.glsl"
layout(local_size_x = 256) in;
layout(std430, binding = 1) buffer SelectCount { uint select_count[]; };  // per depth: [2 d] values, [2 d + 1] bricks
layout(std430, binding = 6) writeonly buffer ValueList { uint value_list[]; };
layout(std430, binding = 7) writeonly buffer BrickList { uint brick_list[]; };
#ifdef SVO_SELECT_CELLS
layout(std430, binding = 0) readonly buffer MarkedCells { uint marked_cells[]; };
uniform uint u_root;       // the root node
#endif
uniform uint u_first;      // first node of the range / first marked cell of the depth
uniform uint u_count;      // nodes in the range / marked cells of the depth
uniform uint u_list_base;  // the depth's segment of both lists
uniform int u_level;

void main() {
    uint i = svo_thread_index(256u);
    if (i >= u_count) return;
#ifdef SVO_SELECT_CELLS
    uint e = marked_cells[u_first + i];
    uvec3 cell = uvec3(e >> 20, e >> 10, e) & 0x3FFu;
    uint m = e >> 30;
    uint n = u_root;
    for (int l = u_level - 1; l >= 0; --l) {  // an interior node's word: occupied bit, first of its 8 children
        uint w = node_child[n];
        if ((w & SVO_OCCUPIED) == 0u) return;
        uvec3 b = (cell >> uint(l)) & 1u;
        n = (w & SVO_PTR) + (b.x | (b.y << 1) | (b.z << 2));
    }
#else
    uint n = u_first + i;
    uint m = 3u;
#endif
    if ((node_child[n] & SVO_OCCUPIED) == 0u) return;
    if ((m & 1u) != 0u) value_list[u_list_base + atomicAdd(select_count[2 * u_level], 1u)] = n;
    if ((m & 2u) != 0u) brick_list[u_list_base + atomicAdd(select_count[2 * u_level + 1], 1u)] = n;
}
