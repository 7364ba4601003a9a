// SVO bricks of depth u_level (radiance filter for the leaves, mipmap filter above): each occupied node
// gathers the values of its 26 same-depth neighbours and writes its 27 texels,
//   texel(a,b,c) = sum over the cells sharing the point q + (a,b,c)/2 of value * w(a) w(b) w(c),
//   w = (1/2, 1, 1/2), missing cells 0 -- svo_reference.py's brick rule (= dense trilinear at that point).
// A gather, not a scatter: every texel has one writer, no atomics, and shared border texels come out
// identical in the bricks that share them. Neighbours are found exactly (diagonals included, unlike a
// 3-pass face exchange) by climbing to the lowest common ancestor and descending again; the climb is shared
// by all 26 directions (the ancestor chain is kept).
#define SVO_BUILD
#include "structures/svo.glsl"
layout(local_size_x = 64) in;
#ifdef SVO_FACES
// Directional voxels: per face, 2x2x2 texels at the cell points q + 1/4 and q + 3/4 per axis (shaders/structures/
// svo.glsl): texel 0 = 1/4 cell -1 + 3/4 cell 0, texel 1 = 3/4 cell 0 + 1/4 cell +1 per axis (the dense mip
// chain's trilinear value there), each face from its own values in its own block of the pool.
layout(rgba16f, binding = 1) uniform readonly image3D u_node_faces;  // svo_node_face_texel
#else
layout(std430, binding = 6) readonly buffer NodeValues { vec4 node_values[]; };
#endif
layout(rgba16f, binding = 0) uniform writeonly image3D u_bricks;
uniform uint u_offset;
uniform uint u_count;
uniform int u_level;
#ifdef SVO_NODE_LIST
// Static/dynamic segregation (vbct/structures/svo/segregation.py): only the listed nodes of depth u_level
// (svo_select.comp), instead of the level's range from u_offset.
layout(std430, binding = 7) readonly buffer NodeList { uint node_list[]; };
uniform uint u_list_base;
#define SVO_THREAD_NODE(i) node_list[u_list_base + (i)]
#else
#define SVO_THREAD_NODE(i) (u_offset + (i))
#endif

#define SVO_NO_BRICK 0xFFFFFFFFu
#ifdef SVO_BRICK_TABLE
// The level table (svo_level_table.comp, current for this frame's tree): a neighbour's node at depth min(d, K)
// in one load, then down to d, instead of a descent from the lowest common ancestor per direction.
layout(std430, binding = 5) readonly buffer LevelNodes { uint level_nodes[]; };
uniform int u_table_depth;

uint table_node(ivec3 t, int d) {
    int k = min(d, u_table_depth);
    uint node = level_nodes[svo_level_cell(k, t >> (d - k))];
    for (; k < d && node != SVO_NO_NODE; ++k) {
        uint cw = node_child[node];
        ivec3 o = (t >> (d - k - 1)) & 1;
        uint m = (cw & SVO_PTR) + uint(o.x | (o.y << 1) | (o.z << 2));
        node = (node_child[m] & SVO_OCCUPIED) != 0u ? m : SVO_NO_NODE;
    }
    return node;
}
#endif

// The bricks of the node's 27 same-depth cells (j = 9 (dx+1) + 3 (dy+1) + (dz+1); SVO_NO_BRICK: unoccupied or
// outside): the ancestor chain is kept, each neighbour found by climbing to the lowest common ancestor and
// descending again.
void neighbour_bricks(uint n, uint w, int d, out uint nb[27]) {
    uint anc[11];
    ivec3 q = ivec3(0);
    uint m = n;
    for (int k = d; k > 0; --k) {
        anc[k] = m;
        uint o = (m - 1u) & 7u;
        q |= ivec3(int(o & 1u), int((o >> 1) & 1u), int((o >> 2) & 1u)) << (d - k);
        m = node_parent[m];
    }
    anc[0] = 0u;
    int size = 1 << d;
    for (int j = 0; j < 27; ++j) {
        ivec3 t = q + ivec3(j / 9, (j / 3) % 3, j % 3) - 1;
        nb[j] = SVO_NO_BRICK;
        if (j == 13) { nb[j] = svo_brick(w, d); continue; }
        if (any(lessThan(t, ivec3(0))) || any(greaterThanEqual(t, ivec3(size)))) continue;
#ifdef SVO_BRICK_TABLE
        uint found_node = table_node(t, d);
        if (found_node != SVO_NO_NODE) nb[j] = svo_brick(node_child[found_node], d);
        continue;
#endif
        ivec3 x = t ^ q;
        int up = findMSB(x.x | x.y | x.z) + 1;  // levels up to the lowest common ancestor
        uint node = anc[d - up];
        bool found = true;
        for (int k = d - up; k < d; ++k) {
            int shift = d - k - 1;
            ivec3 o = (t >> shift) & 1;
            uint cw = node_child[node];
            if ((cw & SVO_OCCUPIED) == 0u) { found = false; break; }
            node = (cw & SVO_PTR) + uint(o.x | (o.y << 1) | (o.z << 2));
        }
        if (!found) continue;
        uint tw = node_child[node];
        if ((tw & SVO_OCCUPIED) != 0u) nb[j] = svo_brick(tw, d);
    }
}

