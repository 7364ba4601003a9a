// Shared vertex stage of every pass that draws the scene (shadow maps, G-buffer, voxelization).
in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
in int in_material;

uniform mat4 u_model;      // object -> world (identity for static geometry)
uniform mat4 u_view_proj;  // world -> clip (identity for the voxelizer, whose geometry stage projects)

out vec3 v_world;
out vec3 v_normal;
out vec2 v_uv;
flat out int v_material;

void main() {
    vec4 world = u_model * vec4(in_position, 1.0);
    v_world = world.xyz;
    v_normal = transpose(inverse(mat3(u_model))) * in_normal;
    v_uv = in_uv;
    v_material = in_material;
    gl_Position = u_view_proj * world;
}
