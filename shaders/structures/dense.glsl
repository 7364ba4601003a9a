// Dense structure: one mipmapped RGBA16F 3D texture over the scene bounds. Quadrilinear sampling is the
// hardware's LINEAR_MIPMAP_LINEAR at lod = log2(diameter / voxel size); outside the volume the sampler's
// border colour is 0 (empty space).
uniform sampler3D u_dense_radiance;
uniform vec3 u_dense_origin;
uniform float u_dense_extent;
uniform float u_dense_voxel;
uniform float u_dense_max_lod;

struct TraceState { int unused; };  // the dense grid needs no per-cone state

void initTraceState(inout TraceState s, vec3 origin, vec3 direction) { s.unused = 0; }

vec4 sampleVoxels(inout TraceState s, vec3 worldPos, float diameter) {
    vec3 uvw = (worldPos - u_dense_origin) / u_dense_extent;
    float lod = clamp(log2(max(diameter / u_dense_voxel, 1.0)), 0.0, u_dense_max_lod);
    return textureLod(u_dense_radiance, uvw, lod);
}
