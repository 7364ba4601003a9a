// Temporal accumulation of the low-res diffuse cones (indirect rgb, AO in alpha) at full resolution.
// - current: the joint bilateral upsample of this frame's low-res trace (gi/bilateral.glsl); where this
//   frame's jittered low-res sample IS this pixel (bit-equal position), that sample itself ("exact");
// - history: the previous frame's result at the pixel's previous uv (G-buffer motion vectors), fetched
//   bilinearly from the taps that are valid: the same object ID, the previous view depth within
//   u_history_depth of the tap's, the normal within acos(u_history_normal_cos) of the tap's;
// - the history is clamped to the current 3 x 3 low-res neighbourhood (mean +- gamma sigma, rgb in YCoCg,
//   AO on its own; gamma tight while something in the scene moves; the box per low-res texel from
//   gi/temporal_clamp.frag), so lighting that changed (a moving shadow) does not ghost;
// - n counts the exact samples in the history: an exact pixel blends with weight 1 / min(n + 1, N_max);
//   any other pixel keeps its clamped history (n >= 1) or shows the upsampled estimate (n = 0).
#include "gi/bilateral.glsl"
#include "gi/ycocg.glsl"
in vec2 v_texcoord;
uniform sampler2D g_position;
uniform sampler2D g_normal;
uniform sampler2D g_geometric;
uniform sampler2D g_motion;
uniform sampler2D t_lowres;
uniform sampler2D h_color;     // previous frame's outputs
uniform sampler2D h_geo;
uniform sampler2D h_normal;
uniform int u_history_valid;   // 0 on the first frame
uniform float u_max_history;   // N_max
uniform sampler2D t_clamp_lo;  // the history clamp box per low-res texel (gi/temporal_clamp.frag)
uniform sampler2D t_clamp_hi;
uniform float u_history_depth;       // relative
uniform float u_history_normal_cos;
layout(location = 0) out vec4 o_color;   // rgb indirect (E / pi), a AO: the frame's `indirect`
layout(location = 1) out vec4 o_geo;     // x view depth, y object ID (-1: background), z history length n
layout(location = 2) out vec4 o_normal;  // xyz shading normal
#ifdef TEMPORAL_SPECULAR
// --specular-rate gi: the low-res specular cone upsampled with the diffuse term's taps (no history: it changes
// with the view), times the pixel's specular weight (it was traced without it): the frame's `specular`.
uniform sampler2D t_specular_lowres;
uniform sampler2D g_albedo;
layout(location = 3) out vec4 o_specular;
#endif

// History at uv with per-tap validity; w = summed bilinear weight of the valid taps, n their history length.
vec4 fetchHistory(vec2 uv, float object_id, float prev_depth, vec3 n, out float w, out float len) {
    vec2 hsize = vec2(textureSize(h_color, 0));
    vec2 f = uv * hsize - 0.5;
    ivec2 b = ivec2(floor(f));
    vec2 t = f - vec2(b);
    vec4 sum = vec4(0.0);
    w = 0.0;
    len = 0.0;
    for (int k = 0; k < 4; ++k) {
        ivec2 o = ivec2(k & 1, k >> 1);
        ivec2 q = b + o;
        if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, ivec2(hsize)))) continue;
        vec4 g = texelFetch(h_geo, q, 0);
        bool valid = g.y == object_id && abs(g.x - prev_depth) <= u_history_depth * prev_depth
                     && dot(texelFetch(h_normal, q, 0).xyz, n) >= u_history_normal_cos;
        if (!valid) continue;
        float wb = (o.x == 1 ? t.x : 1.0 - t.x) * (o.y == 1 ? t.y : 1.0 - t.y);
        sum += wb * texelFetch(h_color, q, 0);
        len += wb * g.z;
        w += wb;
    }
    if (w > 0.0) { sum /= w; len /= w; }
    return sum;
}

// Clamp to the box gi/temporal_clamp.frag computed for the pixel's low-res block q.
vec4 clampToNeighbourhood(vec4 h, ivec2 q) {
    vec4 y = clamp(vec4(toYCoCg(h.rgb), h.a), texelFetch(t_clamp_lo, q, 0), texelFetch(t_clamp_hi, q, 0));
    return vec4(max(fromYCoCg(y.xyz), 0.0), clamp(y.w, 0.0, 1.0));
}

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 pos = texelFetch(g_position, px, 0);
    if (pos.w == 0.0) {
        o_color = vec4(0.0, 0.0, 0.0, 1.0);
        o_geo = vec4(0.0, -1.0, 0.0, 0.0);
        o_normal = vec4(0.0);
#ifdef TEMPORAL_SPECULAR
        o_specular = vec4(0.0);
#endif
        return;
    }
    vec3 n = texelFetch(g_normal, px, 0).xyz;
    vec3 ng = texelFetch(g_geometric, px, 0).xyz;
    vec4 motion = texelFetch(g_motion, px, 0);
    ivec2 q = px / u_scale;
    bool exact = texelFetch(lr_position, q, 0) == pos;
    Taps taps = bilateralTaps(px, pos.xyz, n, ng);
    vec4 current = exact ? texelFetch(t_lowres, q, 0) : upsampled(t_lowres, taps);
#ifdef TEMPORAL_SPECULAR
    vec3 spec = exact ? texelFetch(t_specular_lowres, q, 0).rgb : upsampled(t_specular_lowres, taps).rgb;
    o_specular = vec4(spec * texelFetch(g_albedo, px, 0).a, 0.0);
#endif

    float hw = 0.0, len = 0.0;
    vec4 history = vec4(0.0);
    if (u_history_valid != 0 && all(greaterThanEqual(motion.xy, vec2(0.0))) && all(lessThanEqual(motion.xy, vec2(1.0))))
        history = fetchHistory(motion.xy, motion.z, motion.w, n, hw, len);
    float n_hist = hw > 0.5 ? floor(len + 0.5) : 0.0;  // under half a valid tap: disocclusion, start over
    vec4 result = current;
    float n_new = exact ? 1.0 : 0.0;
    if (n_hist >= 1.0) {
        history = clampToNeighbourhood(history, q);
        result = exact ? mix(history, current, 1.0 / min(n_hist + 1.0, u_max_history)) : history;
        n_new = exact ? min(n_hist + 1.0, u_max_history) : n_hist;
    }
    o_color = result;
    o_geo = vec4(dot(pos.xyz, u_forward), motion.z, n_new, 0.0);
    o_normal = vec4(n, 0.0);
}
