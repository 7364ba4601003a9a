// Clipmap filter: level k's voxels inside level k-1's window are the 2x downsample of level k-1, as in a mip
// chain. Isotropic: the mean of the 8 children (premultiplied radiance and opacity, empty space counts as
// zero). FACES (directional voxels, common/voxel_faces.glsl): each face by face_downsample, the dense mips'
// per-face front-to-back rule. Both levels are toroidal: a voxel with global index g (level units) lives at
// texel g mod N -- of the level's own texture, or (FACES) of each face block of its level's atlas block.
// REGION_MASK: only the voxels of the changed region's mask (common/region_mask.glsl; the clipmap's moving
// objects, vbct/structures/clipmap/filtering.py); counters[7] counts the voxels filtered.
#ifdef FACES
#include "common/voxel_faces.glsl"
#endif
#include "common/region_mask.glsl"
layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;
layout(std430, binding = 1) coherent buffer Counters { uint counters[]; };  // [7] voxels filtered
#ifdef FACES
// The face atlas holds both levels (disjoint blocks): one read-write image.
layout(rgba16f, binding = 0) uniform image3D u_atlas;
uniform int u_src_z;         // first atlas z of level k-1's block: (k - 1) (N + 2)
uniform int u_dst_z;         // and of level k's
#else
layout(rgba16f, binding = 0) uniform readonly image3D u_src;   // level k-1
layout(rgba16f, binding = 1) uniform writeonly image3D u_dst;  // level k
#endif
uniform ivec3 u_box_min;     // level-k lattice voxels
uniform ivec3 u_box_max;
uniform ivec3 u_dst_origin;  // global index of level k's lattice voxel 0, mod u_n (only g mod N matters)
uniform int u_n;             // voxels per level side

ivec3 wrap_n(ivec3 g) {
    ivec3 w = g % u_n;
    return w + ivec3(lessThan(w, ivec3(0))) * u_n;  // GLSL % keeps the dividend's sign
}

void main() {
    ivec3 v = u_box_min + ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(v, u_box_max)) || outside_region(v)) return;
    atomicAdd(counters[7], 1u);
    ivec3 g = v + u_dst_origin;
#ifdef FACES
    for (int f = 0; f < 6; ++f) {
        ivec3 block = face_block(f) * (u_n + 2) + 1;  // the block's one-texel wrap border comes first
        vec4 children[8];
        for (int i = 0; i < 8; ++i)
            children[i] = imageLoad(u_atlas, wrap_n(2 * g + ivec3(i & 1, (i >> 1) & 1, i >> 2)) + block
                                             + ivec3(0, 0, u_src_z));
        imageStore(u_atlas, wrap_n(g) + block + ivec3(0, 0, u_dst_z), face_downsample(f, children));
    }
#else
    vec4 sum = vec4(0.0);
    for (int i = 0; i < 8; ++i) sum += imageLoad(u_src, wrap_n(2 * g + ivec3(i & 1, (i >> 1) & 1, i >> 2)));
    imageStore(u_dst, wrap_n(g), sum * 0.125);
#endif
}
