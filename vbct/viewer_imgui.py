"""Dear ImGui (imgui-bundle) on the viewer's moderngl context: the platform side fed from the viewer's input
queue (vbct/viewer_input.py), and a renderer of ImGui's draw data written with moderngl (imgui-bundle's own
OpenGL backends need PyOpenGL, and would bypass GpuMemory).

imgui_bundle is imported here only, and this module only by the viewer, so a headless render never needs it.
"""

from __future__ import annotations

import ctypes
from typing import Any

import moderngl
import numpy as np

from vbct.gl import Gpu

GROUP = "hud"  # GpuMemory group of every ImGui texture and buffer


def _imgui() -> Any:
    from imgui_bundle import imgui

    return imgui


def _glfw_to_imgui_keys() -> dict[int, Any]:
    import glfw

    K = _imgui().Key
    # No Tab: it is the viewer's "next structure", and in ImGui it would move keyboard focus into the HUD.
    out = {glfw.KEY_LEFT: K.left_arrow, glfw.KEY_RIGHT: K.right_arrow,
           glfw.KEY_UP: K.up_arrow, glfw.KEY_DOWN: K.down_arrow, glfw.KEY_PAGE_UP: K.page_up,
           glfw.KEY_PAGE_DOWN: K.page_down, glfw.KEY_HOME: K.home, glfw.KEY_END: K.end,
           glfw.KEY_DELETE: K.delete, glfw.KEY_BACKSPACE: K.backspace, glfw.KEY_ENTER: K.enter,
           glfw.KEY_ESCAPE: K.escape, glfw.KEY_SPACE: K.space, glfw.KEY_LEFT_CONTROL: K.left_ctrl,
           glfw.KEY_RIGHT_CONTROL: K.right_ctrl, glfw.KEY_LEFT_SHIFT: K.left_shift,
           glfw.KEY_RIGHT_SHIFT: K.right_shift, glfw.KEY_LEFT_ALT: K.left_alt, glfw.KEY_RIGHT_ALT: K.right_alt}
    for i in range(26):
        out[glfw.KEY_A + i] = getattr(K, chr(ord("a") + i))
    return out


