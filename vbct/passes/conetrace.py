"""The cone-trace pass: reads ``gbuffer`` and ``voxels`` (any structure); writes ``indirect`` (mean diffuse
cone radiance = E/pi, AO in alpha) and ``specular``. The GLSL tracer is shaders/conetrace.glsl; the
structure plugs in through its ``sampler_glsl`` file, included as "structure.glsl"."""

from __future__ import annotations

import math
from typing import Any

import moderngl
import numpy as np

from vbct.gl import Gpu
from vbct.gpu_scene import GpuScene, mat4_bytes, set_uniforms
from vbct.passes.base import Frame, Fullscreen, RenderPass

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
    name = "conetrace"
    reads = ("gbuffer", "voxels")
    writes = ("indirect", "specular")

    def __init__(self, gpu: Gpu, scene: GpuScene, structure: Any, settings: Any, size: tuple[int, int]) -> None:
        super().__init__(gpu, scene)
        self.structure = structure
        self.settings = settings
        mem = gpu.memory
        self.indirect = mem.texture("lighting", "indirect", size, 4, "f4")
        self.specular = mem.texture("lighting", "specular_indirect", size, 4, "f4")
        for t in (self.indirect, self.specular):
            t.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.fbo = gpu.ctx.framebuffer([self.indirect, self.specular])
        defines = dict(structure.glsl_defines())
        if settings.view == "voxels":
            defines["VIEW_VOXELS"] = 1
        self.quad = Fullscreen(gpu, "conetrace.frag", defines=defines,
                               aliases={"structure.glsl": structure.sampler_glsl})
        self.dirs = diffuse_cone_directions(settings.cones)
        lo, hi = scene.scene.bounds()
        self.diagonal = float(np.linalg.norm(hi - lo))

    def execute(self, frame: Frame) -> bool:
        s = self.settings
        prog = self.quad.program
        self.fbo.use()
        self.gpu.ctx.disable(moderngl.DEPTH_TEST)
        unit = frame.resources["gbuffer"].bind(prog)
        self.structure.bind(prog, unit)
        dirs = np.zeros((MAX_CONES, 3), "f4")
        dirs[: len(self.dirs)] = self.dirs
        voxel = float(self.structure.voxel_size())
        lo, hi = self.structure.trace_bounds()
        terms = set(s.terms)
        options = s.options
        set_uniforms(prog, u_eye=tuple(frame.eye), u_cone_count=len(self.dirs), u_cone_dirs=dirs,
                     u_diffuse_tan_half=math.tan(math.radians(s.aperture_deg) / 2.0), u_voxel=voxel,
                     u_min_step=0.5 * voxel, u_max_distance=float(options.get("max_distance", self.diagonal)),
                     u_ao_lambda=float(options.get("ao_falloff", 1.0)) / self.diagonal,
                     u_diffuse_step=float(options.get("diffuse_step", 1.0)),
                     u_specular_step=float(options.get("specular_step", 0.5)),
                     u_trace_diffuse=int(bool(terms & {"diffuse", "ao"})), u_trace_specular=int("specular" in terms),
                     u_trace_min=tuple(float(x) for x in lo), u_trace_max=tuple(float(x) for x in hi),
                     u_radiance_unscale=1.0 / float(self.structure.radiance_scale),
                     u_view_level_diameter=voxel * 2.0 ** s.view_level)
        if "u_inv_view_proj" in prog:
            prog["u_inv_view_proj"].write(mat4_bytes(np.linalg.inv(frame.view_proj)))  # type: ignore[union-attr]
        self.quad.draw()
        frame.resources["indirect"] = self.indirect
        frame.resources["specular"] = self.specular
        return True
