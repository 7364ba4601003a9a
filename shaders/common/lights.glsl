// Lights and their shadow maps, shared by direct lighting and radiance injection.
// Uniforms are set by vbct/passes/shadow.py (ShadowPass.bind_lights), relative to the caller's origin (the
// eye for direct light, the lattice origin for injection): positions P passed in are relative to the same.
// The sun's shadow comes from sunVisibility(worldPos, normal), defined by the includer's choice of map:
// common/sun_cascades.glsl (the camera view) or common/sun_inject.glsl (voxel injection).
#include "common/shadow_pcf.glsl"
float sunVisibility(vec3 worldPos, vec3 normal);
#define MAX_POINT_LIGHTS 4
#define PROFILE_ISOTROPIC 0
#define PROFILE_COSINE 1
#define PROFILE_SPOT 2
#define PROFILE_AREA 3

uniform int u_has_sun;
uniform vec3 u_sun_dir;            // unit, towards the sun
uniform vec3 u_sun_irradiance;     // intensity * colour

uniform int u_point_count;
uniform vec4 u_point_position[MAX_POINT_LIGHTS];   // xyz (relative to the origin), w = profile
uniform vec4 u_point_intensity[MAX_POINT_LIGHTS];  // rgb radiant intensity on the axis
uniform vec4 u_point_axis[MAX_POINT_LIGHTS];       // xyz unit axis, w = cos(outer angle)
uniform vec4 u_point_params[MAX_POINT_LIGHTS];     // x cos(inner angle), y shadow-map resolution (per face)
uniform mat4 u_point_face_matrix[MAX_POINT_LIGHTS * 6];  // (world - origin) -> clip per cube face (+X -X +Y -Y +Z -Z)
uniform sampler2DShadow u_point_shadow[MAX_POINT_LIGHTS];  // 3x2 atlas of the 6 faces

uniform float u_shadow_normal_offset;  // normal-offset bias in shadow texels
uniform float u_light_min_distance;    // a point on a light is this far from it (1e-6 of the scene diagonal)

int cube_face(vec3 d) {
    vec3 a = abs(d);
    if (a.x >= a.y && a.x >= a.z) return d.x >= 0.0 ? 0 : 1;
    if (a.y >= a.z) return d.y >= 0.0 ? 2 : 3;
    return d.z >= 0.0 ? 4 : 5;
}

float point_visibility(int i, vec3 P, vec3 N, float offset_texels) {
    vec3 to_p = P - u_point_position[i].xyz;
    float res = u_point_params[i].y;
    float texel_world = 2.0 * length(to_p) / res;  // a 90-degree face: 2 r tan(45) / res
    vec3 p = P + N * (texel_world * offset_texels);
    int face = cube_face(p - u_point_position[i].xyz);
    vec4 clip = u_point_face_matrix[i * 6 + face] * vec4(p, 1.0);
    vec3 ndc = clip.xyz / clip.w;
    vec2 half_texel = vec2(0.5 / res);
    vec2 lo = half_texel, hi = vec2(1.0) - half_texel;
    vec2 uv = clamp(ndc.xy * 0.5 + 0.5, lo, hi);
    vec2 tile = vec2(float(face % 3), float(face / 3));
    vec2 scale = vec2(1.0 / 3.0, 0.5);
    vec3 coord = vec3((tile + uv) * scale, ndc.z * 0.5 + 0.5);
    vec2 texel = scale / res;
    return pcf(u_point_shadow[i], coord, texel, (tile + lo) * scale, (tile + hi) * scale);
}

// AREA_LIGHTS only where the scene has one (vbct/scene/model.py light_defines): llvmpipe runs both sides of a
// branch under a mask, so an untaken area path still cost the direct pass 2x (Sponza 43 -> 85 ms).
#ifdef AREA_LIGHTS
#include "common/area_light.glsl"
#endif

int light_count() { return u_has_sun + u_point_count; }

// Light i seen from P: unit direction L towards it and the irradiance E it delivers on a surface facing it
// (shadowed); the caller applies max(dot(N, L), 0).
void light_incident(int i, vec3 P, vec3 N, float offset_texels, out vec3 L, out vec3 E) {
    if (i < u_has_sun) {
        L = u_sun_dir;
        E = u_sun_irradiance * (dot(N, L) > 0.0 ? sunVisibility(P, N) : 0.0);
        return;
    }
#ifndef NO_POINT_LIGHTS  // (vbct/scene/model.py light_defines: the scene has none, u_point_count is 0)
    int k = i - u_has_sun;
#ifdef AREA_LIGHTS
    if (int(u_point_position[k].w) == PROFILE_AREA) {
        area_incident(P, N, u_point_position[k].xyz, u_point_axis[k].xyz, u_point_intensity[k].rgb, offset_texels,
                      L, E);
        return;
    }
#endif
    vec3 d = u_point_position[k].xyz - P;
    float r2 = max(dot(d, d), u_light_min_distance * u_light_min_distance);
    L = d * inversesqrt(r2);
    int profile = int(u_point_position[k].w);
    float cos_theta = dot(u_point_axis[k].xyz, -L);
    float shape = 1.0;
    if (profile == PROFILE_COSINE) shape = max(cos_theta, 0.0);
    else if (profile == PROFILE_SPOT) shape = smoothstep(u_point_axis[k].w, u_point_params[k].x, cos_theta);
    E = vec3(0.0);
    if (shape > 0.0 && dot(N, L) > 0.0)
        E = u_point_intensity[k].rgb * (shape / r2) * point_visibility(k, P, N, offset_texels);
#else
    L = vec3(0.0, 0.0, 1.0);  // never reached: light_count() is u_has_sun
    E = vec3(0.0);
#endif
}
