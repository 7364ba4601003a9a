// G-buffer, pass 2 (visibility-buffer resolve, drawn full screen): albedo+specular, shading normal+roughness,
// camera-relative position, emission, geometric normal (and motion) of the triangle pass 1 left in each pixel,
// shaded once per pixel. Positions are relative to the eye (world - eye, composed in float64 on the CPU), so
// they keep float32's relative precision wherever the scene is; every consumer works relative to the eye.
//
// The triangle's vertices come from the geometry textures (vbct/passes/gbuffer_geometry.py) through its object's
// transforms, exactly as shaders/common/scene.vert moves them; the pixel's barycentrics are those of its ray
// through the triangle (perspective-correct, as the rasterizer's interpolation), and the derivatives that
// texture LOD, the cotangent frame and the geometric normal need are differences of the same triangle's plane
// along the rays of the pixel's 2x2 quad, as llvmpipe's dFdx/dFdy difference a quad's first row and column.
#define MATERIAL_UV_GRADIENTS
#include "common/material.glsl"

// Layout: vbct/passes/gbuffer_geometry.py (texel k of each at (k % GEOMETRY_ROW, k / GEOMETRY_ROW)).
uniform sampler2D g_vertices;    // 2 texels a vertex: (position xyz, normal x), (normal yz, uv)
uniform usampler2D g_triangles;  // a triangle's 3 vertex indices and its material
uniform usampler2D g_objects;    // a row per object: model rows, normal rows, previous clip rows, first triangle
#define GEOMETRY_ROW 4096u
#define VISIBILITY_TRIANGLE_BITS 26

uniform usampler2D g_visibility;
// The ray through window position (x, y) in the camera-relative frame (eye at the origin):
// u_ray_origin + x * u_ray_dx + y * u_ray_dy (linear in x, y for a perspective projection).
uniform vec3 u_ray_origin;
uniform vec3 u_ray_dx;
uniform vec3 u_ray_dy;

layout(location = 0) out vec4 g_albedo;    // rgb albedo, a specular weight
layout(location = 1) out vec4 g_normal;    // xyz shading normal (world, facing the viewer), w roughness
layout(location = 2) out vec4 g_position;  // xyz world position - eye, w = 1 where geometry was drawn
layout(location = 3) out vec4 g_emission;  // rgb emitted radiance
layout(location = 4) out vec4 g_geometric; // xyz geometric normal facing the viewer
#ifdef GBUFFER_MOTION
layout(location = 5) out vec4 g_motion;    // xy this point's uv in the previous frame, z object ID, w its
                                           // previous view depth (clip w): what history taps must match
#endif

vec4 texel(sampler2D t, uint k) { return texelFetch(t, ivec2(k % GEOMETRY_ROW, k / GEOMETRY_ROW), 0); }
uvec4 texel(usampler2D t, uint k) { return texelFetch(t, ivec2(k % GEOMETRY_ROW, k / GEOMETRY_ROW), 0); }
vec4 object_row(uint object, int i) { return uintBitsToFloat(texelFetch(g_objects, ivec2(i, object), 0)); }

struct Triangle {
    vec3 p0, e1, e2;     // camera-relative corner 0 and edges to corners 1, 2
    vec3 n0, n1, n2;     // transformed vertex normals (scene.vert's inverse transpose)
    vec2 uv0, uv1, uv2;
    vec4 c0, c1, c2;     // previous-frame clip positions (motion)
    int material;        // the last vertex's (GL's provoking vertex for flat inputs)
};

Triangle fetch_triangle(uint object, uint triangle) {
    vec4 m0 = object_row(object, 0), m1 = object_row(object, 1), m2 = object_row(object, 2);
    vec3 q0 = object_row(object, 3).xyz, q1 = object_row(object, 4).xyz, q2 = object_row(object, 5).xyz;
    vec4 c0 = object_row(object, 6), c1 = object_row(object, 7), c2 = object_row(object, 8), c3 = object_row(object, 9);
    uvec4 tri = texel(g_triangles, texelFetch(g_objects, ivec2(10, object), 0).x + triangle);
    vec3 p[3], n[3];
    vec2 uv[3];
    vec4 c[3];
    for (int k = 0; k < 3; ++k) {
        vec4 a = texel(g_vertices, 2u * tri[k]), b = texel(g_vertices, 2u * tri[k] + 1u);
        vec4 lp = vec4(a.xyz, 1.0);
        vec3 ln = vec3(a.w, b.xy);
        p[k] = vec3(dot(m0, lp), dot(m1, lp), dot(m2, lp));
        n[k] = vec3(dot(q0, ln), dot(q1, ln), dot(q2, ln));
        uv[k] = b.zw;
        c[k] = vec4(dot(c0, lp), dot(c1, lp), dot(c2, lp), dot(c3, lp));
    }
    Triangle t;
    t.material = int(tri.w);
    t.p0 = p[0]; t.e1 = p[1] - p[0]; t.e2 = p[2] - p[0];
    t.n0 = n[0]; t.n1 = n[1]; t.n2 = n[2];
    t.uv0 = uv[0]; t.uv1 = uv[1]; t.uv2 = uv[2];
    t.c0 = c[0]; t.c1 = c[1]; t.c2 = c[2];
    return t;
}

