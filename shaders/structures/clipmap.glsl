// 3D clipmap: CLIP_LEVELS levels of N^3 RGBA16F voxels, level k's voxel = u_clip_voxel0 * 2^k, each level
// centred on the camera (origin snapped to 2 of its voxels) and stored toroidally in its own texture; the
// tracer reads the atlas copy of all levels (clipmap_atlas.comp), whose one-texel wrap borders make the
// hardware's trilinear filter wrap exactly like the storage does.
//
// Level choice: lod = max(lod_d, lod_p). lod_d = log2(diameter / voxel0) is what the cone asks for (as in a
// mip chain). lod_p is the finest level that holds the point: the sample's max-axis distance to the level's
// snapped centre must stay half a texel inside the level (so no trilinear tap wraps to the far side), and in
// the last u_clip_band voxels before that limit lod_p rises continuously from k to k+1 (a blend band: no seam).
// The coarsest level fades to empty over its band. Between floor(lod) and floor(lod)+1 the two levels are
// mixed linearly, which is quadrilinear mip sampling where the levels overlap (the filter pass makes a level's
// inner region the 2x downsample of the finer level).
uniform vec3 u_clip_origin[CLIP_LEVELS];  // world position of each level's lattice voxel (0,0,0)
uniform vec3 u_clip_wrap[CLIP_LEVELS];    // toroidal shift (origin index mod N) / N
uniform float u_clip_voxel0;              // finest voxel edge (world)
uniform float u_clip_n;                   // voxels per level side
uniform float u_clip_band;                // blend band width in voxels of the level
uniform sampler3D u_clip_atlas;           // all levels: level k's (N+2)^3 block at z = k (N+2), wrap borders

// CLIP_FACES: directional voxels (common/voxel_faces.glsl). The atlas holds each level's six faces, face f's
// (N+2)^3 block at (f % 3, f / 3, k) blocks: 3 (N+2) x 2 (N+2) x CLIP_LEVELS (N+2). A sample reads the three
// faces the cone looks at and blends them by face_blend (fixed per cone); each block's wrap border keeps
// the trilinear taps inside its face, so no clamp is needed.
#ifdef CLIP_FACES
#include "common/voxel_faces.glsl"
struct TraceState { FaceCone faces; };

void initTraceState(inout TraceState s, vec3 origin, vec3 direction) { s.faces = face_cone(direction); }
#else
struct TraceState { int unused; };  // level choice is cheap from the diameter (see sampleVoxels)

void initTraceState(inout TraceState s, vec3 origin, vec3 direction) { s.unused = 0; }
#endif

// Level k's atlas texel coordinate of p: the toroidal texel coordinate (wrapped into [0, N)) plus the
// one-texel border, so the filter's taps at the seam read the wrapped neighbours; z includes the level's block.
vec3 clipTexel(int k, vec3 p) {
    float extent = u_clip_n * u_clip_voxel0 * exp2(float(k));
    vec3 t = fract((p - u_clip_origin[k]) / extent + u_clip_wrap[k]) * u_clip_n + 1.0;
    t.z += float(k) * (u_clip_n + 2.0);
    return t;
}

// Trilinear sample of level k from the atlas.
vec4 clipFetch(TraceState s, int k, vec3 p) {
    vec3 t = clipTexel(k, p);
#ifdef CLIP_FACES
    float b = u_clip_n + 2.0;
    vec3 size = vec3(FACE_ATLAS_BLOCKS * b, float(CLIP_LEVELS) * b);
    vec4 x = textureLod(u_clip_atlas, (t + vec3(s.faces.block_x * b, 0.0)) / size, 0.0);
    vec4 y = textureLod(u_clip_atlas, (t + vec3(s.faces.block_y * b, 0.0)) / size, 0.0);
    vec4 z = textureLod(u_clip_atlas, (t + vec3(s.faces.block_z * b, 0.0)) / size, 0.0);
    return face_blend(s.faces, x, y, z);
#else
    return textureLod(u_clip_atlas, t / vec3(u_clip_n + 2.0, u_clip_n + 2.0, float(CLIP_LEVELS) * (u_clip_n + 2.0)),
                      0.0);
#endif
}

// The finest level (fractional inside a blend band) holding p, searching from level `first`;
// CLIP_LEVELS when p is outside every level.
float clipPositionLod(vec3 p, int first) {
    for (int k = first; k < CLIP_LEVELS; ++k) {
        float v = u_clip_voxel0 * exp2(float(k));
        vec3 d = abs(p - (u_clip_origin[k] + 0.5 * u_clip_n * v));
        float dist = max(max(d.x, d.y), d.z);
        float limit = (0.5 * u_clip_n - 0.5) * v;  // half a texel inside the level's faces
        if (dist < limit) return float(k) + 1.0 - clamp((limit - dist) / (u_clip_band * v), 0.0, 1.0);
    }
    return float(CLIP_LEVELS);
}

// The voxel size the clipmap resolves at p (the level a sample there reads): the cone tracer starts and
// keeps its footprint at least this large, so a surface far from the camera does not occlude itself.
float voxelSizeAt(vec3 worldPos) {
    return u_clip_voxel0 * exp2(min(ceil(clipPositionLod(worldPos, 0)), float(CLIP_LEVELS - 1)));
}

vec4 sampleVoxels(inout TraceState s, vec3 worldPos, float diameter) {
    const float top = float(CLIP_LEVELS - 1);
    float lod_d = min(log2(max(diameter / u_clip_voxel0, 1.0)), top);
    // Levels finer than floor(lod_d) cannot matter, so the search starts there.
    float lod_p = clipPositionLod(worldPos, int(floor(lod_d)));
    float fade = clamp(float(CLIP_LEVELS) - lod_p, 0.0, 1.0);  // the coarsest level's band fades to empty
    if (fade <= 0.0) return vec4(0.0);
    float lod = min(max(lod_d, lod_p), top);
    int k = int(floor(lod));
    float f = lod - float(k);
    vec4 a = clipFetch(s, k, worldPos);
    if (f > 0.0 && k + 1 < CLIP_LEVELS) a = mix(a, clipFetch(s, k + 1, worldPos), f);
    return a * fade;
}
