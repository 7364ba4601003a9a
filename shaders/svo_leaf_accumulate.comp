// SVO construction, leaf values: every fragment adds its quantised payload to its leaf's integer sums with
// atomicAdd -- the dense structure's exact scheme (common/voxel_accumulators.glsl: round(255 * value) *
// weight per channel), so the result is order independent and bit-identical to the dense grid's sums.
// Also records each leaf's packed position (all fragments of a leaf write the same value).
#define SVO_BUILD
#include "structures/svo.glsl"
layout(local_size_x = 256) in;
layout(std430, binding = 2) readonly buffer FragmentList { uvec4 fragments[]; };
layout(std430, binding = 5) readonly buffer FragmentNode { uint frag_node[]; };
layout(std430, binding = 6) buffer LeafAlbedo { uvec4 acc_albedo[]; };     // r g b sums, weight
#ifdef SVO_FACES
// Directional voxels: the face records of voxelize.frag FACE_RECORDS; per leaf 13 sums: face f's weight W at
// 2f and packed normal sums T at 2f + 1 (common/face_sums.glsl), the albedo weight at 12; the coverage is
// acc_albedo's w. The dense grid's channels, bit for bit.
#define SVO_FACE_SUMS 13
layout(std430, binding = 7) buffer LeafFaces { uint acc_faces[]; };
#else
layout(std430, binding = 7) buffer LeafNormal { uvec4 acc_normal[]; };     // x y z sums, two-sided weight
#endif
#ifdef HAS_EMISSION
layout(std430, binding = 0) buffer LeafEmission { uvec4 acc_emission[]; };  // r g b sums
#endif
layout(std430, binding = 1) writeonly buffer LeafPosition { uint leaf_position[]; };
uniform uint u_count;
#ifdef SVO_FACES
uniform uint u_stride;  // 0 / 1: face records; SVO_AGGREGATE_UINTS / 4: folded static leaves (svo_aggregate.comp)

// A folded static leaf: its sums, added where nonzero.
void add_folded(uint i, uint leaf) {
    uint r = i * SVO_AGGREGATE_UINTS / 4u;
    uvec4 h = fragments[r], f1 = fragments[r + 1u], f2 = fragments[r + 2u], f3 = fragments[r + 3u],
          f4 = fragments[r + 4u], f5 = fragments[r + 5u];
    uint sums[24] = uint[24](h.x, h.y, h.z, h.w, f1.x, f1.y, f1.z, f1.w, f2.x, f2.y, f2.z, f2.w, f3.x, f3.y, f3.z,
                             f3.w, f4.x, f4.y, f4.z, f4.w, f5.x, f5.y, f5.z, f5.w);
    if (sums[1] != 0u) atomicAdd(acc_albedo[leaf].x, sums[1]);
    if (sums[2] != 0u) atomicAdd(acc_albedo[leaf].y, sums[2]);
    if (sums[3] != 0u) atomicAdd(acc_albedo[leaf].z, sums[3]);
    if (sums[4] != 0u) atomicAdd(acc_albedo[leaf].w, sums[4]);
    for (uint k = 0u; k < uint(SVO_FACE_SUMS); ++k)
        if (sums[5u + k] != 0u) atomicAdd(acc_faces[leaf * SVO_FACE_SUMS + k], sums[5u + k]);
#ifdef HAS_EMISSION
    if (sums[18] != 0u) atomicAdd(acc_emission[leaf].x, sums[18]);
    if (sums[19] != 0u) atomicAdd(acc_emission[leaf].y, sums[19]);
    if (sums[20] != 0u) atomicAdd(acc_emission[leaf].z, sums[20]);
#endif
    leaf_position[leaf] = h.x & 0x3FFFFFFFu;
}
#endif

