// Dense structure: one mipmapped RGBA16F 3D texture over the scene bounds. Quadrilinear sampling is the
// hardware's LINEAR_MIPMAP_LINEAR at lod = log2(diameter / voxel size); outside the volume the sampler's
// border colour is 0 (empty space).
// DENSE_ANISOTROPIC: levels >= 1 also exist per travel direction (u_dense_dir[0..5] = +x -x +y -y +z -z,
// whose level 0 is the global level 1); a sample blends the three faces the cone looks through, weighted by
// the squared direction components, and fades from the isotropic level 0 to them between lod 0 and 1.
uniform sampler3D u_dense_radiance;
uniform vec3 u_dense_origin;
uniform float u_dense_extent;
uniform float u_dense_voxel;
uniform float u_dense_max_lod;
#ifdef DENSE_ANISOTROPIC
uniform sampler3D u_dense_dir[6];
#endif

struct TraceState { vec3 direction; };

void initTraceState(inout TraceState s, vec3 origin, vec3 direction) { s.direction = direction; }

float voxelSizeAt(vec3 worldPos) { return u_dense_voxel; }  // the same everywhere

vec4 sampleVoxels(inout TraceState s, vec3 worldPos, float diameter) {
    vec3 uvw = (worldPos - u_dense_origin) / u_dense_extent;
    float lod = clamp(log2(max(diameter / u_dense_voxel, 1.0)), 0.0, u_dense_max_lod);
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
