// Materials: one SSBO indexed by the per-vertex material id, textures in three sampler2DArrays.
// Layout must match vbct/gpu_scene.py (64 bytes per material, std430).
struct Material {
    vec4 base_color_cutoff;   // rgb base colour factor, alpha cut-off
    vec4 emission_specular;   // rgb emitted radiance, specular weight
    vec4 params;              // x roughness (perceptual)
    ivec4 layers;             // albedo layer, normal layer, specular layer (-1 = none), flags
};
layout(std430, binding = 0) readonly buffer Materials { Material materials[]; };

uniform sampler2DArray u_albedo_tex;    // RGBA8, sRGB-encoded colour, alpha = cut-out mask
uniform sampler2DArray u_normal_tex;    // tangent-space normal maps
uniform sampler2DArray u_specular_tex;  // R8 specular multipliers

#define FLAG_TWO_SIDED 1
#define FLAG_NORMAL_GREEN_DOWN 2
#define FLAG_ALPHA_MASK 4
#define FLAG_INJECT_EMISSION 8

bool material_flag(int id, int flag) { return (materials[id].layers.w & flag) != 0; }

vec3 srgb_to_linear(vec3 c) {
    return mix(c / 12.92, pow((c + 0.055) / 1.055, vec3(2.4)), step(vec3(0.04045), c));
}

#ifdef MATERIAL_UV_GRADIENTS
// The G-buffer resolve (shaders/gbuffer.frag) shades one pixel of whatever triangle the visibility buffer holds:
// implicit derivatives would difference neighbouring pixels of other triangles, so it sets the analytic uv
// derivatives of its own triangle here before sampling, and `lod` < 0 samples with them.
vec2 material_duv_dx = vec2(0.0), material_duv_dy = vec2(0.0);
#endif

// `lod` < 0: the footprint's own mip level (implicit derivatives, or the analytic ones above), else that level.
vec4 material_texture(sampler2DArray s, vec3 tc, float lod) {
    if (lod >= 0.0) return textureLod(s, tc, lod);
#ifdef MATERIAL_UV_GRADIENTS
    return textureGrad(s, tc, material_duv_dx, material_duv_dy);
#else
    return texture(s, tc);
#endif
}

// Base colour (rgb) and coverage alpha; `lod` < 0 as in material_texture.
vec4 material_albedo(int id, vec2 uv, float lod) {
    Material m = materials[id];
    vec4 c = vec4(m.base_color_cutoff.rgb, 1.0);
    if (m.layers.x >= 0) {
        vec3 tc = vec3(uv, float(m.layers.x));
        vec4 t = material_texture(u_albedo_tex, tc, lod);
        c *= vec4(srgb_to_linear(t.rgb), t.a);
    }
    return c;
}

// Cut-out texels are holes: not drawn, not shadowing, not voxelized.
bool material_is_hole(int id, float alpha) {
    return material_flag(id, FLAG_ALPHA_MASK) && alpha < materials[id].base_color_cutoff.a;
}

float material_specular(int id, vec2 uv, float lod) {
    Material m = materials[id];
    float s = m.emission_specular.a;
    if (m.layers.z >= 0 && s > 0.0) {
        vec3 tc = vec3(uv, float(m.layers.z));
        s *= material_texture(u_specular_tex, tc, lod).r;
    }
    return s;
}

float material_roughness(int id) { return clamp(materials[id].params.x, 0.02, 1.0); }
vec3 material_emission(int id) { return materials[id].emission_specular.rgb; }

// Emission that voxels carry (a visible proxy of a point light must not add its light a second time).
vec3 material_injected_emission(int id) {
    return material_flag(id, FLAG_INJECT_EMISSION) ? materials[id].emission_specular.rgb : vec3(0.0);
}

// Normal mapping without stored tangents: a cotangent frame (Schueler 2013) from the screen-space derivatives of
// position (dp1 = d/dx, dp2 = d/dy) and uv (duv1, duv2).
vec3 material_shading_normal(int id, vec3 N, vec2 uv, vec3 dp1, vec3 dp2, vec2 duv1, vec2 duv2) {
    Material m = materials[id];
    if (m.layers.y < 0) return N;
    vec3 t = material_texture(u_normal_tex, vec3(uv, float(m.layers.y)), -1.0).xyz * 2.0 - 1.0;
    if (material_flag(id, FLAG_NORMAL_GREEN_DOWN)) t.y = -t.y;  // DirectX-style map (green = -Y)
    vec3 dp2perp = cross(dp2, N), dp1perp = cross(N, dp1);
    vec3 T = dp2perp * duv1.x + dp1perp * duv2.x;
    vec3 B = dp2perp * duv1.y + dp1perp * duv2.y;
    float scale = max(dot(T, T), dot(B, B));
    if (!(scale > 1e-30)) return N;  // no UV parameterisation here: keep the geometric normal
    float invmax = inversesqrt(scale);
    vec3 n = mat3(T * invmax, B * invmax, N) * t;
    float len = length(n);
    return len > 1e-6 ? n / len : N;
}
