// The camera view's sun visibility: view-fitted, texel-snapped cascades in one depth atlas (vbct/passes/
// cascades.py). Each cascade's matrix maps (world - origin) straight to atlas coordinates; its tile rectangle
// keeps the PCF taps inside the tile. The first cascade whose tile holds the point (with a margin for the
// taps) is used: the finest one that covers it. Include before or after common/lights.glsl.
#include "common/shadow_pcf.glsl"
#define MAX_CASCADES 4
uniform int u_cascade_count;
uniform mat4 u_cascade_matrix[MAX_CASCADES];  // (world - origin) -> atlas coordinates [0,1]^3
uniform vec4 u_cascade_tile[MAX_CASCADES];    // atlas rectangle (lo.xy, hi.xy) of each cascade
uniform float u_cascade_texel_world[MAX_CASCADES];  // world size of one texel per cascade
uniform float u_sun_normal_offset;  // normal-offset bias in texels of the cascade used
uniform sampler2DShadow u_cascade_atlas;

float sunVisibility(vec3 worldPos, vec3 normal) {
    vec2 texel = 1.0 / vec2(textureSize(u_cascade_atlas, 0));
    for (int i = 0; i < u_cascade_count; ++i) {
        vec4 tile = u_cascade_tile[i];
        vec3 p = worldPos + normal * (u_cascade_texel_world[i] * u_sun_normal_offset);
        vec3 s = (u_cascade_matrix[i] * vec4(p, 1.0)).xyz;
        vec2 margin = 2.0 * texel;
        if (all(greaterThan(s.xy, tile.xy + margin)) && all(lessThan(s.xy, tile.zw - margin)) && s.z <= 1.0)
            return pcf(u_cascade_atlas, s, texel, tile.xy + 0.5 * texel, tile.zw - 0.5 * texel);
    }
    return 1.0;  // beyond the last cascade (outside the scene): unshadowed
}
