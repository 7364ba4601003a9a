// Final HDR image: emission + direct + albedo * indirect diffuse + indirect specular + albedo * ambient * AO.
// Cone-traced light already includes its occlusion, so AO multiplies only the constant ambient (sky) term.
// With a sky (common/sky.glsl) there is no ambient: the diffuse cones carry the sky with their visibility (and
// the tracer has already applied the diffuse switch, so the AO term alone still shows the sky), and where no
// diffuse cone was traced the sky is unoccluded (its irradiance / pi in closed form). Background: the sky.
#include "common/sky.glsl"
in vec2 v_texcoord;
uniform sampler2D g_albedo;
uniform sampler2D g_position;
uniform sampler2D g_normal;
uniform sampler2D g_emission;
uniform sampler2D t_direct;
uniform sampler2D t_indirect;   // rgb indirect diffuse irradiance / pi (to multiply by albedo), a = AO
uniform sampler2D t_specular;   // rgb indirect specular radiance
uniform vec3 u_ambient;
uniform vec4 u_terms;           // direct, diffuse, specular, ao switches (0/1)
uniform int u_has_indirect;
uniform int u_sky_traced;        // with a sky: 1 = t_indirect's diffuse cones carry it
uniform mat4 u_inv_view_proj;    // clip -> camera-relative world (the background's sky direction)
uniform int u_view;             // 0 composite, 1 direct, 2 diffuse, 3 specular, 4 ao, 5 albedo, 6 voxels
out vec4 out_radiance;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 pos = texelFetch(g_position, px, 0);
    // Each texture is fetched once, before the branches: llvmpipe runs every branch under a lane mask, so a
    // fetch written in two branches is made twice by every pixel.
    vec4 traced = texelFetch(t_indirect, px, 0);
    vec3 emission = texelFetch(g_emission, px, 0).rgb;
    if (u_view == 6) { out_radiance = vec4(traced.rgb, 1.0); return; }  // voxel debug view
    if (pos.w == 0.0 && u_sky_kind != 0) {
        vec4 far_clip = u_inv_view_proj * vec4(v_texcoord * 2.0 - 1.0, 1.0, 1.0);
        out_radiance = vec4(u_view == 0 ? skyRadiance(normalize(far_clip.xyz / far_clip.w)) : vec3(0.0), 1.0);
        return;
    }
    if (pos.w == 0.0) { out_radiance = vec4(u_view == 0 ? u_ambient : vec3(0.0), 1.0); return; }
    vec3 albedo = texelFetch(g_albedo, px, 0).rgb;
    vec3 direct = texelFetch(t_direct, px, 0).rgb;
    vec4 ind = u_has_indirect != 0 ? traced : vec4(0.0, 0.0, 0.0, 1.0);
    vec3 spec = u_has_indirect != 0 ? texelFetch(t_specular, px, 0).rgb : vec3(0.0);
    float ao = u_terms.w > 0.0 ? ind.a : 1.0;
    vec3 diffuse = albedo * ind.rgb;
    vec3 c;
    if (u_view == 1) c = direct;
    else if (u_view == 2) c = diffuse;
    else if (u_view == 3) c = spec;
    else if (u_view == 4) c = vec3(ao);
    else if (u_view == 5) c = albedo;
    else if (u_sky_kind != 0) {
#ifdef SKY_TRACED  // the diffuse cones are traced: u_sky_traced is 1 (vbct/passes/lighting.py)
        vec3 lit_by_sky = diffuse;
#else
        vec3 lit_by_sky = u_sky_traced != 0 ? diffuse : u_terms.y * diffuse
                          + albedo * skyCosineMean(texelFetch(g_normal, px, 0).xyz);
#endif
        c = emission + u_terms.x * direct + lit_by_sky + u_terms.z * spec;
    }
    else c = emission + u_terms.x * direct + u_terms.y * diffuse + u_terms.z * spec
             + albedo * u_ambient * ao;
    out_radiance = vec4(c, 1.0);
}
