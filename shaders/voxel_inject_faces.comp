// FACE_PROJECTED (with FACE_MEAN): the opacity of a face a surface faces is the coverage alone (below).
// FACE_MEAN (the dense grid): per-face opacity, as below, read by common/voxel_faces.glsl face_blend; without it
// (the clipmap, for now) the voxel's coverage on all six faces and faces in front of their surface transparent.
// Directional injection over the box u_box_min..u_box_max, straight from the exact sums
// (common/voxel_accumulators.glsl, ACC_DIRECTIONAL): each of the six faces is lit with its own mean normal and
// its own shadow lookup, offset along that normal, so the dark face of a wall thinner than a voxel is looked
// up behind the wall and stays dark. Opacity is per face (common/voxel_faces.glsl): what shows on the face --
// a surface facing it (its light; opaque by the voxel's coverage, or by the light itself where the faces lie
// in front of their surface, voxelize.frag face_sums), or the back of a covered surface (black, opaque: a
// one-sided quad is not transparent from behind). A face nothing shows on, a wall's edge-on faces, holds
// nothing. Output: premultiplied radiance * u_radiance_scale and opacity, face f at atlas texel
// t + face_block(f) * u_face_stride + u_out_offset (common/voxel_faces.glsl).
#include "common/brdf.glsl"
#include "common/lights.glsl"
#include "common/sun_inject.glsl"
#include "common/voxel_lattice.glsl"
#include "common/voxel_accumulators.glsl"
#include "common/voxel_faces.glsl"
#include "common/face_normal.glsl"
#include "common/inject.glsl"
#define FACE_SUMS_INJECT
#include "common/face_sums.glsl"
#include "common/region_mask.glsl"
// INJECT_LIST (the clipmap, vbct/passes/voxel_faces.py compact): two passes. 1: every voxel of the box as below,
// but the non-empty ones are appended to a list instead of lit; 2: the listed voxels lit, 64 to a workgroup.
// llvmpipe runs 8 invocations in lockstep, so a lit voxel among empty ones made the others wait through its
// lighting (Sponza's finest clipmap level: 2.4 k of 262 k voxels hold geometry). Each voxel's values are the
// same either way (light_faces), only the order of the work changes.
#if defined(INJECT_LIST) && INJECT_LIST == 2
layout(local_size_x = 64) in;
#else
layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;
#endif
#ifdef INJECT_LIST
layout(std430, binding = 4) buffer InjectList { uint list_count; uint list[]; };  // box-relative, 10 bits an axis
#endif
layout(rgba16f, binding = 5) uniform writeonly image3D u_radiance_out;
layout(std430, binding = 1) coherent buffer Counters { uint counters[]; };  // [6] voxels injected
uniform ivec3 u_box_min;
uniform ivec3 u_box_max;
uniform ivec3 u_out_offset;
uniform int u_face_stride;       // one face block's size at level 0 (N)
uniform float u_radiance_scale;
uniform vec3 u_emission_scale;
uniform float u_bias_voxels;     // shadow lookup offset along each face's normal, in voxels
uniform int u_fractional;        // 1: opacity from MSAA coverage; 0: binary / conservative

// The six faces of voxel v (storage texel t) that holds fragments (w or wa > 0).
void light_faces(ivec3 v, ivec3 t, uint w, uint wa) {
    ivec3 out_t = t + u_out_offset;
    // Coverage from this voxel's own fragments; the faces' light from the fragments whose faces it holds, which
    // may cover the voxel behind it (voxelize.frag face_sums).
    float opacity = u_fractional != 0 ? min(1.0, float(w) / 4.0) : min(float(w), 1.0);
    float emitting = u_fractional != 0 ? min(1.0, float(wa) / 4.0) : min(float(wa), 1.0);
    float inv = 1.0 / (255.0 * max(float(wa), 1.0));
    vec3 albedo = vec3(acc_load(ACC_ALBEDO_R, t), acc_load(ACC_ALBEDO_G, t), acc_load(ACC_ALBEDO_B, t)) * inv;
    vec3 emission = vec3(0.0);
#if ACC_CHANNELS > ACC_EMISSION_FIRST
    emission = vec3(acc_load(ACC_EMISSION_R, t), acc_load(ACC_EMISSION_G, t), acc_load(ACC_EMISSION_B, t)) * inv
               * u_emission_scale;
#endif
    vec3 P = voxel_centre(v);
#ifdef FACE_MEAN
    vec4 normals[6];
    for (int f = 0; f < 6; ++f) normals[f] = face_normal(f, t, max(w, wa));  // w: the kept faces' fragments
    for (int f = 0; f < 6; ++f) {
        vec4 n = normals[f];
        vec4 stored = vec4(0.0);
        if (n.w > 0.0) {
            // A face a surface faces: its light (black without albedo: faces kept where they moved from), opaque
            // by the coverage, or by the light where it lies in front of its surface (voxelize.frag face_sums).
            vec3 radiance = vec3(0.0);
            if (wa > 0u) radiance = albedo / PI * inject_irradiance(P, n.xyz, u_bias_voxels * u_voxel_size) + emission;
#ifdef FACE_PROJECTED
            // Projected coverage: opaque where covered only, so a wall is no thicker than its coverage; light
            // moved in front of its surface emits without absorbing (as the clipmap's faces).
            stored.a = opacity;
            stored.rgb = min(radiance * u_radiance_scale, vec3(65504.0)) * emitting * float(wa > 0u);
#else
            stored.a = max(opacity, emitting * float(wa > 0u));
            stored.rgb = min(radiance * u_radiance_scale, vec3(65504.0)) * stored.a;
#endif
        } else if (normals[f ^ 1].w > 0.0) {
            stored.a = opacity;  // the back of a surface: black, opaque where covered
        }
        imageStore(u_radiance_out, out_t + face_block(f) * u_face_stride, stored);
    }
#else
    // The clipmap's faces (no FACE_MEAN): one opacity, the coverage, on all six faces; a face in front of its
    // surface emits without absorbing.
    for (int f = 0; f < 6; ++f)
        imageStore(u_radiance_out, out_t + face_block(f) * u_face_stride,
                   face_blend_value(face_normal(f, t, wa), P, albedo, emission, u_bias_voxels * u_voxel_size,
                                    emitting, opacity, u_radiance_scale));
#endif
}

void main() {
#if defined(INJECT_LIST) && INJECT_LIST == 2
    if (gl_GlobalInvocationID.x >= list_count) return;
    uint p = list[gl_GlobalInvocationID.x];
    ivec3 v = u_box_min + ivec3(p & 1023u, (p >> 10) & 1023u, p >> 20);
    ivec3 t = storage_texel(v);
    light_faces(v, t, acc_load(ACC_WEIGHT, t), acc_load(ACC_ALBEDO_WEIGHT, t));
#else
    ivec3 v = u_box_min + ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(v, u_box_max)) || outside_region(v)) return;
    ivec3 t = storage_texel(v);
    atomicAdd(counters[6], 1u);
    uint w = acc_load(ACC_WEIGHT, t), wa = acc_load(ACC_ALBEDO_WEIGHT, t);
    if (w == 0u && wa == 0u) {
        ivec3 out_t = t + u_out_offset;
        for (int f = 0; f < 6; ++f) imageStore(u_radiance_out, out_t + face_block(f) * u_face_stride, vec4(0.0));
        return;
    }
#ifdef INJECT_LIST
    ivec3 d = v - u_box_min;
    list[atomicAdd(list_count, 1u)] = uint(d.x) | (uint(d.y) << 10) | (uint(d.z) << 20);
#else
    light_faces(v, t, w, wa);
#endif
#endif
}
