#ifndef SHADOW_PCF_GLSL
#define SHADOW_PCF_GLSL
// 3x3 percentage-closer filtering over a sampler2DShadow (each tap is itself a hardware 2x2 compare), the taps
// clamped into [lo, hi] so an atlas tile never reads its neighbour. Shared by the sun and point-light maps.
float pcf(sampler2DShadow map, vec3 coord, vec2 texel, vec2 lo, vec2 hi) {
    float sum = 0.0;
    for (int y = -1; y <= 1; ++y)
        for (int x = -1; x <= 1; ++x)
            sum += texture(map, vec3(clamp(coord.xy + vec2(x, y) * texel, lo, hi), coord.z));
    return sum / 9.0;
}
#endif
