// Shared voxelizer, fragment stage: one invocation per covered voxel column; emits voxel fragments to
// exactly one of three outputs (selected by a define, one code path):
//   VOXELIZE_ACCUMULATE  exact integer sums into the accumulator images (dense grid, clipmap level)
//   VOXELIZE_COUNT       only count fragments (the SVO sizes its fragment list from the count)
//   VOXELIZE_APPEND      append packed fragments to a list (SVO); with FACE_RECORDS (directional voxels) the
//                        records of face_record below instead, counted alike by VOXELIZE_COUNT
// Payload: albedo (cut-out texels skipped), normal, emission, coverage weight, two-sidedness.
#include "common/material.glsl"
#include "common/voxel_lattice.glsl"
#ifdef VOXELIZE_ACCUMULATE
#define ACC_WRITE
#include "common/voxel_accumulators.glsl"
#endif
#if (defined(VOXELIZE_ACCUMULATE) && defined(ACC_DIRECTIONAL)) || defined(FACE_RECORDS)
#define FACE_SIDES  // directional voxels: each side's faces are summed (dense, clipmap) or recorded (SVO)
#include "common/face_sums.glsl"
#endif

centroid in vec3 g_lattice;
in vec3 g_normal;
in vec2 g_uv;
flat in int g_material;
flat in int g_axis;
flat in vec4 g_aabb;
flat in vec4 g_plane;
flat in vec2 g_depth_range;

uniform vec3 u_clip_min;
uniform vec3 u_clip_max;
uniform vec3 u_emission_scale;  // emission is stored as 8 bits relative to this per channel
uniform int u_subtract;         // 1: remove this geometry's earlier contribution (modular, hence exact)
uniform float u_raster_offset;  // x of the tile this draw rasterizes in (Voxelizer.run tile): pixel = voxel

uint amount(uint v) { return u_subtract != 0 ? 0u - v : v; }

// counters[0]: voxel fragments emitted, [1]: fragment-shader invocations, [2]: list overflow flag, [3]: the list's
// next free record. VOXELIZE_APPEND counts [2] and [3] only: its list's count is [3] (the SVO reads nothing else),
// and each atomic on these shared words costs (contended by the raster threads; a mover's conservative raster
// makes ~200k records a frame on Sponza, each with a count atomic beside its index atomic before).
layout(std430, binding = 1) coherent buffer Counters { uint counters[]; };
#ifdef VOXELIZE_APPEND
uniform uint u_capacity;
layout(std430, binding = 2) writeonly buffer FragmentList { uvec4 fragments[]; };
#endif

// Whether voxel v lies outside the clip box grown by `ring` voxels. The 1e-4 guards the box's boundary voxels
// against rounding (the clip itself happened before raster).
bool outside_clip(ivec3 v, float ring) {
    return any(lessThan(vec3(v) + 1.0, u_clip_min - ring + 1e-4)) || any(greaterThan(vec3(v), u_clip_max + ring - 1e-4));
}

#ifdef FACE_SIDES
vec3 frag_normal;  // the fragment's unit normal (the directional sums need it unquantised, see face_sums)

