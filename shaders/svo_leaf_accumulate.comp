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
layout(std430, binding = 7) buffer LeafNormal { uvec4 acc_normal[]; };     // x y z sums, two-sided weight
#ifdef HAS_EMISSION
layout(std430, binding = 0) buffer LeafEmission { uvec4 acc_emission[]; };  // r g b sums
#endif
layout(std430, binding = 1) writeonly buffer LeafPosition { uint leaf_position[]; };
uniform uint u_count;

void main() {
    uint i = svo_thread_index(256u);
    if (i >= u_count) return;
    uvec4 f = fragments[i];
    uint leaf = node_child[frag_node[i]] & SVO_PTR;
    uint weight = (f.y >> 24) & 7u;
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
}
