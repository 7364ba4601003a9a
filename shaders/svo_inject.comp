// SVO radiance injection into the leaves: the shared injection (common/inject.glsl) at each leaf's voxel
// centre. Output: the leaf's node value, premultiplied radiance *
// u_radiance_scale and opacity, rounded to fp16 like the dense grid's radiance texture. Reruns alone when
// the lights change (the attributes are static).
#define SVO_BUILD
#include "structures/svo.glsl"
#include "common/brdf.glsl"
#include "common/lights.glsl"
#include "common/sun_inject.glsl"
#include "common/inject.glsl"
layout(local_size_x = 64) in;
layout(std430, binding = 1) readonly buffer LeafPosition { uint leaf_position[]; };
layout(std430, binding = 2) readonly buffer LeafAttributes { uvec4 attributes[]; };
layout(std430, binding = 6) buffer NodeValues { vec4 node_values[]; };  // by brick index
uniform uint u_count;  // leaves
uniform vec3 u_lattice_origin;
uniform float u_voxel_size;
uniform float u_radiance_scale;
uniform vec3 u_emission_scale;
uniform float u_bias_voxels;

void main() {
    uint leaf = svo_thread_index(64u);
    if (leaf >= u_count) return;
    uvec4 at = attributes[leaf];
    vec4 albedo = unpackUnorm4x8(at.x);
    uint out_index = u_svo_leaf_brick_base + leaf;
    if (albedo.a == 0.0) { node_values[out_index] = vec4(0.0); return; }
    uint pp = leaf_position[leaf];
    uvec3 v = uvec3(pp >> 20, pp >> 10, pp) & 0x3FFu;
    vec3 P = u_lattice_origin + (vec3(v) + 0.5) * u_voxel_size;
    vec3 emission = vec3(unpackHalf2x16(at.z), unpackHalf2x16(at.w).x) * u_emission_scale;
    vec4 value = inject_voxel(P, albedo, unpackUnorm4x8(at.y), emission, u_voxel_size, u_bias_voxels,
                              u_radiance_scale);
    // fp16 like the dense radiance texture, so both structures start from the same leaf values
    node_values[out_index] = vec4(unpackHalf2x16(packHalf2x16(value.xy)), unpackHalf2x16(packHalf2x16(value.zw)));
}