class ImGuiLayer:
    """One ImGui context drawn over the window's default framebuffer after the scene is presented."""

    def __init__(self, gpu: Gpu, namespace: str = "viewer") -> None:
        imgui = _imgui()
        self.gpu, self.namespace = gpu, namespace
        self.context = imgui.create_context()
        io = imgui.get_io()
        io.set_ini_filename("")  # no imgui.ini beside the user's files
        io.backend_flags |= imgui.BackendFlags_.renderer_has_textures  # textures created and updated below
        limit = int(gpu.ctx.info["GL_MAX_TEXTURE_SIZE"])
        imgui.get_platform_io().renderer_texture_max_width = limit
        imgui.get_platform_io().renderer_texture_max_height = limit
        self.keys = _glfw_to_imgui_keys()
        self.program = gpu.shaders.program("imgui.vert", "imgui.frag")
        self.textures: dict[int, moderngl.Texture] = {}
        self._next_texture = 1
        self._capacity = (0, 0)
        self.vbo: moderngl.Buffer | None = None
        self.ibo: moderngl.Buffer | None = None
        self.vao: moderngl.VertexArray | None = None

    # --- platform side ---------------------------------------------------------------------------------
    def wants_keyboard(self) -> bool:
        """Only while typing into a field (e.g. Ctrl+click on a slider): the HUD has no other use for keys, and
        want_capture_keyboard stays true whenever a HUD widget has focus, which would swallow every binding."""
        return bool(_imgui().get_io().want_text_input)

    def key(self, glfw_key: int, down: bool, mods: int) -> None:
        import glfw

        imgui, io = _imgui(), _imgui().get_io()
        io.add_key_event(imgui.Key.mod_ctrl, bool(mods & glfw.MOD_CONTROL))
        io.add_key_event(imgui.Key.mod_shift, bool(mods & glfw.MOD_SHIFT))
        io.add_key_event(imgui.Key.mod_alt, bool(mods & glfw.MOD_ALT))
        if glfw_key in self.keys:
            io.add_key_event(self.keys[glfw_key], down)

    def char(self, codepoint: int) -> None:
        _imgui().get_io().add_input_character(codepoint)

    def mouse_pos(self, x: float, y: float) -> None:
        _imgui().get_io().add_mouse_pos_event(float(x), float(y))

    def mouse_button(self, button: int, down: bool) -> None:
        if 0 <= button < 5:
            _imgui().get_io().add_mouse_button_event(button, down)

    def scroll(self, dx: float, dy: float) -> None:
        _imgui().get_io().add_mouse_wheel_event(float(dx), float(dy))

    def new_frame(self, dt: float, window_size: tuple[int, int], framebuffer_size: tuple[int, int]) -> None:
        imgui = _imgui()
        io = imgui.get_io()
        io.delta_time = max(float(dt), 1e-4)
        io.display_size = imgui.ImVec2(float(window_size[0]), float(window_size[1]))
        sx = framebuffer_size[0] / max(window_size[0], 1)
        sy = framebuffer_size[1] / max(window_size[1], 1)
        io.display_framebuffer_scale = imgui.ImVec2(sx, sy)
        imgui.new_frame()

    # --- renderer side ---------------------------------------------------------------------------------
    def render(self) -> None:
        """End the ImGui frame and draw it into the bound (default) framebuffer."""
        imgui = _imgui()
        imgui.render()
        data = imgui.get_draw_data()
        with self.gpu.memory.scope(self.namespace):
            self._update_textures()
            self._draw(data)

    def _update_textures(self) -> None:
        imgui = _imgui()
        for tex in imgui.get_platform_io().textures:
            if tex.status == imgui.ImTextureStatus.want_create:
                tid = self._next_texture
                self._next_texture += 1
                pixels = np.asarray(tex.get_pixels_array(), np.uint8).tobytes()
                gl_tex = self.gpu.memory.texture(GROUP, f"imgui_texture{tid}", (tex.width, tex.height), 4,
                                                 data=pixels)
                gl_tex.filter = (moderngl.LINEAR, moderngl.LINEAR)  # ImGui's baked lines need bilinear
                gl_tex.repeat_x = gl_tex.repeat_y = False
                self.textures[tid] = gl_tex
                tex.set_tex_id(tid)
                tex.status = imgui.ImTextureStatus.ok
            elif tex.status == imgui.ImTextureStatus.want_updates:
                gl_tex = self.textures[int(tex.tex_id)]
                full = np.asarray(tex.get_pixels_array(), np.uint8).reshape(tex.height, tex.width, 4)
                for r in tex.updates:
                    block = np.ascontiguousarray(full[r.y:r.y + r.h, r.x:r.x + r.w])
                    gl_tex.write(block.tobytes(), viewport=(r.x, r.y, r.w, r.h))
                tex.status = imgui.ImTextureStatus.ok
            elif tex.status == imgui.ImTextureStatus.want_destroy and tex.unused_frames > 0:
                tid = int(tex.tex_id)
                self.textures.pop(tid, None)
                self.gpu.memory.release(f"imgui_texture{tid}", GROUP)
                tex.set_tex_id(0)
                tex.status = imgui.ImTextureStatus.destroyed

    def _buffers(self, vertex_bytes: int, index_bytes: int) -> None:
        """Grow the stream buffers (doubling, so a growing HUD reallocates rarely)."""
        if vertex_bytes <= self._capacity[0] and index_bytes <= self._capacity[1] and self.vao is not None:
            return
        cap = (max(vertex_bytes, 2 * self._capacity[0], 65536), max(index_bytes, 2 * self._capacity[1], 65536))
        mem = self.gpu.memory
        mem.release("imgui_vao", GROUP)
        self.vbo = mem.buffer(GROUP, "imgui_vertices", reserve=cap[0], replace=True)
        self.ibo = mem.buffer(GROUP, "imgui_indices", reserve=cap[1], replace=True)
        content = [(self.vbo, "2f 2f 4f1", "in_pos", "in_uv", "in_color")]
        vao = self.gpu.ctx.vertex_array(self.program, content, self.ibo, index_element_size=_imgui().INDEX_SIZE)
        self.vao = mem.track(GROUP, vao, name="imgui_vao")
        self._capacity = cap

    def _draw(self, data: Any) -> None:
        imgui = _imgui()
        ctx = self.gpu.ctx
        fb_w = int(data.display_size.x * data.framebuffer_scale.x)
        fb_h = int(data.display_size.y * data.framebuffer_scale.y)
        if fb_w <= 0 or fb_h <= 0 or not data.cmd_lists:
            return
        isize = imgui.INDEX_SIZE
        self._buffers(max(c.vtx_buffer.size() for c in data.cmd_lists) * imgui.VERTEX_SIZE,
                      max(c.idx_buffer.size() for c in data.cmd_lists) * isize)
        self.program["u_display_pos"].value = (data.display_pos.x, data.display_pos.y)
        self.program["u_display_size"].value = (data.display_size.x, data.display_size.y)
        self.program["u_texture"].value = 0
        ctx.viewport = (0, 0, fb_w, fb_h)
        ctx.enable_only(moderngl.BLEND)
        ctx.blend_func = (moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA, moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA)
        scale, origin = data.framebuffer_scale, data.display_pos
        try:
            for cmds in data.cmd_lists:
                self.vbo.write(ctypes.string_at(cmds.vtx_buffer.data_address(),
                                                cmds.vtx_buffer.size() * imgui.VERTEX_SIZE))
                self.ibo.write(ctypes.string_at(cmds.idx_buffer.data_address(), cmds.idx_buffer.size() * isize))
                for cmd in cmds.cmd_buffer:
                    x0, y0 = (cmd.clip_rect.x - origin.x) * scale.x, (cmd.clip_rect.y - origin.y) * scale.y
                    x1, y1 = (cmd.clip_rect.z - origin.x) * scale.x, (cmd.clip_rect.w - origin.y) * scale.y
                    if x1 <= x0 or y1 <= y0:
                        continue
                    ctx.scissor = (int(x0), int(fb_h - y1), int(x1 - x0), int(y1 - y0))
                    self.textures[int(cmd.tex_ref.get_tex_id())].use(0)
                    self.vao.render(moderngl.TRIANGLES, vertices=cmd.elem_count, first=cmd.idx_offset)
        finally:
            ctx.scissor = None
            ctx.disable(moderngl.BLEND)

    def release(self) -> None:
        imgui = _imgui()
        with self.gpu.memory.scope(self.namespace):
            self.gpu.memory.release_group(GROUP)
        self.textures.clear()
        self.vao = self.vbo = self.ibo = None
        imgui.get_io().backend_flags &= ~imgui.BackendFlags_.renderer_has_textures
        imgui.destroy_context(self.context)
