"""The cone-trace pass: reads ``gbuffer`` and ``voxels`` (whatever structure the frame hands it); writes
``indirect`` (mean diffuse cone radiance = E/pi, AO in alpha) and ``specular``. The GLSL tracer is
shaders/conetrace.glsl; the structure plugs in through its ``sampler_glsl`` file, included as "structure.glsl"."""

from __future__ import annotations

import math
from typing import Any

import moderngl
import numpy as np

from vbct.gpu_scene import mat4_bytes, set_uniforms
from vbct.passes.base import Frame, PassContext, RenderPass
from vbct.units import Units

MAX_CONES = 32
GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


def diffuse_cone_directions(count: int) -> np.ndarray:
    """Tangent-space (z = normal) directions with a cosine-weighted distribution: a Vogel spiral of equal
    areas on the unit disk lifted to the hemisphere (Malley's method), so every cone has equal weight.
    One cone points along the normal."""
    if count == 1:
        return np.array([[0.0, 0.0, 1.0]])
    i = np.arange(count, dtype=np.float64)
    r = np.sqrt((i + 0.5) / count)
    phi = i * GOLDEN_ANGLE
    d = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(1.0 - r * r, 0.0))], axis=1)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


class ConeTracePass(RenderPass):
    """Traces the cones for the terms the settings ask for; not in the graph when none is asked for."""

    name = "conetrace"
    reads = ("gbuffer", "voxels")
    writes = ("indirect", "specular")

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx.gpu, ctx.scene)
        s = ctx.settings
        size = s.render_size
        mem = ctx.gpu.memory
        self.indirect = mem.texture("lighting", "indirect", size, 4, "f4")
        self.specular = mem.texture("lighting", "specular_indirect", size, 4, "f4")
        for t in (self.indirect, self.specular):
            t.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.fbo = mem.framebuffer("lighting", [self.indirect, self.specular])
        self.view_voxels = s.view == "voxels"
        self.trace = s.trace
        self.view_level = s.view_level
        traced = set(s.traced_terms)
        if self.view_voxels:
            traced = {t for t in s.terms if t in ("diffuse", "specular", "ao")}
        self.trace_diffuse = bool(traced & {"diffuse", "ao"})
        self.trace_specular = "specular" in traced
        self.dirs = diffuse_cone_directions(s.trace.cones)
        lo, hi = ctx.scene.scene.bounds()
        self.diagonal = float(np.linalg.norm(hi - lo))
        if ctx.structure is not None:
            self._program(ctx.structure)  # compile now, so the first frame times tracing, not the compiler

    @classmethod
    def wanted(cls, settings: Any) -> bool:
        return bool(settings.traced_terms)

    def _program(self, voxels: Any) -> moderngl.Program:
        """The tracer compiled with the structure's sampler (cached by the shader library)."""
        defines = dict(voxels.glsl_defines())
        if self.view_voxels:
            defines["VIEW_VOXELS"] = 1
        return self.gpu.shaders.program("common/fullscreen.vert", "conetrace.frag", defines=defines,
                                        aliases={"structure.glsl": voxels.sampler_glsl})

    def execute(self, frame: Frame) -> bool:
        voxels = frame.read("voxels")
        prog = self._program(voxels)
        self.fbo.use()
        self.gpu.ctx.disable(moderngl.DEPTH_TEST)
        units = Units.for_program(self.name)
        frame.read("gbuffer").bind(prog, units)
        voxels.bind(prog, units, origin=frame.eye)  # camera-relative, as the G-buffer
        dirs = np.zeros((MAX_CONES, 3), "f4")
        dirs[: len(self.dirs)] = self.dirs
        voxel = float(voxels.voxel_size())
        lo, hi = (np.asarray(b, np.float64) - frame.eye for b in voxels.trace_bounds())
        t = self.trace
        set_uniforms(prog, u_cone_count=len(self.dirs), u_cone_dirs=dirs,
                     u_diffuse_tan_half=math.tan(math.radians(t.aperture_deg) / 2.0), u_voxel=voxel,
                     u_min_step=0.5 * voxel,
                     u_max_distance=float(t.max_distance if t.max_distance is not None else self.diagonal),
                     u_ao_lambda=float(t.ao_falloff) / self.diagonal,
                     u_diffuse_step=float(t.diffuse_step), u_specular_step=float(t.specular_step),
                     u_trace_diffuse=int(self.trace_diffuse), u_trace_specular=int(self.trace_specular),
                     u_trace_min=tuple(float(x) for x in lo), u_trace_max=tuple(float(x) for x in hi),
                     u_radiance_unscale=1.0 / float(voxels.radiance_scale),
                     u_view_level_diameter=voxel * 2.0 ** self.view_level)
        if "u_inv_view_proj" in prog:
            inv = np.linalg.inv(frame.relative_view_proj)  # clip -> camera-relative world
            prog["u_inv_view_proj"].write(mat4_bytes(inv))  # type: ignore[union-attr]
        self._draw(prog)
        frame.write("indirect", self.indirect)
        frame.write("specular", self.specular)
        return True

    def _draw(self, prog: moderngl.Program) -> None:
        """One full-viewport triangle; the vertex array is made once per program variant."""
        vaos: dict[int, moderngl.VertexArray] = self.__dict__.setdefault("_vaos", {})
        if id(prog) not in vaos:
            vaos[id(prog)] = self.gpu.memory.vertex_array("passes", prog, [])
        vaos[id(prog)].render(moderngl.TRIANGLES, vertices=3)
