// SVO level table (vbct/structures/svo/level_table.py): per depth d = 0 .. K and cell of that depth, the index of
// the occupied node there, or SVO_NO_NODE where the path from the root ends above it. The cone tracer's sampler
// (structures/svo.glsl SVO_TABLE) reads a sample's node at depth min(d, K) in one load instead of climbing and
// descending. One dispatch per depth over a box of its cells, depth after depth: a cell's entry is one step down
// from its parent's (written by the dispatch before).
#define SVO_BUILD
#include "structures/svo.glsl"
layout(local_size_x = 256) in;
layout(std430, binding = 5) buffer LevelNodes { uint level_nodes[]; };
#define SVO_TABLE_BOXES 8
uniform int u_level;                        // d
uniform ivec3 u_box_min[SVO_TABLE_BOXES];   // up to 8 boxes of cells at depth d, in one dispatch
uniform ivec3 u_box_size[SVO_TABLE_BOXES];
uniform uint u_box_end[SVO_TABLE_BOXES];    // cells in boxes 0 .. b (a running sum)
uniform int u_boxes;
uniform uint u_count;                       // cells in all boxes

void main() {
    uint t = svo_thread_index(256u);
    if (t >= u_count) return;
    int b = 0;
    while (b + 1 < u_boxes && t >= u_box_end[b]) ++b;
    t -= b > 0 ? u_box_end[b - 1] : 0u;
    uint sx = uint(u_box_size[b].x), sy = uint(u_box_size[b].y);
    ivec3 c = u_box_min[b] + ivec3(int(t % sx), int((t / sx) % sy), int(t / (sx * sy)));
    uint entry = SVO_NO_NODE;
    if (u_level == 0) {
        if ((node_child[0] & SVO_OCCUPIED) != 0u) entry = 0u;
    } else {
        uint parent = level_nodes[svo_level_cell(u_level - 1, c >> 1)];
        if (parent != SVO_NO_NODE) {
            ivec3 o = c & 1;
            uint child = (node_child[parent] & SVO_PTR) + uint(o.x | (o.y << 1) | (o.z << 2));
            if ((node_child[child] & SVO_OCCUPIED) != 0u) entry = child;
        }
    }
    level_nodes[svo_level_cell(u_level, c)] = entry;
}
