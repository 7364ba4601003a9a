// One more bounce of light in a structure's voxels (vbct/structures/bounces.py), over the box
// u_box_min..u_box_max of its lattice. Each voxel gathers the radiance arriving around its stored normal --
// directional voxels: per face, around the face's mean normal (common/face_normal.glsl) -- with the camera
// view's diffuse cones (cosine-distributed, equal weights: their mean radiance is E / pi), traced by the one
// cone tracer (conetrace.glsl) through whatever the structure's sampler (structure.glsl) binds: the previous
// bounce's volume, never the one written here. It stores direct + albedo x (mean cone radiance), the direct
// part read from the direct volume (u_direct_in: injected sun, point lights, sky and emission), so emission
// and direct light are counted once however many bounces follow. The cones start one voxel off the voxel's
// centre along the normal and first sample a voxel further (as the camera's start one voxel off the
// surface), so no voxel gathers its own light. No sky term: light from the sky is already in the direct
// volume (injected with its visibility, common/sky_inject.glsl); a cone that leaves the volume sees nothing.
// Output: premultiplied radiance * u_radiance_scale and opacity, as injection writes it (voxel_inject.comp,
// voxel_inject_faces.comp: the same coverage weights), opacity copied from the direct volume.
#include "common/brdf.glsl"
#include "structure.glsl"
#include "conetrace.glsl"
#include "common/voxel_lattice.glsl"
#ifdef BOUNCE_FACES
#include "common/voxel_accumulators.glsl"
#include "common/voxel_faces.glsl"
#include "common/face_normal.glsl"
#endif
layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;
#ifndef BOUNCE_FACES
layout(rgba8, binding = 2) uniform readonly image3D u_albedo_in;   // resolved albedo, opacity
layout(rgba8, binding = 3) uniform readonly image3D u_normal_in;   // resolved normal * 0.5 + 0.5, two-sided
#endif
layout(rgba16f, binding = 4) uniform readonly image3D u_direct_in;
layout(rgba16f, binding = 5) uniform writeonly image3D u_radiance_out;
uniform ivec3 u_box_min;
uniform ivec3 u_box_max;
uniform ivec3 u_out_offset;       // where storage texel t lands in the radiance images (t + offset)
uniform int u_face_stride;        // one face block's size at level 0 (N)
uniform float u_radiance_scale;
uniform int u_fractional;         // 1: opacity from MSAA coverage; 0: binary / conservative
uniform int u_cone_count;
uniform vec3 u_cone_dirs[32];     // tangent space, z = normal
uniform float u_diffuse_tan_half;
uniform float u_diffuse_step;

// Mean radiance of the diffuse cones around the unit normal n from the voxel centre P (unscaled).
vec3 gather(vec3 P, vec3 n) {
    float voxel = max(u_voxel_size, voxelSizeAt(P));
    vec3 origin = P + n * voxel;
    mat3 frame = basisAround(n);
    vec3 sum = vec3(0.0);
    for (int i = 0; i < u_cone_count; ++i) {
        vec3 d = frame * u_cone_dirs[i];
        if (dot(d, n) < 0.05) d = normalize(d + n * (0.05 - dot(d, n)));  // never into the surface
        sum += traceCone(origin, d, u_diffuse_tan_half, voxel, u_diffuse_step, u_max_distance, P, n).radiance;
    }
    return sum / float(u_cone_count);
}

// direct + the bounce, premultiplied by the weight `lit` the direct light was stored with; fp16-safe.
vec4 add_bounce(vec4 direct, vec3 albedo, vec3 incoming, float lit) {
    vec3 bounce = min(albedo * incoming * u_radiance_scale, vec3(65504.0)) * lit;
    return vec4(min(direct.rgb + bounce, vec3(65504.0)), direct.a);
}

#ifdef BOUNCE_FACES
// Each face with a surface facing it gathers around its own mean normal (the faces voxel_inject_faces.comp
// lights); the others keep what the direct volume holds (black, or a surface's back).
void bounce_faces(ivec3 t, vec3 P, ivec3 out_t) {
    uint w = acc_load(ACC_WEIGHT, t), wa = acc_load(ACC_ALBEDO_WEIGHT, t);
    float emitting = u_fractional != 0 ? min(1.0, float(wa) / 4.0) : min(float(wa), 1.0);
    float inv = 1.0 / (255.0 * max(float(wa), 1.0));
    vec3 albedo = vec3(acc_load(ACC_ALBEDO_R, t), acc_load(ACC_ALBEDO_G, t), acc_load(ACC_ALBEDO_B, t)) * inv;
    for (int f = 0; f < 6; ++f) {
        ivec3 tf = out_t + face_block(f) * u_face_stride;
        vec4 direct = imageLoad(u_direct_in, tf);
        vec4 stored = direct;
#ifdef FACE_MEAN
        vec4 n = face_normal(f, t, max(w, wa));
        float lit = direct.a;  // a lit face's opacity is its light's weight (voxel_inject_faces.comp)
#else
        vec4 n = face_normal(f, t, wa);
        float lit = emitting;
#endif
        if (wa > 0u && n.w > 0.0) stored = add_bounce(direct, albedo, gather(P, n.xyz), lit);
        imageStore(u_radiance_out, tf, stored);
    }
}
#else
// One normal per voxel (common/inject.glsl inject_voxel's reading of it); a two-sided voxel reflects what
// arrives on either side, as it does the sky.
void bounce_voxel(ivec3 t, vec3 P, ivec3 out_t) {
    vec4 direct = imageLoad(u_direct_in, out_t);
    vec4 albedo = imageLoad(u_albedo_in, t);
    if (albedo.a == 0.0) { imageStore(u_radiance_out, out_t, direct); return; }
    vec4 packed_normal = imageLoad(u_normal_in, t);
    vec3 n = packed_normal.xyz * 2.0 - 1.0;
    float len = length(n);
    bool two_sided = packed_normal.w > 0.5 || len < 0.25;
    n = len > 1e-4 ? n / len : vec3(0.0, 1.0, 0.0);
    vec3 incoming = gather(P, n);
    if (two_sided) incoming += gather(P, -n);
    imageStore(u_radiance_out, out_t, add_bounce(direct, albedo.rgb, incoming, albedo.a));
}
#endif

void main() {
    ivec3 v = u_box_min + ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(v, u_box_max))) return;
    ivec3 t = storage_texel(v);
    vec3 P = u_lattice_origin + (vec3(v) + 0.5) * u_voxel_size;
#ifdef BOUNCE_FACES
    bounce_faces(t, P, t + u_out_offset);
#else
    bounce_voxel(t, P, t + u_out_offset);
#endif
}
