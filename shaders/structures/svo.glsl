// Sparse voxel octree: the node pool layout shared by the build passes (shaders/svo_*.comp, which define
// SVO_BUILD) and the cone tracer's sampler (TraceState / initTraceState / sampleVoxels below).
//
// Node pool (vbct/structures/svo/pool.py; the contract is vbct/structures/svo_reference.py): breadth first,
// Morton order within a level, root at index 0, 8-node chunks (chunk c = nodes 1 + 8c .. 8 + 8c).
//   node_child[n]  bit 31: occupied; bits 0..30: interior node -> first node of its child chunk (0 = none),
//                  leaf (depth D) -> its leaf index (the Morton rank of the leaf among occupied leaves).
//   node_parent[n] chunk owner (root: 0).  Face neighbours live in six more arrays (svo_neighbours.comp).
// Bricks: one 3x3x3 brick per occupied node in a 3D RGBA16F pool; brick index = the chunk index the node
// owns ((child - 1) / 8) for interior nodes, u_svo_leaf_brick_base + leaf index for leaves. Brick b sits at
// texel 3 * (b % cols.x, (b / cols.x) % cols.y, b / (cols.x * cols.y)); texel (a,b,c) is the value at the
// cell point q + (a,b,c)/2, so hardware trilinear filtering between texel centres reproduces the dense mip
// chain's trilinear field inside the cell exactly (see svo_reference.py, "Brick rule").
//
// Storage bindings, all below GL's guaranteed 8 (vbct/gl_limits.py); the pool keeps 3 and 4, the build passes
// reuse the others (each pass binds its buffers before it runs; vbct/structures/svo/kernels.py SSBO_*):
//   0 leaf emission sums | neighbours X+      1 counters | leaf positions | neighbours X-
//   2 fragment list | leaf attributes | neighbours Y+      5 fragment -> node | neighbours Y-
//   6 block sums | leaf albedo sums | node values | neighbours Z+ | probe input
//   7 level totals | leaf normal sums | given leaf values | neighbours Z- | probe output
// SVO_FACES (directional voxels, --voxel-model directional; common/voxel_faces.glsl): six faces per node, face
// f holding the radiance leaving towards e_f. Node values: an rgba16f image, face f of brick b at
// svo_node_face_texel(b, f) (the dense grid's mips, exactly: same rules, same fp16 image stores every level). Bricks: 2x2x2
// texels per face, texel (a,b,c) the face's trilinear field at the cell point q + (1 + 2 (a,b,c)) / 4 (the
// dense mip chain's value there: weights 3/4, 1/4 per axis, missing cells 0). A 3x3x3 brick per face would
// reproduce the dense trilinear field exactly but costs 6 x 216 bytes a node (3.5x the isotropic SVO): 2x2x2
// is 6 x 64. The six faces are blocks of one pool texture, 3 x 2 as in the dense atlas (face_block), a brick
// at the same place in each; a sample clamps half a texel inside its brick, so it never reads another face
// or brick (SVO_EDGE below), and picks its faces by a coordinate offset, never by choosing a sampler.
// Static leaves folded into records (svo_aggregate.comp): uints per record, a multiple of 4 (uvec4 lists).
#define SVO_AGGREGATE_UINTS 24u
#ifdef SVO_FACES
#include "common/voxel_faces.glsl"
#define SVO_BRICK_TEXELS 2
#else
#define SVO_BRICK_TEXELS 3
#endif
#define SVO_OCCUPIED 0x80000000u
#define SVO_PTR 0x7FFFFFFFu
// A node and its depth in one word (svo_dynamic_insert.comp's descent table and fragment nodes): node | depth << 27.
#define SVO_AT_DEPTH_SHIFT 27
#define SVO_AT_NODE 0x7FFFFFFu

#ifdef SVO_BUILD
#define SVO_POOL_QUALIFIER coherent
#else
#define SVO_POOL_QUALIFIER readonly
#endif
layout(std430, binding = 3) SVO_POOL_QUALIFIER buffer SvoNodeChild { uint node_child[]; };
layout(std430, binding = 4) SVO_POOL_QUALIFIER buffer SvoNodeParent { uint node_parent[]; };

uniform int u_svo_depth;               // D: leaves are 2^D per axis
uniform uint u_svo_leaf_brick_base;    // number of interior occupied nodes (= chunks); leaf bricks follow
uniform ivec2 u_svo_brick_cols;        // bricks per row and per slice of the brick pool

// The level table (svo_level_table.comp; the tracer's SVO_TABLE): depth d's cells follow depths 0 .. d - 1
// ((8^d - 1) / 7 entries), x fastest.
#define SVO_NO_NODE 0xFFFFFFFFu
uint svo_level_cell(int depth, ivec3 c) {
    return ((1u << uint(3 * depth)) - 1u) / 7u + uint(c.x) + (uint(c.y) << uint(depth)) + (uint(c.z) << uint(2 * depth));
}

uint svo_brick(uint word, int depth) {
    uint p = word & SVO_PTR;
    return depth < u_svo_depth ? (p - 1u) >> 3 : u_svo_leaf_brick_base + p;
}

