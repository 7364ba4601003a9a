// Direct lighting of the G-buffer: every light, shadowed, with the shared BRDF. Positions and the light
// uniforms are camera-relative (the eye is the origin).
#include "common/brdf.glsl"
#include "common/lights.glsl"
#include "common/sun_cascades.glsl"
in vec2 v_texcoord;
uniform sampler2D g_albedo;
uniform sampler2D g_normal;
uniform sampler2D g_position;
uniform sampler2D g_geometric;
out vec4 out_radiance;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 pos = texelFetch(g_position, px, 0);
    if (pos.w == 0.0) { out_radiance = vec4(0.0); return; }
    vec4 alb = texelFetch(g_albedo, px, 0);
    vec4 nr = texelFetch(g_normal, px, 0);
    vec3 Ng = texelFetch(g_geometric, px, 0).xyz;
    vec3 V = normalize(-pos.xyz);
    vec3 sum = vec3(0.0);
    for (int i = 0; i < light_count(); ++i) {
        vec3 L, E;
        light_incident(i, pos.xyz, Ng, u_shadow_normal_offset, L, E);
        float cos_i = max(dot(nr.xyz, L), 0.0);
        if (dot(Ng, L) <= 0.0) cos_i = 0.0;  // normal maps cannot light a face turned away from the light
        sum += brdf_eval(alb.rgb, alb.a, nr.w, nr.xyz, L, V) * E * cos_i;
    }
    out_radiance = vec4(sum, 1.0);
}
