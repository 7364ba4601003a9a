// Dear ImGui's vertices (vbct/viewer_imgui.py): pixel positions with the origin top left, premultiplied by
// nothing; the projection maps the display rectangle to clip space.
in vec2 in_pos;
in vec2 in_uv;
in vec4 in_color;
uniform vec2 u_display_pos;
uniform vec2 u_display_size;
out vec2 v_uv;
out vec4 v_color;
void main() {
    vec2 ndc = (in_pos - u_display_pos) / u_display_size * 2.0 - 1.0;
    v_uv = in_uv;
    v_color = in_color;
    gl_Position = vec4(ndc.x, -ndc.y, 0.0, 1.0);
}
