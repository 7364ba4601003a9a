// Shared vertex stage of every pass that draws the scene (shadow maps, G-buffer, voxelization).
in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
in int in_material;

// Every pass draws in a small frame of its own, composed in float64 on the CPU (vbct/gpu_scene.py draw):
// the G-buffer camera-relative (world - eye), shadow maps relative to the light, the voxelizer in lattice
// coordinates (voxel units). Vertex buffers are relative to their own origin.
uniform mat4 u_model;      // vertex buffer -> the pass's frame
uniform mat4 u_view_proj;  // the pass's frame -> clip (identity for the voxelizer, whose geometry stage projects)

out vec3 v_world;          // position in the pass's frame (camera-relative world, or lattice coordinates)
out vec3 v_normal;
out vec2 v_uv;
flat out int v_material;
#ifdef GBUFFER_MOTION
// Motion vectors (G-buffer with --temporal on): the same vertex in the previous frame's clip space, through
// the draw's previous transform and the previous camera, composed in float64 on the CPU.
uniform mat4 u_prev_model_clip;
out vec4 v_clip;
out vec4 v_prev_clip;
#endif

void main() {
    vec4 world = u_model * vec4(in_position, 1.0);
    v_world = world.xyz;
    // Inverse transpose, rescaled to determinant 1: the frame's scale (1 / voxel size in the voxelizer)
    // leaves normals unit length however small or large the scene is.
    mat3 linear = mat3(u_model);
    v_normal = transpose(inverse(linear)) * in_normal * pow(abs(determinant(linear)), 1.0 / 3.0);
    v_uv = in_uv;
    v_material = in_material;
    gl_Position = u_view_proj * world;
#ifdef GBUFFER_MOTION
    v_clip = gl_Position;
    v_prev_clip = u_prev_model_clip * vec4(in_position, 1.0);
#endif
}
