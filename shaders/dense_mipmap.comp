// Isotropic mip level l+1 from level l: the mean of the 8 children (premultiplied radiance and opacity;
// empty space counts as zero). Box filter, so a linear ramp stays linear and an impulse spreads as 1/8.
layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;
layout(rgba16f, binding = 0) uniform readonly image3D u_src;
layout(rgba16f, binding = 1) uniform writeonly image3D u_dst;
uniform ivec3 u_box_min;   // in destination texels
uniform ivec3 u_box_max;
void main() {
    ivec3 d = u_box_min + ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(d, u_box_max))) return;
    ivec3 s = d * 2;
    vec4 sum = vec4(0.0);
    for (int i = 0; i < 8; ++i) sum += imageLoad(u_src, s + ivec3(i & 1, (i >> 1) & 1, i >> 2));
    imageStore(u_dst, d, sum * 0.125);
}
