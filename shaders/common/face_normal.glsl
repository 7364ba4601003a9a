// A directional voxel face's mean normal from the exact sums (common/voxel_accumulators.glsl ACC_DIRECTIONAL):
// what injection (voxel_inject_faces.comp) lights each face with and the bounces (voxel_bounce.comp) gather
// around. Needs common/voxel_accumulators.glsl and common/voxel_faces.glsl. The decoding itself is
// common/face_sums.glsl's, which the SVO's leaves (svo_inject.comp) share.
#include "common/face_sums.glsl"

vec4 face_normal(int f, ivec3 t, uint albedo_weight) {
    return face_normal_of_sums(f, acc_load(ACC_FACE(f, 0), t), acc_load(ACC_FACE(f, 1), t), albedo_weight);
}
