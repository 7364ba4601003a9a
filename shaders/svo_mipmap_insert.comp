// SVO mipmap insert for depth u_level < D: an occupied node's value is 1/8 of the sum of its 8 children
// (unoccupied children count 0) -- the dense chain's box filter, so node values equal the dense mip level.
// SVO_FACES (directional voxels): per face, the dense grid's rule (common/voxel_faces.glsl face_downsample:
// the two children along the face's axis composited front to back, then the four pairs averaged), rounded to
// fp16 by the same rgba16f image stores as the dense grid's mips, so node values equal the dense directional
// mips per face.
#define SVO_BUILD
#include "structures/svo.glsl"
layout(local_size_x = 256) in;
#ifdef SVO_FACES
layout(rgba16f, binding = 0) uniform coherent image3D u_node_faces;  // svo_node_face_texel
#else
layout(std430, binding = 6) buffer NodeValues { vec4 node_values[]; };
#endif
uniform uint u_offset;
uniform uint u_count;
uniform int u_level;
#ifdef SVO_NODE_LIST
// Static/dynamic segregation (vbct/structures/svo/segregation.py): only the listed nodes of depth u_level
// (svo_select.comp), instead of the level's range from u_offset.
layout(std430, binding = 7) readonly buffer NodeList { uint node_list[]; };
uniform uint u_list_base;
#define SVO_THREAD_NODE(i) node_list[u_list_base + (i)]
#else
#define SVO_THREAD_NODE(i) (u_offset + (i))
#endif

#ifdef SVO_FACES
vec4 face_value(uint brick, int f) { return imageLoad(u_node_faces, svo_node_face_texel(brick, f)); }
#endif

void main() {
    uint i = svo_thread_index(256u);
    if (i >= u_count) return;
    uint n = SVO_THREAD_NODE(i);
    uint w = node_child[n];
    if ((w & SVO_OCCUPIED) == 0u) return;
    uint c = w & SVO_PTR;
#ifdef SVO_FACES
    uint bricks[8];  // child k at offset (k & 1, (k >> 1) & 1, k >> 2), face_downsample's order; ~0: empty
    for (uint k = 0u; k < 8u; ++k) {
        uint cw = node_child[c + k];
        bricks[k] = (cw & SVO_OCCUPIED) != 0u ? svo_brick(cw, u_level + 1) : 0xFFFFFFFFu;
    }
    uint brick = svo_brick(w, u_level);
    for (int f = 0; f < 6; ++f) {
        vec4 children[8];
        for (int k = 0; k < 8; ++k) children[k] = bricks[k] != 0xFFFFFFFFu ? face_value(bricks[k], f) : vec4(0.0);
        imageStore(u_node_faces, svo_node_face_texel(brick, f), face_downsample(f, children));
    }
#else
    vec4 sum = vec4(0.0);
    for (uint k = 0u; k < 8u; ++k) {
        uint cw = node_child[c + k];
        if ((cw & SVO_OCCUPIED) != 0u) sum += node_values[svo_brick(cw, u_level + 1)];
    }
    node_values[svo_brick(w, u_level)] = sum * 0.125;
#endif
}
