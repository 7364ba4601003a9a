// The one cone tracer. A structure plugs in through "structure.glsl" (an alias the host resolves), which
// defines TraceState, initTraceState, sampleVoxels(state, worldPos, diameter) -> premultiplied
// (radiance * u_radiance_scale, opacity), and voxelSizeAt(worldPos): the finest voxel it resolves there
// (constant for dense and SVO; growing with the distance to the camera for the clipmap).
//
// March: front-to-back emission-absorption, the step tied to the cone diameter (step = max(u_step_factor *
// diameter, u_min_step), so an aperture of 0 still terminates), opacity corrected for the step length,
// stops at u_max_distance, one filter reach outside the structure's bounds, or when opacity reaches 0.99.
// AO accumulates the same samples' opacity with the distance falloff 1 / (1 + lambda * t).
// Surface-aware footprint: a sample's trilinear filter (one texel of its level on each side, and the surface
// lies anywhere inside its own texel) must not reach back to the surface the cone starts on, so the diameter
// is capped by a third of the sample's height above that surface's tangent plane. Without the cap an open
// plane occludes itself (measured AO 0.15 with no cap, 0.65 with height / 2, instead of 1) because wide cones
// read coarse texels that contain the plane. The cap binds for every t once the full aperture exceeds
// 2 atan(cos(theta) / 6) (theta: the cone's angle to the normal; 18 degrees for the 6-cone set's steepest
// cone): above ~20-25 degrees --aperture no longer changes the image. bench/results/cone_footprint.md measures
// the alternatives (the other rules' code is in commit c25e502); none keeps today's tests passing.
#ifndef CONE_CAP_DIV
#define CONE_CAP_DIV 3.0  // the cap: diameter <= height / CONE_CAP_DIV (bench/cone_footprint.py varies it)
#endif
uniform float u_min_step;          // world units (half the finest voxel)
uniform float u_max_distance;      // world units
uniform float u_ao_lambda;         // 1 / world units
uniform vec3 u_trace_min;          // bounds of the structure (world)
uniform vec3 u_trace_max;
uniform float u_radiance_unscale;  // 1 / the structure's radiance scale

struct ConeResult {
    vec3 radiance;     // incoming radiance along the cone (unscaled)
    float opacity;     // accumulated opacity
    float occlusion;   // AO-weighted opacity
};

ConeResult traceCone(vec3 origin, vec3 dir, float tan_half, float start, float step_factor, float max_dist,
                     vec3 surface_point, vec3 surface_normal) {
    TraceState state;
    initTraceState(state, origin, dir);
    vec3 color = vec3(0.0);
    float alpha = 0.0, occlusion = 0.0;
    float t = start;
    for (int i = 0; i < 512 && t < max_dist && alpha < 0.99; ++i) {
        vec3 p = origin + dir * t;
        float height = dot(p - surface_point, surface_normal);
        float diameter = max(min(2.0 * tan_half * t, height / CONE_CAP_DIV), max(2.0 * u_min_step, voxelSizeAt(p)));
        // Past the bounds by more than the filter's reach nothing can be seen (surfaces on the boundary
        // texels still are: the border colour is 0, so the last texels' filter tails count).
        if (any(lessThan(p, u_trace_min - diameter)) || any(greaterThan(p, u_trace_max + diameter))) break;
        float step_len = max(step_factor * diameter, u_min_step);
        vec4 s = sampleVoxels(state, p, diameter);
        // The sample stands for a slab `diameter` thick; the step may cover more or less of it.
        float a = 1.0 - pow(max(1.0 - s.a, 0.0), step_len / diameter);
#if defined(DENSE_FACES) || defined(SVO_FACES)
        // Directional faces may emit in front of their surface where nothing absorbs (structures/dense.glsl;
        // the SVO's face bricks likewise, 2.5 % of atrium's face texels): the limit of a / s.a for small
        // opacity, k (1 - (k - 1) s.a / 2) with k = step / diameter. Dropping that radiance at s.a = 0 only
        // made the image jump with weights of 1e-5 (tests/test_svo_layout.py).
        float k = step_len / diameter;
        vec3 c = s.rgb * (s.a > 1e-3 ? a / s.a : k * (1.0 - 0.5 * (k - 1.0) * s.a));
#else
        vec3 c = s.a > 0.0 ? s.rgb * (a / s.a) : vec3(0.0);
#endif
        color += (1.0 - alpha) * c;
        occlusion += (1.0 - alpha) * a / (1.0 + u_ao_lambda * t);
        alpha += (1.0 - alpha) * a;
        t += step_len;
    }
    return ConeResult(color * u_radiance_unscale, alpha, occlusion);
}

// An orthonormal basis around n (Duff et al. 2017).
mat3 basisAround(vec3 n) {
    float sgn = n.z >= 0.0 ? 1.0 : -1.0;
    float a = -1.0 / (sgn + n.z);
    float b = n.x * n.y * a;
    vec3 t = vec3(1.0 + sgn * n.x * n.x * a, sgn * b, -sgn * n.x);
    vec3 bt = vec3(b, sgn + n.y * n.y * a, -n.y);
    return mat3(t, bt, n);
}
