// SVO static/dynamic segregation (vbct/structures/svo/segregation.py): each node's cell at its depth, packed
// 10 bits per axis like the fragment positions, for the static pool once, level by level top-down: an occupied
// node at depth u_level writes its 8 children's cells (2 cell + offset). Dynamic chunks get theirs when they
// are allocated (svo_dynamic_insert.comp), so the affected-node selection (svo_select.comp) reads one word a node.
#define SVO_BUILD
#include "structures/svo.glsl"
layout(local_size_x = 256) in;
layout(std430, binding = 0) buffer NodeCell { uint node_cell[]; };
uniform uint u_offset;  // first node of the level
uniform uint u_count;

void main() {
    uint i = svo_thread_index(256u);
    if (i >= u_count) return;
    uint n = u_offset + i;
    uint w = node_child[n];
    if ((w & SVO_OCCUPIED) == 0u) return;
    uint c = w & SVO_PTR;
    uint p = node_cell[n];
    uvec3 cell = uvec3(p >> 20, p >> 10, p) & 0x3FFu;
    for (uint k = 0u; k < 8u; ++k) {
        uvec3 q = 2u * cell + uvec3(k & 1u, (k >> 1) & 1u, k >> 2);
        node_cell[c + k] = (q.x << 20) | (q.y << 10) | q.z;
    }
}
