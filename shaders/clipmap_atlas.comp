// Sampling copy of one clipmap level: its toroidal N^3 storage texture into its (N+2)^3 block of the shared
// atlas, with a one-texel border on every side holding the wrapped neighbours (atlas texel a of the block =
// storage texel (a - 1) mod N). Hardware trilinear filtering inside a block then wraps exactly like the
// storage, and the cone tracer reads every level through ONE sampler: picking among per-level samplers
// in divergent code makes a SIMD rasterizer (llvmpipe) fetch from every level it switches over.
// FACES (directional voxels): the face atlas is the storage itself (injection and the filter write each
// face block's interior, 1..N); only the borders are refreshed here, from the interior texels they wrap to.
#ifdef FACES
#include "common/voxel_faces.glsl"
#endif
layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;
#ifdef FACES
layout(rgba16f, binding = 0) uniform image3D u_atlas;  // reads the interior, writes the borders: disjoint
#else
layout(rgba16f, binding = 0) uniform readonly image3D u_level;
layout(rgba16f, binding = 1) uniform writeonly image3D u_atlas;
#endif
uniform int u_n;          // voxels per level side
uniform int u_block_z;    // first atlas z of this level's block: k * (N + 2)
uniform ivec3 u_atlas_min;  // the block texels to refresh (block coordinates 0 .. N+1)
uniform ivec3 u_atlas_max;

void main() {
    ivec3 a = u_atlas_min + ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(a, u_atlas_max))) return;
    ivec3 s = (a - 1 + u_n) % u_n;
#ifdef FACES
    for (int f = 0; f < 6; ++f) {
        ivec3 block = face_block(f) * (u_n + 2) + ivec3(0, 0, u_block_z);
        imageStore(u_atlas, a + block, imageLoad(u_atlas, s + 1 + block));
    }
#else
    imageStore(u_atlas, a + ivec3(0, 0, u_block_z), imageLoad(u_level, s));
#endif
}
