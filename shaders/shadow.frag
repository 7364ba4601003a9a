// Depth-only shadow map pass; cut-out texels cast no shadow.
#include "common/material.glsl"
in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
flat in int v_material;
void main() {
    if (material_flag(v_material, FLAG_ALPHA_MASK)) {
        if (material_is_hole(v_material, material_albedo(v_material, v_uv, -1.0).a)) discard;
    }
}
