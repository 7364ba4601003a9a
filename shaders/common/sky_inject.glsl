// Injection's sky light with its visibility (vbct/passes/sky_inject.py): SKY_INJECT_DIRECTIONS depth maps over
// the sphere, fitted to the lattice being injected, in one atlas of SKY_ATLAS_X x SKY_ATLAS_Y tiles. A face of
// normal n gets E = pi * sum_k L(d_k) max(0, n.d_k) vis_k / sum_k max(0, n.d_k): the quadrature normalised per
// normal, so an unoccluded constant sky gives exactly pi L. Positions relative to the lights' origin (the
// lattice origin), the lookup offset along n as the sun's.
#include "common/sky.glsl"
#define SKY_INJECT_DIRECTIONS 24
#define SKY_ATLAS_X 6
#define SKY_ATLAS_Y 4
uniform int u_sky_inject_count;                           // 0: no sky (nothing is added)
uniform vec3 u_sky_inject_dirs[SKY_INJECT_DIRECTIONS];    // unit, towards the sky
uniform mat4 u_sky_inject_matrix[SKY_INJECT_DIRECTIONS];  // (world - origin) -> tile texture coordinates
uniform sampler2D u_sky_inject_depth;                     // the atlas's raw depths

// 2x2 percentage-closer filter by hand: texelFetch of the raw depths (no compare sampler: in llvmpipe's compute
// shaders a sampler2DShadow lookup inside this loop returned wrong values for 3 of every 4 invocations along x).
float skyInjectVisibility(int k, vec3 p) {
    vec3 s = (u_sky_inject_matrix[k] * vec4(p, 1.0)).xyz;
    if (any(lessThan(s, vec3(0.0))) || any(greaterThan(s, vec3(1.0)))) return 1.0;  // nothing casts there
    int tile = textureSize(u_sky_inject_depth, 0).y / SKY_ATLAS_Y;
    ivec2 base = ivec2(k % SKY_ATLAS_X, k / SKY_ATLAS_X) * tile;
    vec2 t = s.xy * float(tile) - 0.5;
    ivec2 i0 = ivec2(floor(t));
    vec2 f = t - vec2(i0);
    float lit[4];
    for (int j = 0; j < 4; ++j) {
        // clamped into the tile: no tap reads a neighbouring direction
        ivec2 texel = base + clamp(i0 + ivec2(j & 1, j >> 1), ivec2(0), ivec2(tile - 1));
        lit[j] = s.z <= texelFetch(u_sky_inject_depth, texel, 0).r ? 1.0 : 0.0;
    }
    return mix(mix(lit[0], lit[1], f.x), mix(lit[2], lit[3], f.x), f.y);
}

// Sky irradiance on a one-sided surface of unit normal n at P (the lookup moved `offset` along n).
vec3 skyInjectIrradiance(vec3 P, vec3 n, float offset) {
    vec3 sum = vec3(0.0);
    float weight = 0.0;
    for (int k = 0; k < u_sky_inject_count; ++k) {
        vec3 d = u_sky_inject_dirs[k];
        float c = max(dot(n, d), 0.0);
        if (c == 0.0) continue;  // below the face's horizon: adds nothing, so its 4 depth fetches are skipped
        weight += c;
        sum += c * skyRadiance(d) * skyInjectVisibility(k, P + n * offset);
    }
    return weight > 0.0 ? 3.14159265358979 * sum / weight : vec3(0.0);
}
