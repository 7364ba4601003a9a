// SVO radiance injection into the leaves: the shared injection's formulas (shaders/voxel_inject.comp:
// every light shadowed by its shadow map, normal offset of u_bias_voxels, two-sided voxels lit from both
// sides, plus emission) at each leaf's voxel centre. Output: the leaf's node value, premultiplied radiance *
// u_radiance_scale and opacity, rounded to fp16 like the dense grid's radiance texture. Reruns alone when
// the lights change (the attributes are static).
#define SVO_BUILD
#include "structures/svo.glsl"
#include "common/brdf.glsl"
#include "common/lights.glsl"
layout(local_size_x = 64) in;
layout(std430, binding = 11) readonly buffer LeafPosition { uint leaf_position[]; };
layout(std430, binding = 12) readonly buffer LeafAttributes { uvec4 attributes[]; };
layout(std430, binding = 13) buffer NodeValues { vec4 node_values[]; };  // by brick index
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
    vec4 nt = unpackUnorm4x8(at.y);
    vec3 n = nt.xyz * 2.0 - 1.0;
    float len = length(n);
    bool two_sided = nt.w > 0.5 || len < 0.25;
    n = len > 1e-4 ? n / len : vec3(0.0, 1.0, 0.0);
    uint pp = leaf_position[leaf];
    uvec3 v = uvec3(pp >> 20, pp >> 10, pp) & 0x3FFu;
    vec3 P = u_lattice_origin + (vec3(v) + 0.5) * u_voxel_size;
    vec3 E_total = vec3(0.0);
    for (int i = 0; i < light_count(); ++i) {
        vec3 L, E;
        vec3 Nl = n;
        if (two_sided && dot(Nl, i < u_has_sun ? u_sun_dir : u_point_position[i - u_has_sun].xyz - P) < 0.0) Nl = -Nl;
        vec3 Pb = P + Nl * (u_bias_voxels * u_voxel_size);
        light_incident(i, Pb, Nl, 0.0, L, E);
        E_total += E * max(dot(Nl, L), 0.0);
    }
    vec3 radiance = albedo.rgb / PI * E_total;
    radiance += vec3(unpackHalf2x16(at.z), unpackHalf2x16(at.w).x) * u_emission_scale;
    vec3 stored = min(radiance * u_radiance_scale, vec3(65504.0));
    vec4 value = vec4(stored * albedo.a, albedo.a);
    // fp16 like the dense radiance texture, so both structures start from the same leaf values
    node_values[out_index] = vec4(unpackHalf2x16(packHalf2x16(value.xy)), unpackHalf2x16(packHalf2x16(value.zw)));
}
