// SVO leaves: exact integer sums -> attributes, exactly as shaders/voxel_resolve.comp does for the dense
// grid (same formulas; rgba8 quantisation through packUnorm4x8 like the dense grid's rgba8 images).
//   attributes[leaf] = (albedo rgb + opacity, normal * 0.5 + 0.5 + two-sided fraction, emission rg, b)
#define SVO_BUILD
#include "structures/svo.glsl"
#include "common/voxel_weight.glsl"
layout(local_size_x = 256) in;
layout(std430, binding = 1) coherent buffer Counters { uint counters[]; };  // [4] resolved, [5] overflow
layout(std430, binding = 6) readonly buffer LeafAlbedo { uvec4 acc_albedo[]; };
#ifdef SVO_FACES
layout(std430, binding = 7) readonly buffer LeafFaces { uint acc_faces[]; };  // 13 per leaf, 12: albedo weight
#else
layout(std430, binding = 7) readonly buffer LeafNormal { uvec4 acc_normal[]; };
#endif
#ifdef HAS_EMISSION
layout(std430, binding = 0) readonly buffer LeafEmission { uvec4 acc_emission[]; };
#endif
layout(std430, binding = 2) writeonly buffer LeafAttributes { uvec4 attributes[]; };
uniform uint u_count;       // leaves
uniform int u_fractional;   // 1: opacity from MSAA coverage; 0: binary

void main() {
    uint leaf = svo_thread_index(256u);
    if (leaf >= u_count) return;
    uvec4 a = acc_albedo[leaf];
    uint w = a.w;
    atomicAdd(counters[4], 1u);
    if (w > MAX_WEIGHT_PER_VOXEL) atomicOr(counters[5], 1u);
#ifdef SVO_FACES
    // Directional voxels: injection reads the sums themselves (svo_inject.comp SVO_FACES), as the dense grid's
    // voxel_inject_faces.comp does; here only the count and the overflow check of the albedo weight.
    if (acc_faces[leaf * 13u + 12u] > MAX_WEIGHT_PER_VOXEL) atomicOr(counters[5], 1u);
#else
    uvec4 n4 = acc_normal[leaf];
    if (w == 0u) {  // only hand-built fragments of weight 0 get here
        attributes[leaf] = uvec4(0u, packUnorm4x8(vec4(0.5, 0.5, 0.5, 0.0)), 0u, 0u);
        return;
    }
    float inv = 1.0 / (255.0 * float(w));
    vec3 albedo = vec3(a.xyz) * inv;
    vec3 n = vec3(n4.xyz) * inv * 2.0 - 1.0;
    float two_sided = float(n4.w) / float(w);
    float opacity = u_fractional != 0 ? min(1.0, float(w) / 4.0) : 1.0;
    vec3 e = vec3(0.0);
#ifdef HAS_EMISSION
    e = vec3(acc_emission[leaf].xyz) * inv;
#endif
    attributes[leaf] = uvec4(packUnorm4x8(vec4(albedo, opacity)), packUnorm4x8(vec4(n * 0.5 + 0.5, two_sided)),
                             packHalf2x16(e.rg), packHalf2x16(vec2(e.b, 0.0)));
#endif
}
