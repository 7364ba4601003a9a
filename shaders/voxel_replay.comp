// Dense grid, moving objects (vbct/structures/dense_movers.py): one accumulator channel of one object's
// update, replayed from its records instead of re-rasterizing the old pose. Per voxel of the union of the
// old and new boxes: sums += new record - old record (modular uint arithmetic, so exactly what subtracting
// at the old pose and adding at the new one gives), and the old record is zeroed for its next use.
// Each invocation owns its voxel: plain loads and stores, no atomics.
layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;
layout(r32ui, binding = 0) uniform coherent uimage3D u_sums;      // the grid's accumulators
layout(r32ui, binding = 1) uniform coherent uimage3D u_old;       // record of the old pose (box-relative)
layout(r32ui, binding = 2) uniform readonly uimage3D u_new;       // record of the new pose (box-relative)
uniform ivec3 u_box_min;       // the union box, lattice voxels
uniform ivec3 u_box_max;
uniform ivec3 u_old_min;       // old box (empty when min == max: nothing to remove)
uniform ivec3 u_old_max;
uniform ivec3 u_new_min;       // new box (empty: nothing to add)
uniform ivec3 u_new_max;
uniform ivec3 u_sums_offset;   // the channel's tile in the grid's image
uniform ivec3 u_record_offset; // the channel's tile in the records' image

bool inside(ivec3 v, ivec3 lo, ivec3 hi) {
    return all(greaterThanEqual(v, lo)) && all(lessThan(v, hi));
}

void main() {
    ivec3 v = u_box_min + ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(v, u_box_max))) return;
    uint delta = 0u;
    if (inside(v, u_old_min, u_old_max)) {
        ivec3 t = v - u_old_min + u_record_offset;
        delta -= imageLoad(u_old, t).r;
        imageStore(u_old, t, uvec4(0u));
    }
    if (inside(v, u_new_min, u_new_max)) delta += imageLoad(u_new, v - u_new_min + u_record_offset).r;
    if (delta != 0u) {
        ivec3 t = v + u_sums_offset;
        imageStore(u_sums, t, uvec4(imageLoad(u_sums, t).r + delta));
    }
}
