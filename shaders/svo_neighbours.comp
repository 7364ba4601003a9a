// SVO neighbour finding for depth u_level (>= 1), top-down (the parent level is done first): the face
// neighbour of a node is a sibling in its own chunk, or the matching child of its parent's neighbour in the
// same direction. Null (0) where that cell is empty or outside the grid; unoccupied nodes get all-null.
// Order X+ X- Y+ Y- Z+ Z-, one array per direction (keeps every binding under llvmpipe's 128 MiB cap).
#define SVO_BUILD
#include "structures/svo.glsl"
layout(local_size_x = 256) in;
layout(std430, binding = 0) buffer NeighbourXp { uint nb_xp[]; };
layout(std430, binding = 1) buffer NeighbourXm { uint nb_xm[]; };
layout(std430, binding = 2) buffer NeighbourYp { uint nb_yp[]; };
layout(std430, binding = 5) buffer NeighbourYm { uint nb_ym[]; };
layout(std430, binding = 6) buffer NeighbourZp { uint nb_zp[]; };
layout(std430, binding = 7) buffer NeighbourZm { uint nb_zm[]; };
uniform uint u_offset;
uniform uint u_count;

uint neighbour_of(uint k, uint n) {
    switch (k) {
        case 0u: return nb_xp[n];
        case 1u: return nb_xm[n];
        case 2u: return nb_yp[n];
        case 3u: return nb_ym[n];
        case 4u: return nb_zp[n];
        default: return nb_zm[n];
    }
}

void main() {
    uint i = svo_thread_index(256u);
    if (i >= u_count) return;
    uint n = u_offset + i;
    uint result[6] = uint[6](0u, 0u, 0u, 0u, 0u, 0u);
    if ((node_child[n] & SVO_OCCUPIED) != 0u) {
        uint o = (n - 1u) & 7u;
        uint chunk = n - o;
        uint parent = node_parent[n];
        for (uint k = 0u; k < 6u; ++k) {
            uint bit = 1u << (k >> 1);
            bool plus = (k & 1u) == 0u;
            bool inside = plus ? (o & bit) == 0u : (o & bit) != 0u;
            uint m = 0u;
            if (inside) {
                m = chunk + (o ^ bit);
            } else {
                uint pn = neighbour_of(k, parent);  // 0 for the root's children: outside the grid
                if (pn != 0u) m = (node_child[pn] & SVO_PTR) + (o ^ bit);
            }
            if (m != 0u && (node_child[m] & SVO_OCCUPIED) != 0u) result[k] = m;
        }
    }
    nb_xp[n] = result[0]; nb_xm[n] = result[1]; nb_yp[n] = result[2];
    nb_ym[n] = result[3]; nb_zp[n] = result[4]; nb_zm[n] = result[5];
}
