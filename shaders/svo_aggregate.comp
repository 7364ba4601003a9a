// SVO directional voxels: the static geometry's fragment lists folded into one record per leaf (its exact
// sums), which then stand in for those lists in every later build (a moving object's rebuild reads 1 record a
// static leaf instead of its ~18 face records, and the lists' memory is freed). Sums are integers, so a build
// from these records gives the same leaf sums, bit for bit, as one from the fragments.
// Record (SVO_AGGREGATE_UINTS uints; svo_leaf_accumulate.comp reads it): packed position, albedo r g b, coverage,
// the 13 face sums (svo_leaf_accumulate.comp SVO_FACE_SUMS), emission r g b, padding.
#define SVO_BUILD
#include "structures/svo.glsl"
layout(local_size_x = 256) in;
layout(std430, binding = 1) readonly buffer LeafPosition { uint leaf_position[]; };
layout(std430, binding = 6) readonly buffer LeafAlbedo { uvec4 acc_albedo[]; };
layout(std430, binding = 7) readonly buffer LeafFaces { uint acc_faces[]; };
#ifdef HAS_EMISSION
layout(std430, binding = 0) readonly buffer LeafEmission { uvec4 acc_emission[]; };
#endif
layout(std430, binding = 2) writeonly buffer Records { uint records[]; };
uniform uint u_first;  // first leaf of this list
uniform uint u_count;  // leaves in this list

void main() {
    uint i = svo_thread_index(256u);
    if (i >= u_count) return;
    uint leaf = u_first + i, r = i * SVO_AGGREGATE_UINTS;
    uvec4 a = acc_albedo[leaf];
    records[r] = leaf_position[leaf];
    records[r + 1u] = a.x;
    records[r + 2u] = a.y;
    records[r + 3u] = a.z;
    records[r + 4u] = a.w;
    for (uint k = 0u; k < 13u; ++k) records[r + 5u + k] = acc_faces[leaf * 13u + k];
    uvec3 e = uvec3(0u);
#ifdef HAS_EMISSION
    e = acc_emission[leaf].xyz;
#endif
    records[r + 18u] = e.x;
    records[r + 19u] = e.y;
    records[r + 20u] = e.z;
    records[r + 21u] = records[r + 22u] = records[r + 23u] = 0u;
}
