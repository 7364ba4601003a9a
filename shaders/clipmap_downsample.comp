// Clipmap filter: level k's voxels inside level k-1's window are the 2x box downsample of level k-1 (the
// mean of the 8 children: premultiplied radiance and opacity, empty space counts as zero), as in a mip
// chain. Both levels are toroidal: a voxel with global index g (level units) lives at texel g mod N.
layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;
layout(rgba16f, binding = 0) uniform readonly image3D u_src;   // level k-1
layout(rgba16f, binding = 1) uniform writeonly image3D u_dst;  // level k
uniform ivec3 u_box_min;     // level-k lattice voxels
uniform ivec3 u_box_max;
uniform ivec3 u_dst_origin;  // global index of level k's lattice voxel 0, mod u_n (only g mod N matters)
uniform int u_n;             // voxels per level side

ivec3 wrap_n(ivec3 g) {
    ivec3 w = g % u_n;
    return w + ivec3(lessThan(w, ivec3(0))) * u_n;  // GLSL % keeps the dividend's sign
}

void main() {
    ivec3 v = u_box_min + ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(v, u_box_max))) return;
    ivec3 g = v + u_dst_origin;
    vec4 sum = vec4(0.0);
    for (int i = 0; i < 8; ++i) sum += imageLoad(u_src, wrap_n(2 * g + ivec3(i & 1, (i >> 1) & 1, i >> 2)));
    imageStore(u_dst, wrap_n(g), sum * 0.125);
}