#ifdef SVO_FACES
void main() {
    uint i = svo_thread_index(64u);
    if (i >= u_count) return;
    uint n = SVO_THREAD_NODE(i);
    uint w = node_child[n];
    if ((w & SVO_OCCUPIED) == 0u) return;
    uint nb[27];
    neighbour_bricks(n, w, u_level, nb);
    ivec3 origin = svo_brick_origin(svo_brick(w, u_level));
    for (int f = 0; f < 6; ++f) {
        vec4 v[27];
        for (int j = 0; j < 27; ++j) {
            v[j] = nb[j] != SVO_NO_BRICK ? imageLoad(u_node_faces, svo_node_face_texel(nb[j], f)) : vec4(0.0);
        }
        // Separable, constant indices only (the arrays stay in registers): z, then y, then x.
        vec4 uz[18];  // [x][y][c]
        for (int r = 0; r < 9; ++r) {
            uz[2 * r] = 0.25 * v[3 * r] + 0.75 * v[3 * r + 1];
            uz[2 * r + 1] = 0.75 * v[3 * r + 1] + 0.25 * v[3 * r + 2];
        }
        vec4 uy[12];  // [x][b][c]
        for (int x = 0; x < 3; ++x)
            for (int c = 0; c < 2; ++c) {
                uy[4 * x + c] = 0.25 * uz[6 * x + c] + 0.75 * uz[6 * x + 2 + c];
                uy[4 * x + 2 + c] = 0.75 * uz[6 * x + 2 + c] + 0.25 * uz[6 * x + 4 + c];
            }
        ivec3 at = origin + svo_face_offset(f);
        for (int b = 0; b < 2; ++b)
            for (int c = 0; c < 2; ++c) {
                int r = 2 * b + c;
                imageStore(u_bricks, at + ivec3(0, b, c), 0.25 * uy[r] + 0.75 * uy[4 + r]);
                imageStore(u_bricks, at + ivec3(1, b, c), 0.75 * uy[4 + r] + 0.25 * uy[8 + r]);
            }
    }
}
#else
void main() {
    uint i = svo_thread_index(64u);
    if (i >= u_count) return;
    uint n = SVO_THREAD_NODE(i);
    uint w = node_child[n];
    if ((w & SVO_OCCUPIED) == 0u) return;
    int d = u_level;
    uint nb[27];
    neighbour_bricks(n, w, d, nb);
    vec4 v[27];
    for (int j = 0; j < 27; ++j) v[j] = nb[j] != SVO_NO_BRICK ? node_values[nb[j]] : vec4(0.0);
    ivec3 origin = svo_brick_origin(svo_brick(w, d));
    // Separable: texel index 0 = (cell -1 + cell 0) / 2, 1 = cell 0, 2 = (cell 0 + cell +1) / 2 per axis
    // (constant indices only, so the arrays stay in registers).
    vec4 uz[27];
    for (int x = 0; x < 3; ++x)
        for (int y = 0; y < 3; ++y) {
            int r = x * 9 + y * 3;
            vec4 v0 = v[r], v1 = v[r + 1], v2 = v[r + 2];
            uz[r] = 0.5 * (v0 + v1); uz[r + 1] = v1; uz[r + 2] = 0.5 * (v1 + v2);
        }
    vec4 uy[27];
    for (int x = 0; x < 3; ++x)
        for (int c = 0; c < 3; ++c) {
            int r = x * 9 + c;
            vec4 v0 = uz[r], v1 = uz[r + 3], v2 = uz[r + 6];
            uy[r] = 0.5 * (v0 + v1); uy[r + 3] = v1; uy[r + 6] = 0.5 * (v1 + v2);
        }
    for (int b = 0; b < 3; ++b)
        for (int c = 0; c < 3; ++c) {
            int r = b * 3 + c;
            vec4 v0 = uy[r], v1 = uy[r + 9], v2 = uy[r + 18];
            imageStore(u_bricks, origin + ivec3(0, b, c), 0.5 * (v0 + v1));
            imageStore(u_bricks, origin + ivec3(1, b, c), v1);
            imageStore(u_bricks, origin + ivec3(2, b, c), 0.5 * (v1 + v2));
        }
}
#endif
