// Injection's sun visibility: the map fitted to the lattice being injected (vbct/passes/sun_inject.py), with
// >= 2 texels per voxel of that lattice, so voxels outside the camera view are shadowed as well as those in
// it. The one entry point is sunVisibility(worldPos, normal): worldPos relative to the origin the lights were
// bound with (the lattice origin), normal a unit vector; the lookup moves u_sun_normal_offset texels along it.
#include "common/shadow_pcf.glsl"
uniform mat4 u_inject_sun_matrix;        // (world - origin) -> shadow texture coordinates [0,1]^3
uniform float u_inject_sun_texel_world;  // world size of one texel
uniform float u_sun_normal_offset;       // normal-offset bias in texels
uniform sampler2DShadow u_inject_sun_shadow;

float sunVisibility(vec3 worldPos, vec3 normal) {
    vec3 p = worldPos + normal * (u_inject_sun_texel_world * u_sun_normal_offset);
    vec3 s = (u_inject_sun_matrix * vec4(p, 1.0)).xyz;
    if (any(lessThan(s, vec3(0.0))) || any(greaterThan(s, vec3(1.0)))) return 1.0;  // outside the scene's light
    vec2 texel = 1.0 / vec2(textureSize(u_inject_sun_shadow, 0));
    return pcf(u_inject_sun_shadow, s, texel, vec2(0.5) * texel, vec2(1.0) - 0.5 * texel);
}
