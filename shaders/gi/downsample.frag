// Low-resolution G-buffer for the diffuse cones. Each low-res texel takes ONE full-res pixel of its S x S block
// as it is, never an average (the mean of two surfaces' positions and normals lies on neither, and the cones
// traced from it would light a surface that is not there): the nearest one (smallest view depth), so thin
// foreground geometry keeps its samples, or, with temporal accumulation, this frame's jittered pixel of the
// block when it has geometry, so that over S*S frames every full-res pixel is traced exactly.
in vec2 v_texcoord;
uniform sampler2D g_position;
uniform sampler2D g_normal;
uniform sampler2D g_geometric;
uniform int u_scale;
uniform ivec2 u_jitter;   // this frame's pixel of the block; x < 0: nearest depth only
uniform vec3 u_forward;   // camera forward: view depth = dot(camera-relative position, forward)
layout(location = 0) out vec4 lr_position;
layout(location = 1) out vec4 lr_normal;
layout(location = 2) out vec4 lr_geometric;

void main() {
    ivec2 q = ivec2(gl_FragCoord.xy);
    ivec2 full = textureSize(g_position, 0);
    ivec2 base = q * u_scale;
    ivec2 pick = ivec2(-1);
    if (u_jitter.x >= 0) {
        ivec2 p = min(base + u_jitter, full - 1);
        if (texelFetch(g_position, p, 0).w != 0.0) pick = p;
    }
    if (pick.x < 0) {
        float best = 3.0e38;
        pick = min(base, full - 1);
        for (int j = 0; j < u_scale; ++j) {
            for (int i = 0; i < u_scale; ++i) {
                ivec2 p = base + ivec2(i, j);
                if (any(greaterThanEqual(p, full))) continue;
                vec4 pos = texelFetch(g_position, p, 0);
                float z = dot(pos.xyz, u_forward);
                if (pos.w != 0.0 && z < best) { best = z; pick = p; }
            }
        }
    }
    lr_position = texelFetch(g_position, pick, 0);
    lr_normal = texelFetch(g_normal, pick, 0);
    lr_geometric = texelFetch(g_geometric, pick, 0);
}
