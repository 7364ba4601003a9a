// Exact voxel accumulation: per-voxel integer sums in r32ui images (channel tiles, below), resolved to float by a separate pass.
// Every fragment adds q = round(255 * value) * w per channel (8-bit quantised albedo, normal and emission
// relative to u_emission_scale; w = coverage weight 1..4), so sums are exact, order-independent, bit-identical
// between runs, and subtractable (a moving object's old contribution is removed with the same values).
// Overflow bound: MAX_WEIGHT_PER_VOXEL (common/voxel_weight.glsl).
#include "common/voxel_weight.glsl"
#ifdef ACC_DIRECTIONAL
// Directional voxels (VXGI; the sums' encoding: common/face_sums.glsl): shared albedo and coverage, then per face f (+x -x +y -y +z -z) two sums over the
// fragments facing it, each fragment weighted by w * c with c = max(0, n . e_f):
//   ACC_FACE(f, 0) = sum round(255 c) w                                   (the face's weight W)
//   ACC_FACE(f, 1) = sum (round(255 c n_b) + 2^16 round(255 c n_c)) w     (b, c = the next axes)
// The second packs two signed sums T1, T2 in 16-bit lanes of one modular 32-bit sum: exact and subtractable
// like the others, and decodable while |T| < 2^15 (a lane gains at most 128 w per fragment: up to 255 units of
// albedo weight; past that the face falls back to its axis as normal, see voxel_inject_faces.comp). The face's
// mean normal is (sqrt(W^2 - T1^2 - T2^2), T1, T2) in (a, b, c) order: exact for a voxel holding one plane.
// A side's faces live in a voxel whose centre is in front of the surface (voxelize.frag face_sums), which may
// be the covered voxel's neighbour: so albedo has its own weight (ACC_ALBEDO_WEIGHT, every voxel holding faces
// of the fragment) apart from the coverage (ACC_WEIGHT, the voxels the fragment covers: the opacity).
// 17 channels (20 with emission) = 68 bytes per voxel: channels 0..15 in two 2x2x2-tiled images, 16 in a third
// of one tile, emission along z of a fourth (vbct/structures/lattice.py).
#define ACC_ALBEDO_R 0
#define ACC_ALBEDO_G 1
#define ACC_ALBEDO_B 2
#define ACC_WEIGHT 3
#define ACC_FACE(f, k) (4 + 2 * (f) + (k))
#define ACC_ALBEDO_WEIGHT 16
#define ACC_EMISSION_R 17
#define ACC_EMISSION_G 18
#define ACC_EMISSION_B 19
#define ACC_EMISSION_FIRST 17
#ifndef ACC_CHANNELS
#define ACC_CHANNELS 17
#endif
#else
#define ACC_ALBEDO_R 0
#define ACC_ALBEDO_G 1
#define ACC_ALBEDO_B 2
#define ACC_NORMAL_X 3
#define ACC_NORMAL_Y 4
#define ACC_NORMAL_Z 5
#define ACC_WEIGHT 6
#define ACC_TWO_SIDED 7
#define ACC_EMISSION_R 8
#define ACC_EMISSION_G 9
#define ACC_EMISSION_B 10

#define ACC_EMISSION_FIRST 8
#ifndef ACC_CHANNELS
#define ACC_CHANNELS 8
#endif

#endif

#ifdef ACC_BUFFER
// A dense mover's record (vbct/structures/dense_movers.py): the same channels in one SSBO, channel-major over
// a u_acc_tile box, summed with buffer atomics -- llvmpipe's are much cheaper than its image atomics, and the
// record only feeds the replay pass (shaders/voxel_replay.comp), which adds it to the images.
layout(std430, binding = 3) coherent buffer AccRecord { uint acc_record[]; };
uniform ivec3 u_acc_tile;  // the record's box

void acc_add(int c, ivec3 t, uint value) {
    atomicAdd(acc_record[((c * u_acc_tile.z + t.z) * u_acc_tile.y + t.y) * u_acc_tile.x + t.x], value);
}
#else
#ifdef ACC_WRITE
#define ACC_QUALIFIER coherent
#else
#define ACC_QUALIFIER readonly
#endif
// Channels are tiles of one r32ui image (GL guarantees only 8 image units and 8 image uniforms per stage,
// NVIDIA exposes no more): channel c < 8 of storage texel t lives in u_acc at t + u_acc_tile * (c&1, c>>1&1,
// c>>2) (2x2x2 tiles), the emission channels 8..10 in u_acc_emission at t + u_acc_tile * (0, 0, c-8).
// Image units 0 and 1 (vbct/passes/voxelize.py).
layout(r32ui, binding = 0) uniform ACC_QUALIFIER uimage3D u_acc;
#ifdef ACC_DIRECTIONAL
layout(r32ui, binding = 1) uniform ACC_QUALIFIER uimage3D u_acc_faces;
layout(r32ui, binding = 2) uniform ACC_QUALIFIER uimage3D u_acc_faces2;
#if ACC_CHANNELS > ACC_EMISSION_FIRST
layout(r32ui, binding = 3) uniform ACC_QUALIFIER uimage3D u_acc_emission;
#endif
#elif ACC_CHANNELS > 8
layout(r32ui, binding = 1) uniform ACC_QUALIFIER uimage3D u_acc_emission;
#endif
uniform ivec3 u_acc_tile;  // one channel's tile: the storage size

ivec3 acc_texel(int c, ivec3 t) {
#ifdef ACC_DIRECTIONAL
    if (c >= ACC_EMISSION_FIRST) return t + ivec3(0, 0, u_acc_tile.z * (c - ACC_EMISSION_FIRST));
    if (c == ACC_ALBEDO_WEIGHT) return t;
    return t + u_acc_tile * ivec3(c & 1, (c >> 1) & 1, (c >> 2) & 1);
#else
    return c < 8 ? t + u_acc_tile * ivec3(c & 1, (c >> 1) & 1, c >> 2) : t + ivec3(0, 0, u_acc_tile.z * (c - 8));
#endif
}

#ifdef ACC_WRITE
void acc_add(int c, ivec3 t, uint value) {
#if ACC_CHANNELS > ACC_EMISSION_FIRST
    if (c >= ACC_EMISSION_FIRST) { imageAtomicAdd(u_acc_emission, acc_texel(c, t), value); return; }
#endif
#ifdef ACC_DIRECTIONAL
    if (c >= 16) { imageAtomicAdd(u_acc_faces2, acc_texel(c, t), value); return; }
    if (c >= 8) { imageAtomicAdd(u_acc_faces, acc_texel(c, t), value); return; }
#endif
    imageAtomicAdd(u_acc, acc_texel(c, t), value);
}
#else
uint acc_load(int c, ivec3 t) {
#if ACC_CHANNELS > ACC_EMISSION_FIRST
    if (c >= ACC_EMISSION_FIRST) return imageLoad(u_acc_emission, acc_texel(c, t)).r;
#endif
#ifdef ACC_DIRECTIONAL
    if (c >= 16) return imageLoad(u_acc_faces2, acc_texel(c, t)).r;
    if (c >= 8) return imageLoad(u_acc_faces, acc_texel(c, t)).r;
#endif
    return imageLoad(u_acc, acc_texel(c, t)).r;
}
#endif

#endif  // ACC_BUFFER
