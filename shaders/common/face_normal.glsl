// A directional voxel face's mean normal from the exact sums (common/voxel_accumulators.glsl ACC_DIRECTIONAL):
// what injection (voxel_inject_faces.comp) lights each face with and the bounces (voxel_bounce.comp) gather
// around. Needs common/voxel_accumulators.glsl and common/voxel_faces.glsl.
// The mean normal of face f from its sums (W, T1, T2): (sqrt(W^2 - T1^2 - T2^2), T1, T2) in the face's axis
// order, exact for one plane; w = 0 when nothing faces it. Past ACC_LANE_LIMIT units of albedo weight the
// packed lanes may have overflowed: the face's axis stands in for its normal.
vec4 face_normal(int f, ivec3 t, uint albedo_weight) {
    float W = float(acc_load(ACC_FACE(f, 0), t));
    if (W == 0.0) return vec4(0.0);
    uint packed_sums = acc_load(ACC_FACE(f, 1), t);
    int low = int(packed_sums << 16) >> 16;  // sign-extended low lane
    float t1 = float(low), t2 = float((int(packed_sums) - low) >> 16);
    if (albedo_weight > ACC_LANE_LIMIT) t1 = t2 = 0.0;
    float along = sqrt(max(W * W - t1 * t1 - t2 * t2, 0.0));
    int a = face_axis(f);
    vec3 n;
    n[a] = face_sign(f) * along;
    n[(a + 1) % 3] = t1;
    n[(a + 2) % 3] = t2;
    float len = length(n);
    return len > 0.0 ? vec4(n / len, 1.0) : vec4(0.0);
}
