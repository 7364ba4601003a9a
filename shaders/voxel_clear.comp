// Zero a box of one accumulator channel (a clipmap slab, a moving object's box, or everything): the box in
// storage texels, shifted by u_offset to the channel's tile (common/voxel_accumulators.glsl).
layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;
layout(r32ui, binding = 0) uniform writeonly uimage3D u_target;
uniform ivec3 u_box_min;
uniform ivec3 u_box_max;
uniform ivec3 u_offset;
void main() {
    ivec3 t = u_box_min + ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(t, u_box_max))) return;
    imageStore(u_target, t + u_offset, uvec4(0u));
}
