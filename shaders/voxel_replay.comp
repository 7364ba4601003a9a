// Dense grid, moving objects (vbct/structures/dense_movers.py): one object's update replayed from its records
// instead of re-rasterizing the old pose. Per voxel of the union of the old and new boxes and per channel:
// sums += new record - old record (modular uint arithmetic, so exactly what subtracting at the old pose and
// adding at the new one gives), and the old record is zeroed for its next use. Records: every channel over a
// u_record_side^3 box, channel-major, the box's min corner at index 0 (vbct/structures/lattice.py).
// REPLAY_TOROIDAL (a clipmap level, vbct/structures/clipmap/movers.py): the sums are addressed through the
// level's toroidal storage (common/voxel_lattice.glsl), and the old record is subtracted only inside u_kept_min..
// u_kept_max (the voxels the level kept; the rest were voxelized afresh without it), though zeroed everywhere.
#define ACC_WRITE
#include "common/voxel_accumulators.glsl"
#ifdef REPLAY_TOROIDAL
#include "common/voxel_lattice.glsl"
uniform ivec3 u_kept_min;
uniform ivec3 u_kept_max;
#endif
layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;
layout(std430, binding = 4) coherent buffer OldRecord { uint old_record[]; };
layout(std430, binding = 5) readonly buffer NewRecord { uint new_record[]; };
uniform ivec3 u_box_min;       // the union box, lattice voxels (the dense grid: storage texel = voxel)
uniform ivec3 u_box_max;
uniform ivec3 u_old_min;       // old box (empty when min == max: nothing to remove)
uniform ivec3 u_old_max;
uniform ivec3 u_new_min;       // new box (empty: nothing to add)
uniform ivec3 u_new_max;
uniform int u_record_side;

bool inside(ivec3 v, ivec3 lo, ivec3 hi) {
    return all(greaterThanEqual(v, lo)) && all(lessThan(v, hi));
}

int record_index(int c, ivec3 r) {
    return ((c * u_record_side + r.z) * u_record_side + r.y) * u_record_side + r.x;
}

void main() {
    ivec3 v = u_box_min + ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(v, u_box_max))) return;
    bool in_old = inside(v, u_old_min, u_old_max), in_new = inside(v, u_new_min, u_new_max);
    for (int c = 0; c < ACC_CHANNELS; ++c) {
        uint delta = 0u;
        if (in_old) {
            int i = record_index(c, v - u_old_min);
#ifdef REPLAY_TOROIDAL
            if (inside(v, u_kept_min, u_kept_max))
#endif
            delta -= old_record[i];
            old_record[i] = 0u;
        }
        if (in_new) delta += new_record[record_index(c, v - u_new_min)];
#ifdef REPLAY_TOROIDAL
        if (delta != 0u) acc_add(c, storage_texel(v), delta);
#else
        if (delta != 0u) acc_add(c, v, delta);  // each voxel is this invocation's alone: the atomic is cheap
#endif
    }
}