#ifdef SVO_DESCEND
// Static/dynamic segregation (vbct/structures/svo/segregation.py): the fragment's leaf by a descent from the node
// the insertion left it (node | depth << 27, svo_dynamic_insert.comp: its leaf when that existed or was made from
// it, else the deepest node its walk reached, whose path the insertion kept); every fragment's leaf exists once
// the dynamic fragments are inserted.
uint fragment_leaf(uint i, uint packed_position) {
    uvec3 pos = uvec3(packed_position >> 20, packed_position >> 10, packed_position) & 0x3FFu;
    uint known = frag_node[i];
    uint node = known & SVO_AT_NODE;
    for (int d = int(known >> SVO_AT_DEPTH_SHIFT); d < u_svo_depth; ++d) {
        uvec3 o = (pos >> uint(u_svo_depth - d - 1)) & 1u;
        node = (node_child[node] & SVO_PTR) + (o.x | (o.y << 1) | (o.z << 2));
    }
    return node_child[node] & SVO_PTR;
}
#else
uint fragment_leaf(uint i, uint packed_position) { return node_child[frag_node[i]] & SVO_PTR; }
#endif

void main() {
    uint i = svo_thread_index(256u);
    if (i >= u_count) return;
#ifdef SVO_FACES
    if (u_stride > 1u) { add_folded(i, node_child[frag_node[i]] & SVO_PTR); return; }
#endif
    uvec4 f = fragments[i];
    uint leaf = fragment_leaf(i, f.x & 0x3FFFFFFFu);
    uint weight = (f.y >> 24) & 7u;
#ifdef SVO_FACES
    if ((f.x & (1u << 30)) != 0u) atomicAdd(acc_albedo[leaf].w, weight);
    if ((f.x & (1u << 31)) != 0u) {
        atomicAdd(acc_albedo[leaf].x, (f.y & 0xFFu) * weight);
        atomicAdd(acc_albedo[leaf].y, ((f.y >> 8) & 0xFFu) * weight);
        atomicAdd(acc_albedo[leaf].z, ((f.y >> 16) & 0xFFu) * weight);
        atomicAdd(acc_faces[leaf * SVO_FACE_SUMS + 12u], weight);
#ifdef HAS_EMISSION
        atomicAdd(acc_emission[leaf].x, ((f.z >> 8) & 0xFFu) * weight);
        atomicAdd(acc_emission[leaf].y, ((f.z >> 16) & 0xFFu) * weight);
        atomicAdd(acc_emission[leaf].z, (f.z >> 24) * weight);
#endif
    }
    uint face = (f.y >> 27) & 7u;
    if (face < 6u) {
        atomicAdd(acc_faces[leaf * SVO_FACE_SUMS + 2u * face], (f.z & 0xFFu) * weight);
        atomicAdd(acc_faces[leaf * SVO_FACE_SUMS + 2u * face + 1u], f.w * weight);
    }
    leaf_position[leaf] = f.x & 0x3FFFFFFFu;
#else
    uint two_sided = (f.y >> 27) & 1u;
    atomicAdd(acc_albedo[leaf].x, (f.y & 0xFFu) * weight);
    atomicAdd(acc_albedo[leaf].y, ((f.y >> 8) & 0xFFu) * weight);
    atomicAdd(acc_albedo[leaf].z, ((f.y >> 16) & 0xFFu) * weight);
    atomicAdd(acc_albedo[leaf].w, weight);
    atomicAdd(acc_normal[leaf].x, (f.z & 0xFFu) * weight);
    atomicAdd(acc_normal[leaf].y, ((f.z >> 8) & 0xFFu) * weight);
    atomicAdd(acc_normal[leaf].z, ((f.z >> 16) & 0xFFu) * weight);
    atomicAdd(acc_normal[leaf].w, two_sided * weight);
#ifdef HAS_EMISSION
    atomicAdd(acc_emission[leaf].x, (f.w & 0xFFu) * weight);
    atomicAdd(acc_emission[leaf].y, ((f.w >> 8) & 0xFFu) * weight);
    atomicAdd(acc_emission[leaf].z, ((f.w >> 16) & 0xFFu) * weight);
#endif
    leaf_position[leaf] = f.x;
#endif
}