// The faces of the side of normal n, for the fragment covering `voxel`: per face f facing n (c = n . e_f > 0),
// the face's weight and the normal's two other components, times c (common/voxel_accumulators.glsl). They go
// to a voxel whose centre lies FACE_IN_FRONT or more in front of the surface: `voxel` itself, or the neighbour
// one step along every axis n leans on (|n_a| >= 0.38: one axis for a wall, two at 45 degrees, three on a cube
// diagonal). So the lit side of a wall thinner than a voxel is never stored in a voxel reaching through to the
// dark side, where a cone there would read it. The neighbour gets the albedo (its own weight) but no coverage:
// its faces are opaque by their light alone, to the cones that look at them (voxel_inject_faces.comp).
// A write lands only in the clip box, by the voxel it writes (`target`), not the fragment's: a box re-voxelized
// from cleared sums (the clipmap) then gets exactly what a whole-level voxelization gives it, the faces that
// fragments just outside the box store in it included (they are rasterized: exact_clip culls 2 voxels out).
// How far (voxels) a centre must lie in front of a surface to hold its faces. With 0 a centre on the plane (a
// 45-degree wall through voxel centres, a wall on the lattice's mid-voxel bounds) held both sides' faces, the
// lit one reaching through to the dark side (two-sided quad at 45 degrees: 5.8 % of the lit side's indirect
// light on the far side), and which side it held flipped with the last bit of rounding. With 0.5 an
// axis-aligned surface's faces always lie in the voxel in front of the one it covers, whatever the lattice's
// phase (45-degree quad 4.0 %, sealed room 1.7 % instead of 2.4 %); the neighbour step (>= 0.38 along n for
// each axis it takes, 0.93 or more in all) lands at least 0.28 voxel in front.
// FACE_MEAN (the dense grid, vbct/passes/voxelize.py Voxelizer): 0.5, and the covered voxel keeps the back of
// moved faces; without it (the clipmap) 0 and no back faces: its inner regions are overwritten by the finer
// level's downsample, and a face moved into one from outside was lost (an emissive panel's lit faces).
// FACE_PROJECTED (with FACE_MEAN): 0, as the clipmap's: the faces moved in front emit without absorbing there
// (voxel_inject_faces.comp), so the covered voxel keeps the opacity where the surface is.
#if defined(FACE_MEAN) && !defined(FACE_PROJECTED)
#define FACE_IN_FRONT 0.5
#else
#define FACE_IN_FRONT 0.0
#endif

// The voxel holding the faces of the side of normal n of a fragment covering `voxel` at `point` (above).
ivec3 face_target(ivec3 voxel, vec3 point, vec3 n) {
    ivec3 target = voxel;
    if (dot(n, vec3(voxel) + 0.5 - point) < FACE_IN_FRONT) {
        target += ivec3(sign(n) * vec3(greaterThanEqual(abs(n), vec3(0.38))));
        if (any(lessThan(target, ivec3(0))) || any(greaterThanEqual(target, u_lattice_dims))) target = voxel;
    }
    return target;
}

#endif

#if defined(VOXELIZE_ACCUMULATE) && defined(ACC_DIRECTIONAL)
// The face weight W and normal sums T of the side of normal n (common/voxel_accumulators.glsl) into texel t.
void face_normal_sums(ivec3 t, vec3 n, uint weight) {
    for (int a = 0; a < 3; ++a) {
        int f;
        uint q, packed_t;
        if (!face_term(n, a, f, q, packed_t)) continue;
        acc_add(ACC_FACE(f, 0), t, amount(q * weight));
        acc_add(ACC_FACE(f, 1), t, amount(packed_t * weight));  // two 16-bit lanes
    }
}

void face_sums(ivec3 voxel, vec3 point, vec3 n, uint weight, uvec3 albedo, uvec3 emission) {
    ivec3 target = face_target(voxel, point, n);
    // When the side's faces move, the covered voxel keeps the faces of its back (-n), without albedo: opaque
    // to cones from behind (voxel_inject_faces.comp), black unless it holds a real back side (a two-sided
    // quad's other side, the same normal), and none of the moved side's light reaches through to the far side.
#ifdef FACE_MEAN
    if (target != voxel && !outside_clip(voxel, 0.0)) face_normal_sums(storage_texel(voxel), -n, weight);
#endif
    if (outside_clip(target, 0.0)) return;
    ivec3 t = storage_texel(target);
    acc_add(ACC_ALBEDO_R, t, amount(albedo.r * weight));
    acc_add(ACC_ALBEDO_G, t, amount(albedo.g * weight));
    acc_add(ACC_ALBEDO_B, t, amount(albedo.b * weight));
    acc_add(ACC_ALBEDO_WEIGHT, t, amount(weight));
#if ACC_CHANNELS > ACC_EMISSION_FIRST
    acc_add(ACC_EMISSION_R, t, amount(emission.r * weight));
    acc_add(ACC_EMISSION_G, t, amount(emission.g * weight));
    acc_add(ACC_EMISSION_B, t, amount(emission.b * weight));
#endif
    face_normal_sums(t, n, weight);
}
#endif

