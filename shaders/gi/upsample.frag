// The low-res diffuse cones (indirect rgb, AO in alpha) brought to full resolution by joint bilateral
// upsampling (gi/bilateral.glsl); with SPECULAR_WEIGHT the low-res specular cone's radiance, times the pixel's
// specular weight. Background pixels get what the full-rate tracer writes there.
#include "gi/bilateral.glsl"
in vec2 v_texcoord;
uniform sampler2D g_position;
uniform sampler2D g_normal;
uniform sampler2D g_geometric;
uniform sampler2D t_lowres;
#ifdef SPECULAR_WEIGHT
uniform sampler2D g_albedo;  // a: the specular weight the low-res specular cone was traced without
#endif
layout(location = 0) out vec4 out_indirect;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 pos = texelFetch(g_position, px, 0);
    if (pos.w == 0.0) { out_indirect = vec4(0.0, 0.0, 0.0, 1.0); return; }
    vec3 n = texelFetch(g_normal, px, 0).xyz;
    vec3 ng = texelFetch(g_geometric, px, 0).xyz;
    out_indirect = bilateralUpsample(t_lowres, px, pos.xyz, n, ng);
#ifdef SPECULAR_WEIGHT
    out_indirect.rgb *= texelFetch(g_albedo, px, 0).a;
#endif
}
