// Resolve: exact integer sums -> float voxel attributes, over the box u_box_min..u_box_max (lattice voxels).
//   albedo image: rgb mean albedo, a opacity (binary: 1 if any fragment; msaa: covered samples / 4, at most 1)
//   normal image: xyz mean normal * 0.5 + 0.5, w fraction of the weight from two-sided materials
//   emission image (scenes with injected emission only): rgb mean emitted radiance, relative to u_emission_scale
// ACC_DIRECTIONAL: only the overflow check and the count.
#include "common/voxel_lattice.glsl"
#include "common/voxel_accumulators.glsl"
layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;
#ifndef ACC_DIRECTIONAL
layout(rgba8, binding = 2) uniform writeonly image3D u_albedo_out;
layout(rgba8, binding = 3) uniform writeonly image3D u_normal_out;
#if ACC_CHANNELS > 8
layout(rgba16f, binding = 4) uniform writeonly image3D u_emission_out;
#endif
#endif
layout(std430, binding = 1) coherent buffer Counters { uint counters[]; };  // [4] voxels resolved, [5] overflow
uniform ivec3 u_box_min;
uniform ivec3 u_box_max;
uniform int u_fractional;  // 1: opacity from MSAA coverage; 0: binary

void main() {
    ivec3 v = u_box_min + ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(v, u_box_max))) return;
    ivec3 t = storage_texel(v);
    uint w = acc_load(ACC_WEIGHT, t);
    atomicAdd(counters[4], 1u);
    if (w > MAX_WEIGHT_PER_VOXEL) atomicOr(counters[5], 1u);
#ifdef ACC_DIRECTIONAL
    if (acc_load(ACC_ALBEDO_WEIGHT, t) > MAX_WEIGHT_PER_VOXEL) atomicOr(counters[5], 1u);
#else  // directional injection reads the sums itself (voxel_inject_faces.comp)
    if (w == 0u) {
        imageStore(u_albedo_out, t, vec4(0.0));
        imageStore(u_normal_out, t, vec4(0.5, 0.5, 0.5, 0.0));
#if ACC_CHANNELS > 8
        imageStore(u_emission_out, t, vec4(0.0));
#endif
        return;
    }
    float inv = 1.0 / (255.0 * float(w));
    vec3 albedo = vec3(acc_load(ACC_ALBEDO_R, t), acc_load(ACC_ALBEDO_G, t),
                       acc_load(ACC_ALBEDO_B, t)) * inv;
    vec3 n = vec3(acc_load(ACC_NORMAL_X, t), acc_load(ACC_NORMAL_Y, t),
                  acc_load(ACC_NORMAL_Z, t)) * inv * 2.0 - 1.0;
    float two_sided = float(acc_load(ACC_TWO_SIDED, t)) / float(w);
    float opacity = u_fractional != 0 ? min(1.0, float(w) / 4.0) : 1.0;
    imageStore(u_albedo_out, t, vec4(albedo, opacity));
    imageStore(u_normal_out, t, vec4(n * 0.5 + 0.5, two_sided));
#if ACC_CHANNELS > 8
    vec3 e = vec3(acc_load(ACC_EMISSION_R, t), acc_load(ACC_EMISSION_G, t),
                  acc_load(ACC_EMISSION_B, t)) * inv;
    imageStore(u_emission_out, t, vec4(e, 0.0));
#endif
#endif
}
