"""Direct lighting (reads ``gbuffer``, ``shadow_maps``; writes ``direct``) and the composite
(reads ``gbuffer``, ``direct``, optional ``indirect``; writes ``hdr``)."""

from __future__ import annotations

import moderngl
import numpy as np

from vbct.gl import Gpu
from vbct.gpu_scene import GpuScene, set_uniforms
from vbct.passes.base import Frame, Fullscreen, RenderPass

TERMS = ("direct", "diffuse", "specular", "ao")
VIEWS = {"composite": 0, "direct": 1, "diffuse": 2, "specular": 3, "ao": 4, "albedo": 5, "voxels": 6}


class DirectLightingPass(RenderPass):
    name = "direct"
    reads = ("gbuffer", "shadow_maps")
    writes = ("direct",)

    def __init__(self, gpu: Gpu, scene: GpuScene, size: tuple[int, int]) -> None:
        super().__init__(gpu, scene)
        self.target = gpu.memory.texture("lighting", "direct", size, 4, "f4")
        self.target.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.fbo = gpu.ctx.framebuffer([self.target])
        self.quad = Fullscreen(gpu, "direct.frag")

    def execute(self, frame: Frame) -> bool:
        prog = self.quad.program
        self.fbo.use()
        self.gpu.ctx.disable(moderngl.DEPTH_TEST)
        frame.resources["gbuffer"].bind(prog)
        frame.resources["shadow_maps"].bind_lights(prog)
        set_uniforms(prog, u_eye=tuple(frame.eye))
        self.quad.draw()
        frame.resources["direct"] = self.target
        return True


class CompositePass(RenderPass):
    name = "composite"
    reads = ("gbuffer", "direct")
    writes = ("hdr",)

    def __init__(self, gpu: Gpu, scene: GpuScene, size: tuple[int, int], terms: tuple[str, ...] = TERMS,
                 view: str = "composite") -> None:
        super().__init__(gpu, scene)
        self.size = size
        self.target = gpu.memory.texture("lighting", "hdr", size, 4, "f4")
        self.fbo = gpu.ctx.framebuffer([self.target])
        self.quad = Fullscreen(gpu, "composite.frag")
        self.terms = terms
        self.view = view
        self.black = gpu.memory.texture("lighting", "black", (1, 1), 4, "f4", data=np.zeros(4, "f4").tobytes())

    def execute(self, frame: Frame) -> bool:
        prog = self.quad.program
        self.fbo.use()
        self.gpu.ctx.disable(moderngl.DEPTH_TEST)
        unit = frame.resources["gbuffer"].bind(prog)
        indirect = frame.resources.get("indirect")
        specular = frame.resources.get("specular")
        for name, tex in (("t_direct", frame.resources["direct"]), ("t_indirect", indirect or self.black),
                          ("t_specular", specular or self.black)):
            tex.use(unit)
            set_uniforms(prog, **{name: unit})
            unit += 1
        set_uniforms(prog, u_ambient=tuple(float(c) for c in self.scene.scene.ambient),
                     u_terms=tuple(float(t in self.terms) for t in TERMS), u_has_indirect=int(indirect is not None),
                     u_view=VIEWS[self.view])
        self.quad.draw()
        frame.resources["hdr"] = self.target
        return True

    def read_hdr(self) -> np.ndarray:
        """The linear HDR image, (H, W, 3) float32, row 0 at the top."""
        w, h = self.size
        data = np.frombuffer(self.target.read(), dtype="f4").reshape(h, w, 4)
        return np.ascontiguousarray(np.flipud(data[..., :3]))
