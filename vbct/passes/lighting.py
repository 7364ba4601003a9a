"""Direct lighting (reads ``gbuffer``, ``shadow_maps``, ``sun_cascades``; writes ``direct``) and the composite
(reads ``gbuffer``, ``direct``, and ``indirect``/``specular`` when the cone tracer runs; writes ``hdr``)."""

from __future__ import annotations

from typing import Any

import moderngl
import numpy as np

from vbct.gpu_scene import mat4_bytes, set_uniforms
from vbct.passes.base import Frame, Fullscreen, PassContext, RenderPass, lighting_target, read_rgb
from vbct.passes.downsample import SUPERSAMPLED
from vbct.scene.model import light_defines
from vbct.scene.sky import sky_uniforms
from vbct.settings import TERMS, VIEWS
from vbct.units import Units

VIEW_IDS = {name: i for i, name in enumerate(VIEWS)}


class DirectLightingPass(RenderPass):
    name = "direct"
    reads = ("gbuffer", "shadow_maps", "sun_cascades")
    writes = ("direct",)

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx.gpu, ctx.scene)
        size = ctx.settings.render_size
        self.target, self.fbo = lighting_target(ctx.gpu, "direct", size)
        self.quad = Fullscreen(ctx.gpu, "direct.frag", defines=light_defines(ctx.scene.scene))

    def execute(self, frame: Frame) -> bool:
        prog = self.quad.program
        self.fbo.use()
        self.gpu.ctx.disable(moderngl.DEPTH_TEST)
        units = Units.for_program(self.name)
        frame.read("gbuffer").bind(prog, units)
        frame.read("shadow_maps").bind_lights(prog, units, origin=frame.eye)  # camera-relative, as the G-buffer
        frame.read("sun_cascades").bind(prog, units, origin=frame.eye)
        self.quad.draw()
        frame.write("direct", self.target)
        return True


class CompositePass(RenderPass):
    name = "composite"
    writes = ("hdr",)

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx.gpu, ctx.scene)
        s = ctx.settings
        self.size = s.render_size
        self.traced = bool(s.traced_terms)
        self.reads = ("gbuffer", "direct", "indirect", "specular") if self.traced else ("gbuffer", "direct")
        # With a sky the diffuse cones (traced for the diffuse or the AO term) carry it; else it is unoccluded.
        self.sky_traced = bool(set(s.traced_terms) & {"diffuse", "ao"})
        # Supersampled (ssaa > 1): the downsample pass (vbct/passes/downsample.py) makes ``hdr`` from this.
        self.writes = ("hdr",) if s.ssaa == 1 else (SUPERSAMPLED,)
        self.target = ctx.gpu.memory.texture("lighting", self.writes[0], self.size, 4, "f4")
        self.fbo = ctx.gpu.memory.framebuffer("lighting", [self.target])
        # Known when the graph is built (the traced terms change only with a rebuild): compiled in, the sky's
        # closed-form path (two acos and sin a pixel, run under a lane mask by llvmpipe even when no pixel takes
        # it) leaves the program: Sponza's composite 24 -> 16 CPU ms, the same image. Only with a sky: without
        # one the branch is dead anyway, and dropping it lets LLVM schedule the rest differently (last bits).
        sky_traced = self.sky_traced and ctx.scene.scene.sky is not None
        self.quad = Fullscreen(ctx.gpu, "composite.frag", defines={"SKY_TRACED": 1} if sky_traced else None)
        self.black = ctx.gpu.memory.texture("lighting", "black", (1, 1), 4, "f4", data=np.zeros(4, "f4").tobytes())
        self.retune(s)

    def retune(self, settings: Any) -> None:
        self.terms, self.view = tuple(settings.terms), settings.view

    def execute(self, frame: Frame) -> bool:
        prog = self.quad.program
        self.fbo.use()
        self.gpu.ctx.disable(moderngl.DEPTH_TEST)
        units = Units.for_program(self.name)
        frame.read("gbuffer").bind(prog, units)
        traced = {name: frame.read(name) for name in self.reads if name in ("indirect", "specular")}
        indirect, specular = traced.get("indirect"), traced.get("specular")
        for name, tex in (("t_direct", frame.read("direct")), ("t_indirect", indirect or self.black),
                          ("t_specular", specular or self.black)):
            unit = units.texture()
            tex.use(unit)
            set_uniforms(prog, **{name: unit})
        sky_traced = int(self.sky_traced and indirect is not None)
        set_uniforms(prog, **sky_uniforms(self.scene.scene.sky), u_sky_traced=sky_traced)
        if "u_inv_view_proj" in prog:  # the background's sky direction per pixel
            prog["u_inv_view_proj"].write(mat4_bytes(np.linalg.inv(frame.relative_view_proj)))  # type: ignore[union-attr]
        set_uniforms(prog, u_ambient=tuple(float(c) for c in self.scene.scene.ambient),
                     u_terms=tuple(float(t in self.terms) for t in TERMS), u_has_indirect=int(indirect is not None),
                     u_view=VIEW_IDS[self.view])
        self.quad.draw()
        frame.write(self.writes[0], self.target)
        return True

    def read_hdr(self) -> np.ndarray:
        """The linear HDR image at the render size, (H, W, 3) float32, row 0 at the top."""
        return read_rgb(self.target, self.size)
