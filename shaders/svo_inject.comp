// SVO radiance injection into the leaves: the shared injection (common/inject.glsl) at each leaf's voxel
// centre. Output: the leaf's node value, premultiplied radiance *
// u_radiance_scale and opacity, rounded to fp16 like the dense grid's radiance texture. Reruns alone when
// the lights change (the attributes are static).
// SVO_FACES (directional voxels): straight from the leaf's exact sums, as the dense grid's
// voxel_inject_faces.comp (its plain d^2-blend branch, the same common/face_sums.glsl functions): each face lit
// with its own mean normal and its own shadow lookup offset along it, the coverage as opacity on all six faces;
// six face values per leaf in the node-face image (shaders/structures/svo.glsl).
#define SVO_BUILD
#include "structures/svo.glsl"
#include "common/brdf.glsl"
#include "common/lights.glsl"
#include "common/sun_inject.glsl"
#include "common/inject.glsl"
#ifdef SVO_FACES
#define FACE_SUMS_INJECT
#include "common/face_sums.glsl"
#endif
layout(local_size_x = 64) in;
layout(std430, binding = 1) readonly buffer LeafPosition { uint leaf_position[]; };
#ifdef SVO_FACES
layout(std430, binding = 2) readonly buffer LeafAlbedo { uvec4 acc_albedo[]; };  // r g b sums, coverage weight
layout(std430, binding = 5) readonly buffer LeafFaces { uint acc_faces[]; };     // 13 per leaf
#ifdef HAS_EMISSION
layout(std430, binding = 0) readonly buffer LeafEmission { uvec4 acc_emission[]; };
#endif
layout(rgba16f, binding = 0) uniform writeonly image3D u_node_faces;  // svo_node_face_texel
uniform int u_fractional;  // 1: opacity from MSAA coverage; 0: binary / conservative
#else
layout(std430, binding = 2) readonly buffer LeafAttributes { uvec4 attributes[]; };
layout(std430, binding = 6) buffer NodeValues { vec4 node_values[]; };  // by brick index
#endif
uniform uint u_count;  // leaves (SVO_NODE_LIST: listed leaf nodes)
#ifdef SVO_NODE_LIST
// Static/dynamic segregation (vbct/structures/svo/segregation.py): only the listed leaf nodes (svo_select.comp).
layout(std430, binding = 7) readonly buffer NodeList { uint node_list[]; };
uniform uint u_list_base;
#endif
uniform vec3 u_lattice_origin;
uniform float u_voxel_size;
uniform float u_radiance_scale;
uniform vec3 u_emission_scale;
uniform float u_bias_voxels;

vec3 leaf_centre(uint leaf) {
    uint pp = leaf_position[leaf];
    uvec3 v = uvec3(pp >> 20, pp >> 10, pp) & 0x3FFu;
    return u_lattice_origin + (vec3(v) + 0.5) * u_voxel_size;
}

// The leaf of thread t: t itself, or the leaf of the t-th listed node.
uint thread_leaf(uint t) {
#ifdef SVO_NODE_LIST
    return node_child[node_list[u_list_base + t]] & SVO_PTR;
#else
    return t;
#endif
}

#ifdef SVO_FACES
void main() {
    uint t = svo_thread_index(64u);
    if (t >= u_count) return;
    uint leaf = thread_leaf(t);
    uvec4 a = acc_albedo[leaf];
    uint w = a.w, wa = acc_faces[leaf * 13u + 12u];
    float opacity = u_fractional != 0 ? min(1.0, float(w) / 4.0) : min(float(w), 1.0);
    float emitting = u_fractional != 0 ? min(1.0, float(wa) / 4.0) : min(float(wa), 1.0);
    float inv = 1.0 / (255.0 * max(float(wa), 1.0));
    vec3 albedo = vec3(a.xyz) * inv;
    vec3 emission = vec3(0.0);
#ifdef HAS_EMISSION
    emission = vec3(acc_emission[leaf].xyz) * inv * u_emission_scale;
#endif
    vec3 P = leaf_centre(leaf);
    uint brick = u_svo_leaf_brick_base + leaf;
    for (int f = 0; f < 6; ++f) {
        vec4 n = face_normal_of_sums(f, acc_faces[leaf * 13u + uint(2 * f)], acc_faces[leaf * 13u + uint(2 * f + 1)],
                                     wa);
        vec4 value = face_blend_value(n, P, albedo, emission, u_bias_voxels * u_voxel_size, emitting, opacity,
                                      u_radiance_scale);
        imageStore(u_node_faces, svo_node_face_texel(brick, f), value);
    }
}
#else
void main() {
    uint t = svo_thread_index(64u);
    if (t >= u_count) return;
    uint leaf = thread_leaf(t);
    uvec4 at = attributes[leaf];
    vec4 albedo = unpackUnorm4x8(at.x);
    uint out_index = u_svo_leaf_brick_base + leaf;
    if (albedo.a == 0.0) { node_values[out_index] = vec4(0.0); return; }
    vec3 P = leaf_centre(leaf);
    vec3 emission = vec3(unpackHalf2x16(at.z), unpackHalf2x16(at.w).x) * u_emission_scale;
    vec4 value = inject_voxel(P, albedo, unpackUnorm4x8(at.y), emission, u_voxel_size, u_bias_voxels,
                              u_radiance_scale);
    // fp16 like the dense radiance texture, so both structures start from the same leaf values
    node_values[out_index] = vec4(unpackHalf2x16(packHalf2x16(value.xy)), unpackHalf2x16(packHalf2x16(value.zw)));
}
#endif
