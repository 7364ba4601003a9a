// Shows the HDR image in a window: tone-mapped like the PNG output. NaN/Inf pixels show magenta so that a
// numerical fault is never hidden.
#include "common/tonemap.glsl"
in vec2 v_texcoord;
uniform sampler2D u_hdr;
uniform float u_exposure;
out vec4 out_color;
void main() {
    vec3 c = texture(u_hdr, v_texcoord).rgb;
    if (any(isnan(c)) || any(isinf(c))) { out_color = vec4(1.0, 0.0, 1.0, 1.0); return; }
    out_color = vec4(tonemap_aces_srgb(c, u_exposure), 1.0);
}
