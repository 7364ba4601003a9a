// Shared voxelizer, geometry stage: projects each triangle along its dominant axis onto the lattice's
// face (one pixel = one voxel), clipped to the sub-box u_clip_min..u_clip_max (lattice voxels) with
// gl_ClipDistance *before* rasterization, so re-voxelizing a slab costs only the triangles in it.
// COVERAGE_CONSERVATIVE expands the triangle by half a pixel diagonal (Hasselgren et al. 2005) and passes
// its bounding box to the fragment stage, which trims the expansion's overshoot at the corners.
#include "common/voxel_lattice.glsl"
layout(triangles) in;
layout(triangle_strip, max_vertices = 3) out;
out gl_PerVertex { vec4 gl_Position; float gl_ClipDistance[6]; };

in vec3 v_world[];
in vec3 v_normal[];
in vec2 v_uv[];
flat in int v_material[];

uniform vec3 u_clip_min;   // sub-box in lattice coordinates (voxel units)
uniform vec3 u_clip_max;
uniform float u_raster_size;  // viewport edge in pixels (max lattice dimension)
// The hardware clip box is the sub-box grown by this many voxels: 0, or for Voxelizer.run exact_clip
// EXACT_CLIP_MARGIN (3), far enough that clipping changes no fragment of a voxel in the box or in the ring
// of voxels beside it that store faces in it, while big triangles crossing a small box still rasterize only
// around it. A pixel clipping removes or changes has its centre behind the clip plane c (conservative: the
// grown polygon must cover it) or straddles it (MSAA: its centroid moves, about a voxel); its voxels reach
// at most c + 1 (the conservative column's half-extent dz <= 1 on the dominant axis), so c = box - 3 keeps
// them out of the ring at box - 1.
// (Clipping exactly at an exact box -- llvmpipe clips against the written distances even with
// GL_CLIP_DISTANCEi disabled -- cut the conservative growth of triangles crossing a box face and lost
// fragments of the box's boundary voxels: clipmap boxes differed from a whole-level voxelization.)
uniform float u_clip_margin;

out vec3 g_lattice;      // lattice coordinates (voxel units)
out vec3 g_normal;
out vec2 g_uv;
flat out int g_material;
flat out int g_axis;     // dominant axis 0=x 1=y 2=z
flat out vec4 g_aabb;    // conservative mode: triangle bounding box in pixels (xy min, zw max)
flat out vec4 g_plane;   // conservative mode: triangle plane in projection space (n.xyz, d)
flat out vec2 g_depth_range;  // conservative mode: the triangle's depth extent

// Swizzle so that the dominant axis becomes z.
vec3 to_projection(vec3 p, int axis) {
    return axis == 0 ? p.yzx : (axis == 1 ? p.zxy : p);
}

void main() {
    vec3 l[3];
    // The vertex stage already outputs lattice coordinates: u_model is buffer -> lattice, composed in float64
    // on the CPU (Voxelizer.run), so float32 never holds a world coordinate far from the origin.
    for (int i = 0; i < 3; ++i) l[i] = v_world[i];
    // Cull triangles wholly outside the clip box before rasterization (a 2-voxel margin: a fragment's
    // centroid depth may extrapolate about a voxel past the triangle, conservative growth about as much).
    for (int c = 0; c < 3; ++c) {
        if (max(max(l[0][c], l[1][c]), l[2][c]) < u_clip_min[c] - 2.0 ||
            min(min(l[0][c], l[1][c]), l[2][c]) > u_clip_max[c] + 2.0) return;
    }
    vec3 n = cross(l[1] - l[0], l[2] - l[0]);
    vec3 an = abs(n);
    if (an.x + an.y + an.z == 0.0) return;  // degenerate triangle: no area, no voxels
    int axis = (an.x >= an.y && an.x >= an.z) ? 0 : (an.y >= an.z ? 1 : 2);

    int idx[3] = int[3](0, 1, 2);  // vertex order (conservative mode may flip the winding)
    vec3 p[3];
    for (int i = 0; i < 3; ++i) p[i] = to_projection(l[i], axis);
    vec2 px[3];
    for (int i = 0; i < 3; ++i) px[i] = p[i].xy;

#ifdef COVERAGE_CONSERVATIVE
    vec4 aabb = vec4(min(min(px[0], px[1]), px[2]) - 0.5, max(max(px[0], px[1]), px[2]) + 0.5);
    // Make the triangle counter-clockwise, then push each edge out by the half-pixel "semi-diagonal".
    if (cross(vec3(px[1] - px[0], 0.0), vec3(px[2] - px[0], 0.0)).z < 0.0) {
        vec3 tp = p[1]; p[1] = p[2]; p[2] = tp;
        vec3 tl = l[1]; l[1] = l[2]; l[2] = tl;
        vec2 t = px[1]; px[1] = px[2]; px[2] = t;
        idx = int[3](0, 2, 1);
    }
    vec3 planes[3];
    for (int i = 0; i < 3; ++i) {
        vec2 a = px[i], b = px[(i + 1) % 3];
        vec3 e = vec3(a.y - b.y, b.x - a.x, 0.0);      // inward normal of edge a->b (CCW)
        e.z = -dot(e.xy, a);
        e.z += 0.5 * (abs(e.x) + abs(e.y));            // move the edge out by half a pixel (inside: e.p >= 0)
        planes[i] = e;
    }
    vec2 grown[3];
    bool ok = true;
    for (int i = 0; i < 3; ++i) {
        vec3 c = cross(planes[(i + 2) % 3], planes[i]);  // intersection of the two edges meeting at vertex i
        if (abs(c.z) < 1e-12) ok = false;
        grown[i] = c.xy / c.z;
    }
    if (!ok) { for (int i = 0; i < 3; ++i) grown[i] = px[i]; }
    // Depth (the dominant axis) of the grown vertices from the triangle's plane.
    vec3 pn = cross(p[1] - p[0], p[2] - p[0]);
    float pd = dot(pn, p[0]);
    g_plane = vec4(pn, pd);
    g_depth_range = vec2(min(min(p[0].z, p[1].z), p[2].z), max(max(p[0].z, p[1].z), p[2].z));
#endif

    for (int i = 0; i < 3; ++i) {
        vec3 q = p[i];
        vec3 lat = l[i];
#ifdef COVERAGE_CONSERVATIVE
        q.xy = grown[i];
        q.z = (pd - pn.x * q.x - pn.y * q.y) / pn.z;
        lat = axis == 0 ? q.zxy : (axis == 1 ? q.yzx : q);
        g_aabb = aabb;
#else
        g_aabb = vec4(0.0);
        g_plane = vec4(0.0);
        g_depth_range = vec2(0.0);
#endif
        gl_Position = vec4(q.xy / u_raster_size * 2.0 - 1.0, 0.0, 1.0);
        for (int c = 0; c < 3; ++c) {
            gl_ClipDistance[c] = lat[c] - (u_clip_min[c] - u_clip_margin);
            gl_ClipDistance[c + 3] = (u_clip_max[c] + u_clip_margin) - lat[c];
        }
        g_lattice = lat;
        g_normal = v_normal[idx[i]];
        g_uv = v_uv[idx[i]];
        g_material = v_material[idx[i]];
        g_axis = axis;
        EmitVertex();
    }
    EndPrimitive();
}
