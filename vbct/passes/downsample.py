"""Supersampling resolve (``--ssaa K``): reads ``hdr_supersampled`` (the composite at K x the image size) and
writes ``hdr``, the K x K box mean of it (shaders/box_downsample.frag). Only in the graph when K > 1; with K = 1
the composite writes ``hdr`` itself and nothing changes.

Why here, on linear HDR and before tone mapping: the path-traced reference integrates radiance over each pixel
with a box filter, so the matching estimate is the mean of linear radiance samples; every consumer (PNG tone
map, FLIP, RMSE, the viewer's present) then sees one image at the output size.
"""

from __future__ import annotations

from typing import Any

import moderngl
import numpy as np

from vbct.gpu_scene import set_uniforms
from vbct.passes.base import Frame, Fullscreen, PassContext, RenderPass, read_rgb
from vbct.units import Units

SUPERSAMPLED = "hdr_supersampled"  # the composite's output when ssaa > 1


class DownsamplePass(RenderPass):
    name = "downsample"
    reads = (SUPERSAMPLED,)
    writes = ("hdr",)

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx.gpu, ctx.scene)
        s = ctx.settings
        self.factor = int(s.ssaa)
        self.size = (s.width, s.height)
        self.target = ctx.gpu.memory.texture("lighting", "hdr", self.size, 4, "f4")
        self.fbo = ctx.gpu.memory.framebuffer("lighting", [self.target])
        self.quad = Fullscreen(ctx.gpu, "box_downsample.frag")

    @classmethod
    def wanted(cls, settings: Any) -> bool:
        return int(settings.ssaa) > 1

    def execute(self, frame: Frame) -> bool:
        prog = self.quad.program
        self.fbo.use()
        self.gpu.ctx.disable(moderngl.DEPTH_TEST)
        unit = Units.for_program(self.name).texture()
        frame.read(SUPERSAMPLED).use(unit)
        set_uniforms(prog, t_supersampled=unit, u_factor=self.factor)
        self.quad.draw()
        frame.write("hdr", self.target)
        return True

    def read_hdr(self) -> np.ndarray:
        """The linear HDR image at the output size, (H, W, 3) float32, row 0 at the top."""
        return read_rgb(self.target, self.size)
