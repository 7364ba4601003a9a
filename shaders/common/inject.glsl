// Radiance injection of one voxel, shared by the dense grid / clipmap levels (voxel_inject.comp) and the
// SVO's leaves (svo_inject.comp): every light, shadowed by its shadow map with the lookup offset along the
// voxel's mean normal by `bias_voxels` voxels (two-sided voxels -- cloth, leaves, or normals that cancel --
// take light from both sides), Lambert reflection of the voxel's albedo, plus emission. Returns premultiplied
// radiance * radiance_scale (fp16 keeps full precision for any light level; clamped below fp16's maximum,
// never Inf) and the opacity. Needs common/brdf.glsl and common/lights.glsl. The sky (common/sky_inject.glsl)
// adds its shadowed irradiance where the scene has one; two-sided voxels take it on both sides.
#include "common/sky_inject.glsl"
// The one shadowed light lookup of injection: light i at P on a surface of normal N, the shadow lookup offset
// along N by `offset` world units; E is the irradiance on a surface facing the light (the caller applies
// max(dot(N, L), 0)). Every injection (isotropic voxels, directional faces, SVO leaves) goes through here.
void inject_light(int i, vec3 P, vec3 N, float offset, out vec3 L, out vec3 E) {
    light_incident(i, P + N * offset, N, 0.0, L, E);
}

// Irradiance of every light on a one-sided surface of unit normal n at P (a directional voxel face).
vec3 inject_irradiance(vec3 P, vec3 n, float offset) {
    vec3 E_total = vec3(0.0);
    for (int i = 0; i < light_count(); ++i) {
        vec3 L, E;
        inject_light(i, P, n, offset, L, E);
        E_total += E * max(dot(n, L), 0.0);
    }
    if (u_sky_inject_count > 0) E_total += skyInjectIrradiance(P, n, offset);
    return E_total;
}

vec4 inject_voxel(vec3 P, vec4 albedo_opacity, vec4 normal_two_sided, vec3 emission, float voxel_size,
                  float bias_voxels, float radiance_scale) {
    vec3 n = normal_two_sided.xyz * 2.0 - 1.0;
    float len = length(n);
    bool two_sided = normal_two_sided.w > 0.5 || len < 0.25;
    n = len > 1e-4 ? n / len : vec3(0.0, 1.0, 0.0);
    vec3 E_total = vec3(0.0);
    for (int i = 0; i < light_count(); ++i) {
        vec3 L, E;
        vec3 Nl = n;
        if (two_sided && dot(Nl, i < u_has_sun ? u_sun_dir : u_point_position[i - u_has_sun].xyz - P) < 0.0) Nl = -Nl;
        inject_light(i, P, Nl, bias_voxels * voxel_size, L, E);
        E_total += E * max(dot(Nl, L), 0.0);
    }
    if (u_sky_inject_count > 0) {
        E_total += skyInjectIrradiance(P, n, bias_voxels * voxel_size);
        if (two_sided) E_total += skyInjectIrradiance(P, -n, bias_voxels * voxel_size);
    }
    vec3 radiance = albedo_opacity.rgb / PI * E_total + emission;
    vec3 stored = min(radiance * radiance_scale, vec3(65504.0));
    return vec4(stored * albedo_opacity.a, albedo_opacity.a);
}
