// Dense structure: one mipmapped RGBA16F 3D texture over the scene bounds. Quadrilinear sampling is the
// hardware's LINEAR_MIPMAP_LINEAR at lod = log2(diameter / voxel size); outside the volume the sampler's
// border colour is 0 (empty space).
// DENSE_ANISOTROPIC: levels >= 1 also exist per travel direction (u_dense_dir[0..5] = +x -x +y -y +z -z,
// whose level 0 is the global level 1); a sample blends the three faces the cone looks through, weighted by
// the squared direction components, and fades from the isotropic level 0 to them between lod 0 and 1.
// DENSE_FACES: directional voxels (common/voxel_faces.glsl). u_dense_radiance is the face atlas (3N x 2N x N);
// a sample reads the three faces the cone looks at at the nearest mip level, each clamped half a texel inside
// its face block so no face bleeds into another, and blends them by face_blend (d_x^2, d_y^2, d_z^2 weights,
// the mean over the faces holding something). The face triple and weights are fixed per cone (initTraceState).
uniform sampler3D u_dense_radiance;
uniform vec3 u_dense_origin;
uniform float u_dense_extent;
uniform float u_dense_voxel;
uniform float u_dense_max_lod;
#ifdef DENSE_ANISOTROPIC
uniform sampler3D u_dense_dir[6];
#endif

#ifdef DENSE_FACES
#include "common/voxel_faces.glsl"
struct TraceState { vec3 direction; FaceCone faces; vec3 origin_uvw; };  // origin_uvw: the cone's start

void initTraceState(inout TraceState s, vec3 origin, vec3 direction) {
    s.direction = direction;
    s.faces = face_cone(direction);
    s.origin_uvw = (origin - u_dense_origin) / u_dense_extent;
}

vec4 sampleFaces(TraceState s, vec3 uvw, float lod) {
    // One mip level per sample, the nearest: the half-texel clamp is then exact for the level read (with two
    // levels blended it must be the coarser one's, which pulled samples near the bounds off the walls there:
    // closed-box AO 0.066 against 0.043), and the hardware fetches one level instead of two.
    lod = round(lod);
    float half_texel = 0.5 * exp2(lod) * u_dense_voxel / u_dense_extent;
    vec3 c = clamp(uvw, vec3(half_texel), vec3(1.0 - half_texel));
    vec3 cx = c, cy = c, cz = c;
#ifdef FACE_EXTINCTION
    // Face a's light leaves towards -sign(d_a) e_a: from a texel behind the cone's origin along a it travels
    // away from the origin and cannot reach it, and what lies there cannot block a cone moving away from it.
    // So each face is read with its own axis' coordinate at least 1.5 texels (the trilinear filter's reach
    // over whole texels) ahead of the origin: the lit side of a thin wall behind a cone leaving the dark side
    // drops out (45-degree quad 4.4 % -> 2.6 %, slab 3.8 % -> 2.3 %), as does the covered voxel's black back
    // face behind a cone leaving its surface. It shifts the read towards where the cone goes: canyon sky
    // 0.995 -> 0.966 (with 1 texel: 0.989, leaks 3.3 / 3.8 %).
    vec3 ahead = s.origin_uvw + 3.0 * half_texel * sign(s.direction);
    cx.x = clamp(s.direction.x >= 0.0 ? max(c.x, ahead.x) : min(c.x, ahead.x), half_texel, 1.0 - half_texel);
    cy.y = clamp(s.direction.y >= 0.0 ? max(c.y, ahead.y) : min(c.y, ahead.y), half_texel, 1.0 - half_texel);
    cz.z = clamp(s.direction.z >= 0.0 ? max(c.z, ahead.z) : min(c.z, ahead.z), half_texel, 1.0 - half_texel);
#endif
    vec4 x = textureLod(u_dense_radiance, vec3((s.faces.block_x + cx.xy) / FACE_ATLAS_BLOCKS, cx.z), lod);
    vec4 y = textureLod(u_dense_radiance, vec3((s.faces.block_y + cy.xy) / FACE_ATLAS_BLOCKS, cy.z), lod);
    vec4 z = textureLod(u_dense_radiance, vec3((s.faces.block_z + cz.xy) / FACE_ATLAS_BLOCKS, cz.z), lod);
    // Outside the volume there is no light: the radiance is zero there. The opacity keeps the clamped edge
    // (as Crassin's mips do: a wall on the bounds fills the outermost coarse texels, and a cone stepping past
    // it must still stop: closed-box AO 0.24 with a zero border, 0.04 with the edge). A clamped edge's light
    // showed a whole coarse face to cones that had already left the volume: the far side of a thin two-sided
    // quad read its lit side in the whole-volume texel (9.7 % of the lit side's indirect, 2.1 % without).
    vec4 v = face_blend(s.faces, x, y, z);
    bool inside = all(greaterThanEqual(uvw, vec3(0.0))) && all(lessThanEqual(uvw, vec3(1.0)));
    return vec4(inside ? v.rgb : vec3(0.0), v.a);
}
#else
struct TraceState { vec3 direction; };

void initTraceState(inout TraceState s, vec3 origin, vec3 direction) { s.direction = direction; }
#endif

float voxelSizeAt(vec3 worldPos) { return u_dense_voxel; }  // the same everywhere

vec4 sampleVoxels(inout TraceState s, vec3 worldPos, float diameter) {
    vec3 uvw = (worldPos - u_dense_origin) / u_dense_extent;
    float lod = clamp(log2(max(diameter / u_dense_voxel, 1.0)), 0.0, u_dense_max_lod);
#ifdef DENSE_FACES
    return sampleFaces(s, uvw, lod);
#endif
#ifdef DENSE_ANISOTROPIC
    if (lod > 0.0) {
        vec3 d = s.direction, w = d * d;
        float alod = max(lod - 1.0, 0.0);
        // Indices are constants per branch: sampler arrays need dynamically uniform indexing.
        vec4 x = d.x >= 0.0 ? textureLod(u_dense_dir[0], uvw, alod) : textureLod(u_dense_dir[1], uvw, alod);
        vec4 y = d.y >= 0.0 ? textureLod(u_dense_dir[2], uvw, alod) : textureLod(u_dense_dir[3], uvw, alod);
        vec4 z = d.z >= 0.0 ? textureLod(u_dense_dir[4], uvw, alod) : textureLod(u_dense_dir[5], uvw, alod);
        vec4 aniso = (w.x * x + w.y * y + w.z * z) / max(w.x + w.y + w.z, 1e-12);
        if (lod >= 1.0) return aniso;
        return mix(textureLod(u_dense_radiance, uvw, 0.0), aniso, lod);
    }
#endif
    return textureLod(u_dense_radiance, uvw, lod);
}
