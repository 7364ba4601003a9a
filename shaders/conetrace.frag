// Indirect light for every G-buffer pixel: N diffuse cones (cosine-distributed directions, equal weights),
// one specular cone along the mirror direction (aperture from roughness), AO from the diffuse cones.
// Outputs: t_indirect = (mean diffuse-cone radiance = E / pi, AO), t_specular = (specular * cone radiance).
// With a sky (common/sky.glsl) every cone adds its remaining transmittance x the sky along its axis; the
// diffuse cones are cosine-distributed with equal weights, so their mean is the sky's irradiance / pi. Then
// u_voxel_diffuse 0 (the diffuse term off, AO on) keeps only the sky part of the diffuse cones.
// Everything is camera-relative: G-buffer positions are world - eye, and the structure's uniforms are bound
// relative to the eye (VoxelStructure.bind's origin), so the eye is the origin here.
#include "common/brdf.glsl"
#include "structure.glsl"
#include "conetrace.glsl"
#include "common/sky.glsl"
in vec2 v_texcoord;
uniform sampler2D g_albedo;
uniform sampler2D g_normal;
uniform sampler2D g_position;
uniform sampler2D g_geometric;
uniform int u_cone_count;
uniform vec3 u_cone_dirs[32];     // tangent space, z = normal
uniform float u_diffuse_tan_half; // tan(aperture / 2)
uniform float u_voxel;            // finest voxel size (start offset)
uniform float u_diffuse_step;
uniform float u_specular_step;
uniform int u_trace_diffuse;
uniform int u_trace_specular;
uniform int u_voxel_diffuse;     // with a sky: 1 = the voxels' light is part of the diffuse output
uniform mat4 u_inv_view_proj;    // clip -> camera-relative world
uniform float u_view_level_diameter;
layout(location = 0) out vec4 out_indirect;
layout(location = 1) out vec4 out_specular;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
#ifdef VIEW_VOXELS
    // Debug view: the voxels of one level, ray-marched from the camera (unpremultiplied radiance).
    vec4 far_clip = u_inv_view_proj * vec4(v_texcoord * 2.0 - 1.0, 1.0, 1.0);
    vec3 dir = normalize(far_clip.xyz / far_clip.w);
    TraceState state;
    initTraceState(state, vec3(0.0), dir);
    vec3 c = vec3(0.0);
    float step_len = 0.5 * u_view_level_diameter;
    for (int i = 0; i < 4096; ++i) {
        vec4 s = sampleVoxels(state, dir * (float(i) * step_len), u_view_level_diameter);
        if (s.a > 0.3) { c = s.rgb / s.a * u_radiance_unscale; break; }
    }
    out_indirect = vec4(c, 1.0);
    out_specular = vec4(0.0);
    return;
#else
    vec4 pos = texelFetch(g_position, px, 0);
    if (pos.w == 0.0) { out_indirect = vec4(0.0, 0.0, 0.0, 1.0); out_specular = vec4(0.0); return; }
    vec3 N = texelFetch(g_normal, px, 0).xyz;
    float roughness = texelFetch(g_normal, px, 0).w;
#ifdef SPECULAR_DEMODULATED
    // Low-res specular (--specular-rate gi): the cone's radiance alone; gi_specular_upsample multiplies each
    // full-res pixel's own specular weight back in, so a specular map stays as sharp as at full rate.
    float specular = 1.0;
#else
    float specular = texelFetch(g_albedo, px, 0).a;
#endif
    vec3 Ng = texelFetch(g_geometric, px, 0).xyz;
    // Start off the surface (along the geometric normal) by the voxel size the structure resolves here, and
    // first sample another voxel out, against self-occlusion.
    float voxel = max(u_voxel, voxelSizeAt(pos.xyz));
    vec3 origin = pos.xyz + Ng * voxel;

    vec3 diffuse = vec3(0.0);
    float ao = 1.0;
    if (u_trace_diffuse != 0) {
        mat3 frame = basisAround(N);
        float occlusion = 0.0;
        for (int i = 0; i < u_cone_count; ++i) {
            vec3 d = frame * u_cone_dirs[i];
            if (dot(d, Ng) < 0.05) d = normalize(d + Ng * (0.05 - dot(d, Ng)));  // never into the surface
            ConeResult r = traceCone(origin, d, u_diffuse_tan_half, voxel, u_diffuse_step, u_max_distance,
                                     pos.xyz, Ng);
            if (u_sky_kind == 0) diffuse += r.radiance;
            else diffuse += float(u_voxel_diffuse) * r.radiance + skyTransmittance(r.opacity) * skyRadiance(d);
            occlusion += r.occlusion;
        }
        diffuse /= float(u_cone_count);
        ao = clamp(1.0 - occlusion / float(u_cone_count), 0.0, 1.0);
    }
    vec3 spec = vec3(0.0);
    if (u_trace_specular != 0 && specular > 0.0) {
        vec3 V = normalize(-pos.xyz);
        vec3 R = reflect(-V, N);
        // Cone half-angle from the GGX lobe width: tan(half) ~ alpha, at least ~0.6 degrees.
        float alpha = roughness * roughness;
        float tan_half = clamp(alpha, 0.01, 1.0);
        ConeResult r = traceCone(origin, R, tan_half, voxel, u_specular_step, u_max_distance, pos.xyz, Ng);
        spec = specular * r.radiance;
        if (u_sky_kind != 0) spec += specular * skyTransmittance(r.opacity) * skyRadiance(R);
    }
    out_indirect = vec4(diffuse, ao);
    out_specular = vec4(spec, 0.0);
#endif
}