// Barycentrics (of corners 1 and 2) where the ray from the eye along d meets the triangle's plane
// (Moeller-Trumbore with the ray's origin at 0, written as ratios of linear functions of d).
struct RayPlane { vec3 a1, a2, den; };
RayPlane ray_plane(Triangle t) { return RayPlane(cross(t.p0, t.e2), cross(t.e1, t.p0), cross(t.e2, t.e1)); }
vec2 barycentrics(RayPlane r, vec3 d) { return vec2(dot(d, r.a1), dot(d, r.a2)) / dot(d, r.den); }

void write_empty() {
    g_albedo = vec4(0.0); g_normal = vec4(0.0); g_position = vec4(0.0); g_emission = vec4(0.0); g_geometric = vec4(0.0);
#ifdef GBUFFER_MOTION
    g_motion = vec4(0.0);
#endif
}

void main() {
    uint id = texelFetch(g_visibility, ivec2(gl_FragCoord.xy), 0).r;
    if (id == 0u) { write_empty(); return; }  // the clear values of a pass that drew nothing here
    uint object = id >> VISIBILITY_TRIANGLE_BITS;
    Triangle t = fetch_triangle(object, (id & ((1u << VISIBILITY_TRIANGLE_BITS) - 1u)) - 1u);
    RayPlane rp = ray_plane(t);
    vec2 b = barycentrics(rp, u_ray_origin + gl_FragCoord.x * u_ray_dx + gl_FragCoord.y * u_ray_dy);
    // The quad's first pixel and its right and upper neighbours: coarse derivatives on this triangle's plane.
    vec2 quad = floor(gl_FragCoord.xy * 0.5) * 2.0 + 0.5;
    vec3 dq = u_ray_origin + quad.x * u_ray_dx + quad.y * u_ray_dy;
    vec2 bq = barycentrics(rp, dq);
    vec2 dbx = barycentrics(rp, dq + u_ray_dx) - bq, dby = barycentrics(rp, dq + u_ray_dy) - bq;

    vec3 world = t.p0 + b.x * t.e1 + b.y * t.e2;
    vec2 uv = t.uv0 + b.x * (t.uv1 - t.uv0) + b.y * (t.uv2 - t.uv0);
    vec3 dx = dbx.x * t.e1 + dbx.y * t.e2, dy = dby.x * t.e1 + dby.y * t.e2;
    mat2 duv = mat2(t.uv1 - t.uv0, t.uv2 - t.uv0);
    material_duv_dx = duv * dbx;
    material_duv_dy = duv * dby;
    int material = t.material;

    vec4 albedo = material_albedo(material, uv, -1.0);
    vec3 V = normalize(-world);
    vec3 Ng = cross(dx, dy);
    float ng_len = length(Ng);
    // Degenerate (edge-on) footprint, relative to the footprint's own size: the same at any scene scale.
    Ng = ng_len > 1e-6 * length(dx) * length(dy) && ng_len > 0.0 ? Ng / ng_len : V;
    if (dot(Ng, V) < 0.0) Ng = -Ng;  // thin two-sided surfaces: shade the side facing the viewer

    // Interpolated vertex normal; zero/NaN (degenerate data) falls back to the geometric one.
    vec3 N = t.n0 + b.x * (t.n1 - t.n0) + b.y * (t.n2 - t.n0);
    float n_len = length(N);
    N = (n_len > 1e-6 && !isnan(n_len)) ? N / n_len : Ng;
    if (dot(N, Ng) < 0.0) N = -N;
    N = material_shading_normal(material, N, uv, dx, dy, material_duv_dx, material_duv_dy);

    g_albedo = vec4(albedo.rgb, material_specular(material, uv, -1.0));
    g_normal = vec4(N, material_roughness(material));
    g_position = vec4(world, 1.0);
    g_emission = vec4(material_emission(material), 0.0);
    g_geometric = vec4(Ng, 0.0);
#ifdef GBUFFER_MOTION
    vec4 prev = t.c0 + b.x * (t.c1 - t.c0) + b.y * (t.c2 - t.c0);
    g_motion = vec4(prev.xy / prev.w * 0.5 + 0.5, float(object), prev.w);
#endif
}
