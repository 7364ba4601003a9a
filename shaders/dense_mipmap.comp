// Mip level l+1 from level l (premultiplied radiance and opacity; empty space counts as zero).
// Isotropic (default): the mean of the 8 children -- a box filter, so a linear ramp stays linear and an
// impulse spreads as 1/8 per level.
// ANISOTROPIC (Crassin et al. 2011): one texture per travel direction (+x -x +y -y +z -z). Along the
// direction the two children are composited front to back (c = c0 + (1 - a0) c1, a = a0 + (1 - a0) a1),
// then the 4 pairs across it are averaged, so a wall seen face-on stays opaque at every level instead of
// fading to 2^-k.
// FACES (directional voxels, common/voxel_faces.glsl): all six faces of the atlas at once, each from its own
// face block one level finer, by face_downsample (the same rule as ANISOTROPIC, from level 0 up).
#ifdef FACES
#include "common/voxel_faces.glsl"
#endif
layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;
layout(rgba16f, binding = 0) uniform readonly image3D u_src;
layout(rgba16f, binding = 1) uniform writeonly image3D u_dst;
uniform ivec3 u_box_min;   // in destination texels
uniform ivec3 u_box_max;
#ifdef ANISOTROPIC
uniform int u_axis;        // 0, 1, 2
uniform int u_positive;    // 1: the cone travels towards +axis (so the child at lower coordinate is in front)
#endif
#ifdef FACES
uniform int u_face_size;   // one face block at the destination level
#endif
void main() {
    ivec3 d = u_box_min + ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(d, u_box_max))) return;
    ivec3 s = d * 2;
#if defined(FACES)
    int f = d.x / u_face_size + 3 * (d.y / u_face_size);
    vec4 children[8];
    for (int i = 0; i < 8; ++i) children[i] = imageLoad(u_src, s + ivec3(i & 1, (i >> 1) & 1, i >> 2));
    imageStore(u_dst, d, face_downsample(f, children));
#elif defined(ANISOTROPIC)
    ivec3 along = ivec3(0); along[u_axis] = 1;
    ivec3 u = ivec3(0); u[(u_axis + 1) % 3] = 1;
    ivec3 v = ivec3(0); v[(u_axis + 2) % 3] = 1;
    vec4 sum = vec4(0.0);
    for (int i = 0; i < 4; ++i) {
        ivec3 base = s + u * (i & 1) + v * (i >> 1);
        vec4 a = imageLoad(u_src, base), b = imageLoad(u_src, base + along);
        vec4 front = u_positive != 0 ? a : b, back = u_positive != 0 ? b : a;
        sum += vec4(front.rgb + (1.0 - front.a) * back.rgb, front.a + (1.0 - front.a) * back.a);
    }
    imageStore(u_dst, d, sum * 0.25);
#else
    vec4 sum = vec4(0.0);
    for (int i = 0; i < 8; ++i) sum += imageLoad(u_src, s + ivec3(i & 1, (i >> 1) & 1, i >> 2));
    imageStore(u_dst, d, sum * 0.125);
#endif
}
