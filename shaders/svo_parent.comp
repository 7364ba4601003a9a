// SVO construction: parent pointers. Each occupied interior node writes itself into its 8 children
// (each child has exactly one writer). Runs over all interior levels at once after allocation.
#define SVO_BUILD
#include "structures/svo.glsl"
layout(local_size_x = 256) in;
uniform uint u_count;   // interior nodes (pool indices 0 .. u_count - 1)

void main() {
    uint n = svo_thread_index(256u);
    if (n >= u_count) return;
    if (n == 0u) node_parent[0] = 0u;
    uint w = node_child[n];
    if ((w & SVO_OCCUPIED) == 0u) return;
    uint c = w & SVO_PTR;
    for (uint i = 0u; i < 8u; ++i) node_parent[c + i] = n;
}
