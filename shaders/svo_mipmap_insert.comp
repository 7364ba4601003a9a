// SVO mipmap insert for depth u_level < D: an occupied node's value is 1/8 of the sum of its 8 children
// (unoccupied children count 0) -- the dense chain's box filter, so node values equal the dense mip level.
#define SVO_BUILD
#include "structures/svo.glsl"
layout(local_size_x = 256) in;
layout(std430, binding = 6) buffer NodeValues { vec4 node_values[]; };
uniform uint u_offset;
uniform uint u_count;
uniform int u_level;

void main() {
    uint i = svo_thread_index(256u);
    if (i >= u_count) return;
    uint n = u_offset + i;
    uint w = node_child[n];
    if ((w & SVO_OCCUPIED) == 0u) return;
    uint c = w & SVO_PTR;
    vec4 sum = vec4(0.0);
    for (uint k = 0u; k < 8u; ++k) {
        uint cw = node_child[c + k];
        if ((cw & SVO_OCCUPIED) != 0u) sum += node_values[svo_brick(cw, u_level + 1)];
    }
    node_values[svo_brick(w, u_level)] = sum * 0.125;
}
