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
// Two passes (vbct/structures/bounces.py): BOUNCE_LIST lists the faces (voxels) of the box that gather --
// a surface faces them -- one uint each, lattice voxel in 9 bits per axis and the face in bits 27..29; the
// gather pass then runs one invocation per listed face, so no SIMD lane idles on the empty voxels around it
// (one dispatch over the box ran ~9x slower per cone than the camera's tracer on llvmpipe). Every other texel
// of the box is the direct volume's, copied before the gather.
#ifdef BOUNCE_LIST
layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;
#else
layout(local_size_x = 64) in;
#endif
layout(std430, binding = 1) coherent buffer Counters { uint counters[]; };  // [0] faces listed
layout(std430, binding = 2) buffer BounceList { uint entries[]; };
uniform uint u_list_capacity;    // entries the list holds (BOUNCE_LIST counts past it: the host grows it)
uniform uint u_list_count;       // entries listed (the gather pass)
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
const int LISTED_FACES = 6;
// Face f gathers when a surface faces it (the faces voxel_inject_faces.comp lights), around its mean normal.
vec4 gathering_normal(ivec3 t, int f, uint w, uint wa) {
    if (wa == 0u) return vec4(0.0);
#ifdef FACE_MEAN
    return face_normal(f, t, max(w, wa));
#else
    return face_normal(f, t, wa);
#endif
}

bool gathers(ivec3 t, int f) {
    return gathering_normal(t, f, acc_load(ACC_WEIGHT, t), acc_load(ACC_ALBEDO_WEIGHT, t)).w > 0.0;
}

void bounce(ivec3 v, int f) {
    ivec3 t = storage_texel(v);
    vec3 P = u_lattice_origin + (vec3(v) + 0.5) * u_voxel_size;
    uint w = acc_load(ACC_WEIGHT, t), wa = acc_load(ACC_ALBEDO_WEIGHT, t);
    float inv = 1.0 / (255.0 * max(float(wa), 1.0));
    vec3 albedo = vec3(acc_load(ACC_ALBEDO_R, t), acc_load(ACC_ALBEDO_G, t), acc_load(ACC_ALBEDO_B, t)) * inv;
    ivec3 tf = t + u_out_offset + face_block(f) * u_face_stride;
    vec4 direct = imageLoad(u_direct_in, tf);
#if defined(FACE_MEAN) && !defined(FACE_PROJECTED)
    float lit = direct.a;  // a lit face's opacity is its light's weight (voxel_inject_faces.comp)
#else
    // The light's own weight, as injection stored it (voxel_inject_faces.comp `emitting`); with FACE_PROJECTED
    // the opacity is the coverage alone, 0 where light moved in front emits without absorbing: weighting the
    // bounce by it dropped the bounce on those faces (Cornell 32^3: 3058 of 4617 lit faces).
    float lit = u_fractional != 0 ? min(1.0, float(wa) / 4.0) : min(float(wa), 1.0);
#endif
    vec3 n = gathering_normal(t, f, w, wa).xyz;
    imageStore(u_radiance_out, tf, add_bounce(direct, albedo, gather(P, n), lit));
}
#else
const int LISTED_FACES = 1;
bool gathers(ivec3 t, int f) { return imageLoad(u_albedo_in, t).a > 0.0; }

// One normal per voxel (common/inject.glsl inject_voxel's reading of it); a two-sided voxel reflects what
// arrives on either side, as it does the sky.
void bounce(ivec3 v, int f) {
    ivec3 t = storage_texel(v);
    vec3 P = u_lattice_origin + (vec3(v) + 0.5) * u_voxel_size;
    vec4 direct = imageLoad(u_direct_in, t + u_out_offset);
    vec4 albedo = imageLoad(u_albedo_in, t);
    vec4 packed_normal = imageLoad(u_normal_in, t);
    vec3 n = packed_normal.xyz * 2.0 - 1.0;
    float len = length(n);
    bool two_sided = packed_normal.w > 0.5 || len < 0.25;
    n = len > 1e-4 ? n / len : vec3(0.0, 1.0, 0.0);
    vec3 incoming = gather(P, n);
    if (two_sided) incoming += gather(P, -n);
    imageStore(u_radiance_out, t + u_out_offset, add_bounce(direct, albedo.rgb, incoming, albedo.a));
}
#endif

void main() {
#ifdef BOUNCE_LIST
    ivec3 v = u_box_min + ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(v, u_box_max))) return;
    ivec3 t = storage_texel(v);
    for (int f = 0; f < LISTED_FACES; ++f) {
        if (!gathers(t, f)) continue;
        uint slot = atomicAdd(counters[0], 1u);
        if (slot < u_list_capacity) entries[slot] = uint(v.x) | (uint(v.y) << 9) | (uint(v.z) << 18) | (uint(f) << 27);
    }
#else
    uint id = gl_GlobalInvocationID.x;
    if (id >= u_list_count) return;
    uint e = entries[id];
    bounce(ivec3(e & 511u, (e >> 9) & 511u, (e >> 18) & 511u), int(e >> 27));
#endif
}
