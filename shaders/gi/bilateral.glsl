// Joint bilateral upsampling of a low-res term to one full-res pixel (Kopf et al. 2007): the four low-res
// taps around the pixel, each weighted by
//   bilinear (taps at their block centres) x depth (the tap's distance from the pixel's tangent plane,
//   relative to the view depth: 1 on the pixel's own plane, 0 from u_depth_tolerance on) x max(0, n.n_i)^p.
// The depth term is measured against the tangent plane rather than along the view ray so that a slanted
// floor, whose samples S pixels apart differ in depth by several per cent at grazing angles, keeps its
// weights, while a tap on another surface in front of or behind it gets none. Where every weight is ~0
// (a pixel whose own surface no bilinear tap sampled) the tap nearest to its plane among the 4 x 4 around
// it is taken as it is: never black, and never a blend across a depth edge.
uniform sampler2D lr_position;
uniform sampler2D lr_normal;
uniform int u_scale;
uniform float u_depth_tolerance;  // relative plane distance at which a tap's weight reaches 0
// p of max(0, n.n_i)^p is 2^NORMAL_SQUARINGS = 8 (a tap 30 degrees off weighs 0.32, 60 degrees off 0.004), taken
// by squaring: llvmpipe's pow (exp2 of log2) was a third of gi_temporal's time at 640x360 (105 -> 70 ms).
const int NORMAL_SQUARINGS = 3;
uniform vec3 u_forward;           // camera forward (view depth)

// The tap of the 4 x 4 low-res texels around the pixel (its bilinear footprint and one ring more) closest to
// the pixel's tangent plane: the fallback where the bilinear taps all sampled other surfaces (at S = 4 the
// nearest-depth pick of every block around a background pixel next to a foreground edge can be foreground).
// ivec2(-1): none has geometry (or ``taps`` is 0: the pixel needs no fallback). The search is a loop of
// ``taps`` iterations rather than a call under an if: llvmpipe runs an if's body under a lane mask even when no
// lane takes it, but leaves a loop once no lane goes on, so the 16 fetches cost only where a pixel needs them.
ivec2 nearestTap(ivec2 b, vec3 pos, vec3 ng, float z, int taps) {
    ivec2 lsize = textureSize(lr_position, 0);
    ivec2 nearest = ivec2(-1);
    float nearest_d = 3.0e38;
    for (int k = 0; k < taps; ++k) {
        ivec2 q = clamp(b + ivec2(k & 3, k >> 2) - 1, ivec2(0), lsize - 1);
        vec4 lp = texelFetch(lr_position, q, 0);
        float d = abs(dot(lp.xyz - pos, ng)) / z;
        if (lp.w != 0.0 && d < nearest_d) { nearest_d = d; nearest = q; }
    }
    return nearest;
}

// One full-res pixel's upsampling taps, the same for every low-res term upsampled there (gi_temporal does
// the diffuse and the specular term with one set): the four texels' weights, or the nearest texel where they
// all vanish.
struct Taps { ivec2 q[4]; vec4 w; float wsum; ivec2 nearest; };

Taps bilateralTaps(ivec2 px, vec3 pos, vec3 n, vec3 ng) {
    ivec2 lsize = textureSize(lr_position, 0);
    vec2 f = (vec2(px) + 0.5) / float(u_scale) - 0.5;
    ivec2 b = ivec2(floor(f));
    vec2 t = f - vec2(b);
    float z = max(dot(pos, u_forward), 1e-30);
    Taps taps;
    taps.wsum = 0.0;
    for (int k = 0; k < 4; ++k) {
        ivec2 o = ivec2(k & 1, k >> 1);
        ivec2 q = clamp(b + o, ivec2(0), lsize - 1);
        taps.q[k] = q;
        taps.w[k] = 0.0;
        vec4 lp = texelFetch(lr_position, q, 0);
        if (lp.w == 0.0) continue;  // no geometry sampled there
        float wb = (o.x == 1 ? t.x : 1.0 - t.x) * (o.y == 1 ? t.y : 1.0 - t.y);
        float wz = max(0.0, 1.0 - abs(dot(lp.xyz - pos, ng)) / z / u_depth_tolerance);
        float wn = max(0.0, dot(n, texelFetch(lr_normal, q, 0).xyz));
        for (int i = 0; i < NORMAL_SQUARINGS; ++i) wn *= wn;
        taps.w[k] = wb * wz * wn;
        taps.wsum += taps.w[k];
    }
    taps.nearest = nearestTap(b, pos, ng, z, taps.wsum > 1e-3 ? 0 : 16);
    return taps;
}

vec4 upsampled(sampler2D lowres, Taps taps) {
    if (taps.wsum > 1e-3) {
        vec4 sum = vec4(0.0);
        for (int k = 0; k < 4; ++k)
            if (taps.w[k] > 0.0) sum += taps.w[k] * texelFetch(lowres, taps.q[k], 0);
        return sum / taps.wsum;
    }
    return taps.nearest.x >= 0 ? texelFetch(lowres, taps.nearest, 0) : vec4(0.0, 0.0, 0.0, 1.0);
}

vec4 bilateralUpsample(sampler2D lowres, ivec2 px, vec3 pos, vec3 n, vec3 ng) {
    return upsampled(lowres, bilateralTaps(px, pos, n, ng));
}
