// Supersampling resolve (--ssaa K): each output pixel is the mean of its K x K block of the supersampled linear
// HDR image, a box filter over the pixel's footprint like the reference film's box rfilter. It runs on linear
// radiance before any tone map: the reference pixel is the mean radiance over the pixel, and tone mapping is
// non-linear, so averaging tone-mapped samples would estimate something else.
uniform sampler2D t_supersampled;
uniform int u_factor;  // K
out vec4 out_radiance;

void main() {
    ivec2 base = ivec2(gl_FragCoord.xy) * u_factor;
    vec4 sum = vec4(0.0);
    for (int y = 0; y < u_factor; ++y)
        for (int x = 0; x < u_factor; ++x)
            sum += texelFetch(t_supersampled, base + ivec2(x, y), 0);
    out_radiance = sum / float(u_factor * u_factor);  // NaN/Inf in any sample stays visible to the guard
}
