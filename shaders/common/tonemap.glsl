// THE tone map, identical to vbct/metrics.py tonemap(): exposure * 0.6, ACES fit (Narkowicz), sRGB encode.
vec3 tonemap_aces_srgb(vec3 hdr, float exposure) {
    vec3 x = max(hdr, 0.0) * (exposure * 0.6);
    vec3 y = clamp(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0);
    return mix(y * 12.92, 1.055 * pow(y, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), y));
}
