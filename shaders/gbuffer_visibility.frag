// G-buffer, pass 1 (visibility buffer, Burns & Hunt 2013): depth and which triangle is nearest, nothing else.
// The shading happens once per pixel in the resolve (shaders/gbuffer.frag) instead of once per depth-passing
// fragment (2.2x on Sponza). Without GBUFFER_CUTOUT (chunks without a cut-out material) the stage has no
// discard, so the depth test and write happen before it; with it, cut-out texels are holes as everywhere.
#ifdef GBUFFER_CUTOUT
#include "common/material.glsl"
in vec2 v_uv;
flat in int v_material;
#endif
// The id layout must match vbct/passes/gbuffer_geometry.py: object (0 static, i + 1 dynamic object i) in the
// top bits, the triangle's index in the object's index list + 1 below (0 = nothing drawn).
#define VISIBILITY_TRIANGLE_BITS 26
uniform int u_object_id;
uniform int u_first_triangle;  // the draw's first triangle: gl_PrimitiveID counts from 0 in every draw
layout(location = 0) out uint g_visibility;

void main() {
#ifdef GBUFFER_CUTOUT
    if (material_flag(v_material, FLAG_ALPHA_MASK)
            && material_is_hole(v_material, material_albedo(v_material, v_uv, -1.0).a)) discard;
#endif
    g_visibility = (uint(u_object_id) << VISIBILITY_TRIANGLE_BITS) | uint(u_first_triangle + gl_PrimitiveID + 1);
}
