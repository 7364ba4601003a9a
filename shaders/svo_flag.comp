// SVO construction, flag pass for depth u_level (>= 1): every voxel fragment marks the node of its cell at
// that depth occupied. The fragment's node at depth u_level - 1 is kept in frag_node (one step down per
// level instead of a root-to-leaf descent). All writers of a node set the same bit with atomicOr, so there is
// no lock and no ordering between fragments (cannot deadlock on llvmpipe's SIMD lanes nor on SIMT GPUs).
#define SVO_BUILD
#include "structures/svo.glsl"
layout(local_size_x = 256) in;
layout(std430, binding = 2) readonly buffer FragmentList { uvec4 fragments[]; };
layout(std430, binding = 5) buffer FragmentNode { uint frag_node[]; };
uniform uint u_count;   // fragments in this list
uniform int u_level;
uniform uint u_stride;  // uvec4 per record: 1, or SVO_AGGREGATE_UINTS / 4 for folded static leaves (0 = 1)

void main() {
    uint i = svo_thread_index(256u);
    if (i >= u_count) return;
    uint packed_position = fragments[i * max(u_stride, 1u)].x & 0x3FFFFFFFu;
    uvec3 pos = uvec3(packed_position >> 20, packed_position >> 10, packed_position) & 0x3FFu;
    uint parent = u_level == 1 ? 0u : frag_node[i];
    uvec3 o = (pos >> uint(u_svo_depth - u_level)) & 1u;
    uint node = (node_child[parent] & SVO_PTR) + (o.x | (o.y << 1) | (o.z << 2));
    atomicOr(node_child[node], SVO_OCCUPIED);
    frag_node[i] = node;
}
