// Radiance injection over the box u_box_min..u_box_max: every light, shadowed by its shadow map (normal
// offset of about one voxel), with the voxel's mean normal (two-sided voxels take light from both sides),
// plus emission. Output: premultiplied radiance * u_radiance_scale (keeps fp16 in range for any light
// intensity) and opacity, into the structure's radiance image.
#include "common/brdf.glsl"
#include "common/lights.glsl"
#include "common/voxel_lattice.glsl"
layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;
layout(rgba8, binding = 12) uniform readonly image3D u_albedo_in;
layout(rgba8, binding = 13) uniform readonly image3D u_normal_in;
#ifdef HAS_EMISSION
layout(rgba16f, binding = 14) uniform readonly image3D u_emission_in;
#endif
layout(rgba16f, binding = 15) uniform writeonly image3D u_radiance_out;
layout(std430, binding = 1) coherent buffer Counters { uint counters[]; };  // [6] voxels injected
uniform ivec3 u_box_min;
uniform ivec3 u_box_max;
uniform ivec3 u_out_offset;      // where storage texel t lands in the radiance image (t + offset)
uniform float u_radiance_scale;
uniform vec3 u_emission_scale;
uniform float u_bias_voxels;     // shadow lookup offset along the normal, in voxels

void main() {
    ivec3 v = u_box_min + ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(v, u_box_max))) return;
    ivec3 t = storage_texel(v);
    vec4 albedo = imageLoad(u_albedo_in, t);
    atomicAdd(counters[6], 1u);
    if (albedo.a == 0.0) { imageStore(u_radiance_out, t + u_out_offset, vec4(0.0)); return; }
    vec4 nt = imageLoad(u_normal_in, t);
    vec3 n = nt.xyz * 2.0 - 1.0;
    float len = length(n);
    bool two_sided = nt.w > 0.5 || len < 0.25;  // cloth, leaves, or normals that cancel out
    n = len > 1e-4 ? n / len : vec3(0.0, 1.0, 0.0);
    vec3 P = u_lattice_origin + (vec3(v) + 0.5) * u_voxel_size;
    vec3 E_total = vec3(0.0);
    for (int i = 0; i < light_count(); ++i) {
        vec3 L, E;
        // Shadow lookups start about one voxel off the surface, on the side facing the light.
        vec3 Nl = n;
        if (two_sided && dot(Nl, i < u_has_sun ? u_sun_dir : u_point_position[i - u_has_sun].xyz - P) < 0.0) Nl = -Nl;
        vec3 Pb = P + Nl * (u_bias_voxels * u_voxel_size);
        light_incident(i, Pb, Nl, 0.0, L, E);
        E_total += E * max(dot(Nl, L), 0.0);
    }
    vec3 radiance = albedo.rgb / PI * E_total;
#ifdef HAS_EMISSION
    radiance += imageLoad(u_emission_in, t).rgb * u_emission_scale;
#endif
    vec3 stored = min(radiance * u_radiance_scale, vec3(65504.0));  // fp16 max: never Inf
    imageStore(u_radiance_out, t + u_out_offset, vec4(stored * albedo.a, albedo.a));
}