ivec3 svo_brick_origin(uint b) {
    uint cx = uint(u_svo_brick_cols.x), cy = uint(u_svo_brick_cols.y);
    return SVO_BRICK_TEXELS * ivec3(int(b % cx), int((b / cx) % cy), int(b / (cx * cy)));
}

#ifdef SVO_FACES
// Face f's block in the brick pool, in texels (3 x 2 blocks of cols.x x cols.y x cols.z bricks).
ivec3 svo_face_offset(int f) {
    return face_block(f) * SVO_BRICK_TEXELS * ivec3(u_svo_brick_cols, 0);
}

// Face f of brick b's node value: one texel of the rgba16f node-face image (6 cols.x x cols.y x cols.z), written
// and read through image stores and loads as the dense grid's rgba16f mips are, so both round alike on any
// driver (llvmpipe's image stores round toward zero, packHalf2x16 to nearest).
ivec3 svo_node_face_texel(uint b, int f) {
    uint cx = uint(u_svo_brick_cols.x), cy = uint(u_svo_brick_cols.y);
    return ivec3(int(b % cx) + f * u_svo_brick_cols.x, int((b / cx) % cy), int(b / (cx * cy)));
}
#endif

#ifdef SVO_BUILD
// 1D index over a 2D dispatch (llvmpipe and GL guarantee 65535 groups per dimension only).
uint svo_thread_index(uint local_size) {
    return (gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x) * local_size + gl_LocalInvocationIndex;
}
#else
// ------------------------------------------------------------------------------ cone-tracer sampling
uniform sampler3D u_svo_bricks;
uniform vec3 u_svo_origin;       // world position of leaf voxel (0,0,0)'s min corner
uniform float u_svo_voxel;       // leaf voxel edge (world)
uniform vec3 u_svo_pool_size;    // brick pool size in texels
#ifdef SVO_TABLE
// Per depth up to u_svo_table_depth (K) and cell, its occupied node (svo_level_table.comp): a sample reads its
// node at min(depth, K) at once and descends only below K (Sponza 128^3, K = 6: at most one step). The parent
// climbs and descents of the cached traversal were 60 % of the SVO's cone-trace time on llvmpipe (every node
// read a scalarised gather, every loop run to the SIMD group's longest).
layout(std430, binding = 5) readonly buffer SvoLevelNodes { uint svo_level_nodes[]; };
uniform int u_svo_table_depth;
#endif
// Samples clamp SVO_EDGE texels inside their brick's (face's) outer texel centres, not onto them: the sampler
// rebuilds the texel coordinate as (texel / u_svo_pool_size) * size in fp32, off by up to one ulp of the pool
// coordinate (llvmpipe, measured: 2^-17 texels at x ~ 200, 2^-14 at x ~ 1000-2046; 2^-13 = one ulp below
// 2048, the 3D texture limit). Clamped onto a centre, that error gave the next brick in the pool (another node,
// another face) a weight of up to 2^-13, which neighbour and how much depending on where the brick sits in the
// pool: directional images moved by up to 0.05 with the pool's width (atrium 64^3, tests/test_svo_layout.py;
// amplified by the tracer, which dropped a face's radiance at opacity exactly 0 and kept it at 1e-5, see
// conetrace.glsl). 2^-10 texels is 8 ulps of margin, so the footprint never leaves the brick (neighbour weight
// exactly 0), at the price of at most 2^-10 of the difference between a brick's two outer texels.
#define SVO_EDGE (1.0 / 1024.0)

// The deepest node reached by the previous sample of this cone (depth -1: none yet, -2: the octree is empty).
// A cone's samples move about one cell at a time and its target depth only decreases, so the next lookup
// usually restarts one or two levels up instead of at the root ("cached" traversal; SVO_TOPDOWN = the
// thesis' root-to-depth descent for every sample).
struct TraceState {
    uint node;
    int depth;
    ivec3 cell;
#ifdef SVO_FACES
    FaceCone faces;  // the three faces the cone sees and their weights, fixed per cone
#endif
};

float voxelSizeAt(vec3 worldPos) { return u_svo_voxel; }  // leaves everywhere the octree has geometry

void initTraceState(inout TraceState s, vec3 origin, vec3 direction) {
    s.node = 0u;
    s.depth = (node_child[0] & SVO_OCCUPIED) != 0u ? -1 : -2;
    s.cell = ivec3(0);
#ifdef SVO_FACES
    s.faces = face_cone(direction);
#endif
}

// Trilinear sample of a node's brick (node word w, at `depth`, cell `cell`) at leaf-unit point p.
vec4 svo_brick_sample(uint w, int depth, vec3 p, ivec3 cell) {
    vec3 f = p * (1.0 / float(1 << (u_svo_depth - depth))) - vec3(cell);
    vec3 inside = clamp(0.5 + 2.0 * f, 0.5 + SVO_EDGE, 2.5 - SVO_EDGE);  // texel centres 0.5 .. 2.5, SVO_EDGE in
    vec3 texel = vec3(svo_brick_origin(svo_brick(w, depth))) + inside;
    return textureLod(u_svo_bricks, texel / u_svo_pool_size, 0.0);
}

