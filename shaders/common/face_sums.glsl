// The per-face sums of directional voxels (common/voxel_accumulators.glsl ACC_DIRECTIONAL), their one encoding
// and decoding, shared by the dense grid / clipmap (voxelize.frag accumulating into images,
// voxel_inject_faces.comp) and the SVO (voxelize.frag appending face records, svo_leaf_accumulate.comp,
// svo_inject.comp), so that both structures hold bit-identical sums for the same fragments.
#ifndef FACE_SUMS_GLSL
#define FACE_SUMS_GLSL
#define ACC_LANE_LIMIT 255u  // albedo weight up to which the 16-bit lanes cannot overflow (128 * 255 < 2^15)

// What a side of unit normal n adds to face f = 2a + (n_a < 0) of axis a, before the fragment's weight:
// q = round(255 c) to the face's weight W and round(255 c n_b) + 2^16 round(255 c n_c) to its packed normal
// sums T (c = |n_a|; b, c the next axes). False when the side adds nothing on that axis (q = 0).
bool face_term(vec3 n, int a, out int f, out uint q, out uint t) {
    float c = abs(n[a]);
    q = uint(round(255.0 * c));
    f = 2 * a + (n[a] < 0.0 ? 1 : 0);
    int t1 = int(round(255.0 * c * n[(a + 1) % 3])), t2 = int(round(255.0 * c * n[(a + 2) % 3]));
    t = uint(t1) + (uint(t2) << 16);  // two 16-bit lanes
    return q != 0u;
}

// The mean normal of face f from its sums (W, packed T1 T2): (sqrt(W^2 - T1^2 - T2^2), T1, T2) in the face's
// axis order, exact for one plane; w = 0 when nothing faces it. Past ACC_LANE_LIMIT units of albedo weight
// the packed lanes may have overflowed: the face's axis stands in for its normal.
vec4 face_normal_of_sums(int f, uint weight_sum, uint packed_sums, uint albedo_weight) {
    float W = float(weight_sum);
    if (W == 0.0) return vec4(0.0);
    int low = int(packed_sums << 16) >> 16;  // sign-extended low lane
    float t1 = float(low), t2 = float((int(packed_sums) - low) >> 16);
    if (albedo_weight > ACC_LANE_LIMIT) t1 = t2 = 0.0;
    float along = sqrt(max(W * W - t1 * t1 - t2 * t2, 0.0));
    int a = f >> 1;
    vec3 n;
    n[a] = ((f & 1) == 0 ? 1.0 : -1.0) * along;
    n[(a + 1) % 3] = t1;
    n[(a + 2) % 3] = t2;
    float len = length(n);
    return len > 0.0 ? vec4(n / len, 1.0) : vec4(0.0);
}

#endif

#if defined(FACE_SUMS_INJECT) && !defined(FACE_SUMS_INJECT_DONE)
#define FACE_SUMS_INJECT_DONE  // (this part may come with a later include of the file, once inject.glsl is in)
// One face of the plain d^2-blend model (the clipmap's and the SVO's faces; no FACE_MEAN): lit with its own mean
// normal n (w = 0: nothing faces it, black) and its own shadow lookup offset along it, emitting by `emitting`
// (the light's own weight: a face stored in front of its surface emits without absorbing) and as opaque as the
// voxel's coverage, on all six faces. Needs common/inject.glsl (inject_irradiance) before it.
vec4 face_blend_value(vec4 n, vec3 P, vec3 albedo, vec3 emission, float offset, float emitting, float opacity,
                      float radiance_scale) {
    vec3 radiance = vec3(0.0);
    if (n.w > 0.0) radiance = albedo / PI * inject_irradiance(P, n.xyz, offset) + emission;
    vec3 stored = min(radiance * radiance_scale, vec3(65504.0));
    return vec4(stored * emitting, opacity);
}
#endif