#ifdef FACE_RECORDS
// The SVO's directional fragments (svo_leaf_accumulate.comp SVO_FACES adds them up): what face_sums and the
// coverage add to the dense grid's sums, as records of one voxel each (uvec4):
//   x: packed voxel (10 bits per axis) | covers << 30 (adds `weight` to its coverage) | albedo << 31 (adds the
//      albedo, emission and albedo weight of one side)
//   y: albedo rgb | weight << 24 | face << 27 (7: none)      z: q | emission rgb << 8      w: packed T
// A side's first record carries its albedo, one record per face it adds to (face_term), the coverage rides on
// the first record at the covered voxel or on a record of its own. Same face_target, same clip rule, same
// integers: the SVO's leaf sums equal the dense grid's bit for bit.
void face_record(ivec3 v, bool covers, bool albedo_flag, uint face, uint q, uint packed_t, uint weight,
                 uvec3 albedo, uvec3 emission) {
#ifdef VOXELIZE_APPEND
    uint index = atomicAdd(counters[3], 1u);
    if (index >= u_capacity) { atomicOr(counters[2], 1u); return; }
    uint packed_position = (uint(v.x) << 20) | (uint(v.y) << 10) | uint(v.z);
    fragments[index] = uvec4(packed_position | (covers ? 1u << 30 : 0u) | (albedo_flag ? 1u << 31 : 0u),
                             albedo.r | (albedo.g << 8) | (albedo.b << 16) | (weight << 24) | (face << 27),
                             q | (emission.r << 8) | (emission.g << 16) | (emission.b << 24), packed_t);
#else
    atomicAdd(counters[0], 1u);
#endif
}

// One side's records (its faces in face_target's voxel); true when its first record carried the coverage of
// `voxel` (`covers`: the coverage is still to be recorded; the side's faces are in `voxel` itself).
bool side_records(ivec3 voxel, vec3 n, bool covers, uint weight, uvec3 albedo, uvec3 emission) {
    ivec3 target = face_target(voxel, g_lattice, n);
    if (outside_clip(target, 0.0)) return false;
    bool carry = covers && target == voxel, first = true;
    for (int a = 0; a < 3; ++a) {
        int f;
        uint q, packed_t;
        if (!face_term(n, a, f, q, packed_t)) continue;
        face_record(target, carry && first, first, uint(f), q, packed_t, weight, albedo, emission);
        first = false;
    }
    return carry && !first;
}
#endif

ivec3 from_projection(ivec3 q, int axis) {
    return axis == 0 ? q.zxy : (axis == 1 ? q.yzx : q);
}

void emit(ivec3 voxel, uvec3 albedo, uvec3 normal, uvec3 emission, uint weight, uint two_sided) {
    if (any(lessThan(voxel, ivec3(0))) || any(greaterThanEqual(voxel, u_lattice_dims))) return;
#if defined(VOXELIZE_ACCUMULATE) && defined(ACC_DIRECTIONAL)
    // A fragment one voxel outside the clip box may still store its faces in the box (face_sums).
    if (outside_clip(voxel, 1.0)) return;
    if (!outside_clip(voxel, 0.0)) {
        atomicAdd(counters[0], 1u);
        acc_add(ACC_WEIGHT, storage_texel(voxel), amount(weight));
    }
    face_sums(voxel, g_lattice, frag_normal, weight, albedo, emission);
    if (two_sided != 0u) face_sums(voxel, g_lattice, -frag_normal, weight, albedo, emission);  // both ways
#elif defined(FACE_RECORDS)
    if (outside_clip(voxel, 1.0)) return;  // as above: its faces may still land in the box
    bool covers = !outside_clip(voxel, 0.0);
    if (side_records(voxel, frag_normal, covers, weight, albedo, emission)) covers = false;
    if (two_sided != 0u && side_records(voxel, -frag_normal, covers, weight, albedo, emission)) covers = false;
    if (covers) face_record(voxel, true, false, 7u, 0u, 0u, weight, albedo, emission);
#else
    if (outside_clip(voxel, 0.0)) return;
    atomicAdd(counters[0], 1u);
#if defined(VOXELIZE_ACCUMULATE)
    ivec3 t = storage_texel(voxel);
    acc_add(ACC_ALBEDO_R, t, amount(albedo.r * weight));
    acc_add(ACC_ALBEDO_G, t, amount(albedo.g * weight));
    acc_add(ACC_ALBEDO_B, t, amount(albedo.b * weight));
    acc_add(ACC_NORMAL_X, t, amount(normal.x * weight));
    acc_add(ACC_NORMAL_Y, t, amount(normal.y * weight));
    acc_add(ACC_NORMAL_Z, t, amount(normal.z * weight));
    acc_add(ACC_WEIGHT, t, amount(weight));
    acc_add(ACC_TWO_SIDED, t, amount(two_sided * weight));
#if ACC_CHANNELS > 8
    acc_add(ACC_EMISSION_R, t, amount(emission.r * weight));
    acc_add(ACC_EMISSION_G, t, amount(emission.g * weight));
    acc_add(ACC_EMISSION_B, t, amount(emission.b * weight));
#endif
#elif defined(VOXELIZE_APPEND)
    uint index = atomicAdd(counters[3], 1u);
    if (index >= u_capacity) { atomicOr(counters[2], 1u); return; }
    uint packed_position = (uint(voxel.x) << 20) | (uint(voxel.y) << 10) | uint(voxel.z);
    fragments[index] = uvec4(packed_position,
                             albedo.r | (albedo.g << 8) | (albedo.b << 16) | ((weight | (two_sided << 3)) << 24),
                             normal.x | (normal.y << 8) | (normal.z << 16),
                             emission.r | (emission.g << 8) | (emission.b << 16));
#endif
#endif
}

