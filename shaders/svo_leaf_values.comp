// Hand-built SVO inputs (tests, tools): each fragment writes its given value into its leaf's node value,
// bypassing resolve and injection. The host makes sure every leaf has exactly one fragment.
#define SVO_BUILD
#include "structures/svo.glsl"
layout(local_size_x = 256) in;
layout(std430, binding = 2) readonly buffer FragmentList { uvec4 fragments[]; };
layout(std430, binding = 5) readonly buffer FragmentNode { uint frag_node[]; };
layout(std430, binding = 1) writeonly buffer LeafPosition { uint leaf_position[]; };
layout(std430, binding = 6) writeonly buffer NodeValues { vec4 node_values[]; };
layout(std430, binding = 7) readonly buffer FragmentValues { vec4 fragment_values[]; };
uniform uint u_count;

void main() {
    uint i = svo_thread_index(256u);
    if (i >= u_count) return;
    uint leaf = node_child[frag_node[i]] & SVO_PTR;
    leaf_position[leaf] = fragments[i].x;
    node_values[u_svo_leaf_brick_base + leaf] = fragment_values[i];
}
