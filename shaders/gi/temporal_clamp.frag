// The history clamp box of gi/temporal.frag, once per low-res texel instead of once per full-res pixel (the
// 3 x 3 neighbourhood of a block is the same for its S x S pixels: 18 of each pixel's ~53 fetches): mean +-
// u_gamma sigma of the current low-res 3 x 3 around the texel (rgb in YCoCg, AO on its own), over the texels
// that hold geometry. Float32 targets, so temporal.frag clamps to the very values it computed before.
#include "gi/ycocg.glsl"
uniform sampler2D lr_position;
uniform sampler2D t_lowres;
uniform float u_gamma;
layout(location = 0) out vec4 o_lo;  // YCoCg + AO lower bound
layout(location = 1) out vec4 o_hi;  // upper bound

void main() {
    ivec2 q = ivec2(gl_FragCoord.xy);
    ivec2 lsize = textureSize(lr_position, 0);
    vec4 m1 = vec4(0.0), m2 = vec4(0.0);
    float count = 0.0;
    for (int k = 0; k < 9; ++k) {
        ivec2 p = clamp(q + ivec2(k % 3, k / 3) - 1, ivec2(0), lsize - 1);
        if (texelFetch(lr_position, p, 0).w == 0.0) continue;
        vec4 c = texelFetch(t_lowres, p, 0);
        vec4 y = vec4(toYCoCg(c.rgb), c.a);
        m1 += y;
        m2 += y * y;
        count += 1.0;
    }
    m1 /= count;
    vec4 sigma = sqrt(max(m2 / count - m1 * m1, 0.0));
    o_lo = m1 - u_gamma * sigma;
    o_hi = m1 + u_gamma * sigma;
}
