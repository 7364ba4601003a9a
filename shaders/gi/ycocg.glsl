#ifndef GI_YCOCG_GLSL
#define GI_YCOCG_GLSL
// YCoCg, the space of the temporal history clamp (gi/temporal.frag, gi/temporal_clamp.frag).
vec3 toYCoCg(vec3 c) {
    return vec3(0.25 * c.r + 0.5 * c.g + 0.25 * c.b, 0.5 * c.r - 0.5 * c.b, -0.25 * c.r + 0.5 * c.g - 0.25 * c.b);
}
vec3 fromYCoCg(vec3 c) { return vec3(c.x + c.y - c.z, c.x + c.z, c.x - c.y - c.z); }
#endif