#ifdef SVO_FACES
// One face of a node's brick (face block offset `block`, atlas block units) at leaf-unit point p: texel
// coordinate 2 f in the brick (texel centres at the cell points 1/4 and 3/4), clamped half a texel inside
// (less SVO_EDGE, so the filter never reaches the next brick or face block).
vec4 svo_face_sample(ivec3 origin, float scale, vec3 p, ivec3 cell, vec2 block) {
    vec3 f = p * scale - vec3(cell);
    vec2 face_block_size = vec2(SVO_BRICK_TEXELS * u_svo_brick_cols);
    vec3 texel = vec3(origin) + clamp(2.0 * f, 0.5 + SVO_EDGE, 1.5 - SVO_EDGE) + vec3(block * face_block_size, 0.0);
    return textureLod(u_svo_bricks, texel / u_svo_pool_size, 0.0);
}
#endif

vec4 sampleVoxels(inout TraceState s, vec3 worldPos, float diameter) {
    if (s.depth == -2) return vec4(0.0);
    int D = u_svo_depth;
    vec3 p = (worldPos - u_svo_origin) / u_svo_voxel;  // leaf units
    if (any(lessThan(p, vec3(0.0))) || any(greaterThanEqual(p, vec3(float(1 << D))))) return vec4(0.0);
    // Same level choice as the dense sampler: lod = log2(diameter / leaf voxel), quadrilinear between the
    // depths D - floor(lod) (fine) and one above (coarse).
    float lod = clamp(log2(max(diameter / u_svo_voxel, 1.0)), 0.0, float(D));
#ifdef SVO_FACES
    // Faces: one level, the nearest, as the dense grid's face read (structures/dense.glsl sampleFaces).
    int dfine = D - int(round(lod));
    int dcoarse = dfine;
#else
    int l0 = min(int(floor(lod)), D);
    float t = lod - float(l0);
    int dfine = D - l0;
    int dcoarse = max(dfine - 1, 0);
#endif
    ivec3 leaf = min(ivec3(p), ivec3((1 << D) - 1));
    uint node = 0u;
    int d = 0;
#ifdef SVO_TABLE
    // Start at the coarse depth (or K above it): its node from the table; d = -1 where the path ends above.
    d = min(dcoarse, u_svo_table_depth);
    node = svo_level_nodes[svo_level_cell(d, leaf >> (D - d))];
    if (node == SVO_NO_NODE) { node = 0u; d = -1; }
#elif !defined(SVO_TOPDOWN)
    if (s.depth >= 0) {
        // Climb from the cached node to the first ancestor containing p (and no deeper than the coarse depth).
        ivec3 x = s.cell ^ (leaf >> (D - s.depth));
        int up = min(max(findMSB(x.x | x.y | x.z) + 1, s.depth - dcoarse), s.depth);
        node = s.node;
        for (int k = 0; k < up; ++k) node = node_parent[node];
        d = s.depth - up;
    }
#endif
    uint word = node_child[node];
    uint coarse_word = word;  // the node at dcoarse on the way down (valid when d >= dcoarse)
    while (d >= 0 && d < dfine) {
        ivec3 o = (leaf >> (D - d - 1)) & 1;
        uint m = (word & SVO_PTR) + uint(o.x | (o.y << 1) | (o.z << 2));
        uint mw = node_child[m];
        if ((mw & SVO_OCCUPIED) == 0u) break;  // empty cell: nothing finer here
        node = m;
        word = mw;
        ++d;
        if (d == dcoarse) coarse_word = word;
    }
#ifdef SVO_FACES
    ivec3 cell = leaf >> (D - dfine);
    ivec3 origin = svo_brick_origin(svo_brick(word, dfine));
    float scale = 1.0 / float(1 << (D - dfine));
    vec4 x = svo_face_sample(origin, scale, p, cell, s.faces.block_x);
    vec4 y = svo_face_sample(origin, scale, p, cell, s.faces.block_y);
    vec4 z = svo_face_sample(origin, scale, p, cell, s.faces.block_z);
    s.node = node;
    s.depth = d;
    s.cell = leaf >> (D - d);
    return d == dfine ? face_blend(s.faces, x, y, z) : vec4(0.0);
#else
    // Both brick samples outside the loop and without branches (llvmpipe runs a texture fetch inside a
    // divergent loop once per iteration for the whole SIMD group); misses are masked to 0 afterwards.
    vec4 coarse = svo_brick_sample(coarse_word, dcoarse, p, leaf >> (D - dcoarse));
    vec4 fine = svo_brick_sample(word, dfine, p, leaf >> (D - dfine));
    coarse = d >= dcoarse ? coarse : vec4(0.0);
    fine = d == dfine ? fine : vec4(0.0);
    s.node = node;
    s.depth = d;
    s.cell = leaf >> (D - d);
    return mix(fine, coarse, t);
#endif
}
#endif