void main() {
#ifndef VOXELIZE_APPEND
    atomicAdd(counters[1], 1u);
#endif
    vec4 albedo = material_albedo(g_material, g_uv, -1.0);
    if (material_is_hole(g_material, albedo.a)) discard;
    vec2 px = gl_FragCoord.xy - vec2(u_raster_offset, 0.0);  // whole pixels: exact
#ifdef COVERAGE_CONSERVATIVE
    if (px.x < g_aabb.x || px.y < g_aabb.y || px.x > g_aabb.z || px.y > g_aabb.w) discard;
    uint weight = 1u;
#elif defined(COVERAGE_MSAA)
    uint weight = uint(bitCount(gl_SampleMaskIn[0]));
#else
    uint weight = 1u;  // binary: MSAA only generates fragments, each counts once (the thesis)
#endif

    vec3 n = g_normal;
    float len = length(n);
    if (!(len > 1e-6)) {
        n = cross(dFdx(g_lattice), dFdy(g_lattice));
        len = length(n);
        n = len > 1e-20 ? n : vec3(0.0, 1.0, 0.0);
        len = length(n);
    }
    n /= len;
#ifdef FACE_SIDES
    frag_normal = n;
#endif
    uvec3 qa = uvec3(round(clamp(albedo.rgb, 0.0, 1.0) * 255.0));
    uvec3 qn = uvec3(round((n * 0.5 + 0.5) * 255.0));
    uvec3 qe = uvec3(round(clamp(material_injected_emission(g_material) / u_emission_scale, 0.0, 1.0) * 255.0));
    uint two_sided = material_flag(g_material, FLAG_TWO_SIDED) ? 1u : 0u;

    ivec2 pix = ivec2(floor(px));
    vec3 proj = g_axis == 0 ? g_lattice.yzx : (g_axis == 1 ? g_lattice.zxy : g_lattice);
#ifdef COVERAGE_CONSERVATIVE
    // Every voxel of this column that the triangle's plane crosses within the pixel square.
    float z0, z1;
    if (abs(g_plane.z) > 1e-12) {
        float zc = (g_plane.w - g_plane.x * (float(pix.x) + 0.5) - g_plane.y * (float(pix.y) + 0.5)) / g_plane.z;
        float dz = 0.5 * (abs(g_plane.x) + abs(g_plane.y)) / abs(g_plane.z);
        z0 = max(zc - dz, g_depth_range.x);
        z1 = min(zc + dz, g_depth_range.y);
    } else {
        z0 = g_depth_range.x; z1 = g_depth_range.y;
    }
    int k0 = int(floor(z0)), k1 = int(floor(z1));
    for (int k = k0; k <= min(k1, k0 + 3); ++k)
        emit(from_projection(ivec3(pix, k), g_axis), qa, qn, qe, weight, two_sided);
#else
    emit(from_projection(ivec3(pix, int(floor(proj.z))), g_axis), qa, qn, qe, weight, two_sided);
#endif
}
