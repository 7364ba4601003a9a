// G-buffer: albedo+specular, shading normal+roughness, camera-relative position, emission, geometric normal.
// Positions are relative to the eye (v_world is world - eye, composed in float64 on the CPU), so they keep
// float32's relative precision wherever the scene is; every consumer works relative to the eye.
#define FRAGMENT_DERIVATIVES
#include "common/material.glsl"
in vec3 v_world;  // world - eye
in vec3 v_normal;
in vec2 v_uv;
flat in int v_material;

layout(location = 0) out vec4 g_albedo;    // rgb albedo, a specular weight
layout(location = 1) out vec4 g_normal;    // xyz shading normal (world, facing the viewer), w roughness
layout(location = 2) out vec4 g_position;  // xyz world position - eye, w = 1 where geometry was drawn
layout(location = 3) out vec4 g_emission;  // rgb emitted radiance
layout(location = 4) out vec4 g_geometric; // xyz geometric normal facing the viewer
#ifdef GBUFFER_MOTION
in vec4 v_clip;
in vec4 v_prev_clip;
uniform int u_object_id;                   // 0 static geometry, i + 1 dynamic object i
layout(location = 5) out vec4 g_motion;    // xy this point's uv in the previous frame, z object ID, w its
                                           // previous view depth (clip w): what history taps must match
#endif

void main() {
    vec4 albedo = material_albedo(v_material, v_uv, -1.0);
    if (material_is_hole(v_material, albedo.a)) discard;

    vec3 V = normalize(-v_world);
    vec3 dx = dFdx(v_world), dy = dFdy(v_world);
    vec3 Ng = cross(dx, dy);
    float ng_len = length(Ng);
    // Degenerate (edge-on) footprint, relative to the footprint's own size: the same at any scene scale.
    Ng = ng_len > 1e-6 * length(dx) * length(dy) && ng_len > 0.0 ? Ng / ng_len : V;
    if (dot(Ng, V) < 0.0) Ng = -Ng;  // thin two-sided surfaces: shade the side facing the viewer

    // Interpolated vertex normal; zero/NaN (degenerate data) falls back to the geometric one.
    vec3 N = v_normal;
    float n_len = length(N);
    N = (n_len > 1e-6 && !isnan(n_len)) ? N / n_len : Ng;
    if (dot(N, Ng) < 0.0) N = -N;
    N = material_shading_normal(v_material, N, v_world, v_uv);

    g_albedo = vec4(albedo.rgb, material_specular(v_material, v_uv, -1.0));
    g_normal = vec4(N, material_roughness(v_material));
    g_position = vec4(v_world, 1.0);
    g_emission = vec4(material_emission(v_material), 0.0);
    g_geometric = vec4(Ng, 0.0);
#ifdef GBUFFER_MOTION
    g_motion = vec4(v_prev_clip.xy / v_prev_clip.w * 0.5 + 0.5, float(u_object_id), v_prev_clip.w);
#endif
}
