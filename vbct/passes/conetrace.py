"""The cone-trace pass: reads ``gbuffer`` and ``voxels`` (whatever structure the frame hands it); writes
``indirect`` (mean diffuse cone radiance = E/pi, AO in alpha) and ``specular``. The GLSL tracer is
shaders/conetrace.glsl; the structure plugs in through its ``sampler_glsl`` file, included as "structure.glsl".

When the diffuse cones are split off (vbct.passes.gi_lowres: ``--gi-scale 2|4`` or ``--temporal on``) this pass
traces only the specular cone, at full rate, and ``LowResConeTracePass`` the diffuse ones on the low-res
G-buffer (``indirect_lowres``), rotated about the normal by a per-frame angle under temporal accumulation."""

from __future__ import annotations

import math
from typing import Any

import moderngl
import numpy as np

from vbct.gpu_scene import mat4_bytes, set_uniforms
from vbct.passes.base import Frame, PassContext, RenderPass, lighting_target
from vbct.passes.gi_lowres import lowres_size, lowres_wanted, splits_diffuse, splits_specular
from vbct.scene.sky import sky_uniforms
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
    lowres = False  # traces on the low-res G-buffer

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx.gpu, ctx.scene)
        s = ctx.settings
        self._targets(ctx)
        self.view_voxels = s.view == "voxels"
        self.trace = s.trace
        self.view_level = s.view_level
        traced = set(s.traced_terms)
        if self.view_voxels:
            traced = {t for t in s.terms if t in ("diffuse", "specular", "ao")}
        self.trace_diffuse = bool(traced & {"diffuse", "ao"})
        self.trace_specular = "specular" in traced
        # With a sky the diffuse cones also carry the sky (what AO used to scale): their voxel light only
        # when the diffuse term is on (shaders/conetrace.frag u_voxel_diffuse).
        self.voxel_diffuse = "diffuse" in traced
        if splits_diffuse(s):  # the diffuse cones are LowResConeTracePass's
            self.trace_diffuse = False
        if splits_specular(s):  # ... and the specular cone too (--specular-rate gi)
            self.trace_specular = False
        self.writes = tuple(n for n, split in (("indirect", splits_diffuse(s)), ("specular", splits_specular(s)))
                            if not split)
        # The low-res tracer's specular cone: its radiance without the low-res pixel's specular weight.
        self.specular_demodulated = self.lowres and splits_specular(s)
        self.dirs = diffuse_cone_directions(s.trace.cones)
        lo, hi = ctx.scene.scene.bounds()
        self.diagonal = float(np.linalg.norm(hi - lo))
        if ctx.structure is not None:
            self._program(ctx.structure)  # compile now, so the first frame times tracing, not the compiler

    @classmethod
    def wanted(cls, settings: Any) -> bool:
        return bool(settings.traced_terms) and not (splits_diffuse(settings) and splits_specular(settings))

    def _targets(self, ctx: PassContext) -> None:
        """Full-res indirect (diffuse, AO) and specular targets; with the diffuse cones split off the first is
        only where the tracer's unused first output goes."""
        size = ctx.settings.render_size  # the G-buffer's (K x the image with --ssaa K)
        mem = ctx.gpu.memory
        self.indirect = mem.texture("lighting", "indirect", size, 4, "f4")
        self.specular = mem.texture("lighting", "specular_indirect", size, 4, "f4")
        for t in (self.indirect, self.specular):
            t.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.fbo = mem.framebuffer("lighting", [self.indirect, self.specular])

    def _program(self, voxels: Any) -> moderngl.Program:
        """The tracer compiled with the structure's sampler (cached by the shader library)."""
        defines = dict(voxels.glsl_defines())
        if self.view_voxels:
            defines["VIEW_VOXELS"] = 1
        if self.specular_demodulated:
            defines["SPECULAR_DEMODULATED"] = 1
        return self.gpu.shaders.program("common/fullscreen.vert", "conetrace.frag", defines=defines,
                                        aliases={"structure.glsl": voxels.sampler_glsl})

    def execute(self, frame: Frame) -> bool:
        self._trace(frame, frame.read("gbuffer"), self.dirs)
        outputs = {"indirect": self.indirect, "specular": self.specular}
        for name in self.writes:  # one of them alone when the other's cones are traced at low res
            frame.write(name, outputs[name])
        return True

    def _trace(self, frame: Frame, gbuffer: Any, cone_dirs: np.ndarray) -> None:
        """Draw the tracer over ``gbuffer`` into this pass's framebuffer, with the given diffuse cone set."""
        voxels = frame.read("voxels")
        prog = self._program(voxels)
        self.fbo.use()
        self.gpu.ctx.disable(moderngl.DEPTH_TEST)
        units = Units.for_program(self.name)
        gbuffer.bind(prog, units)
        voxels.bind(prog, units, origin=frame.eye)  # camera-relative, as the G-buffer
        dirs = np.zeros((MAX_CONES, 3), "f4")
        dirs[: len(cone_dirs)] = cone_dirs
        voxel = float(voxels.voxel_size())
        lo, hi = (np.asarray(b, np.float64) - frame.eye for b in voxels.trace_bounds())
        t = self.trace
        set_uniforms(prog, u_cone_count=len(cone_dirs), u_cone_dirs=dirs,
                     u_diffuse_tan_half=math.tan(math.radians(t.aperture_deg) / 2.0), u_voxel=voxel,
                     u_min_step=0.5 * voxel,
                     u_max_distance=float(t.max_distance if t.max_distance is not None else self.diagonal),
                     u_ao_lambda=float(t.ao_falloff) / self.diagonal,
                     u_diffuse_step=float(t.diffuse_step), u_specular_step=float(t.specular_step),
                     u_trace_diffuse=int(self.trace_diffuse), u_trace_specular=int(self.trace_specular),
                     u_trace_min=tuple(float(x) for x in lo), u_trace_max=tuple(float(x) for x in hi),
                     u_radiance_unscale=1.0 / float(voxels.radiance_scale),
                     u_view_level_diameter=voxel * 2.0 ** self.view_level, u_voxel_diffuse=int(self.voxel_diffuse),
                     **sky_uniforms(self.scene.scene.sky))
        if "u_inv_view_proj" in prog:
            inv = np.linalg.inv(frame.relative_view_proj)  # clip -> camera-relative world
            prog["u_inv_view_proj"].write(mat4_bytes(inv))  # type: ignore[union-attr]
        self._draw(prog)

    def _draw(self, prog: moderngl.Program) -> None:
        """One full-viewport triangle; the vertex array is made once per program variant."""
        vaos: dict[int, moderngl.VertexArray] = self.__dict__.setdefault("_vaos", {})
        if id(prog) not in vaos:
            vaos[id(prog)] = self.gpu.memory.vertex_array("passes", prog, [])
        vaos[id(prog)].render(moderngl.TRIANGLES, vertices=3)


def rotated_about_normal(dirs: np.ndarray, angle: float) -> np.ndarray:
    """Tangent-space cone directions turned by ``angle`` about z (the normal): the same cosine-weighted set,
    other directions; equal weights stay equal."""
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return dirs @ rot.T


class LowResConeTracePass(ConeTracePass):
    """The cones that left the full-rate tracer, on the low-res G-buffer: the diffuse ones (and AO) into
    ``indirect_lowres``, the specular one (``--specular-rate gi``) into ``specular_lowres``. Frame k of temporal
    accumulation turns the diffuse cone set by k x the golden angle, so a still view integrates ever new
    directions."""

    name = "conetrace_lowres"
    reads = ("gbuffer_lowres", "voxels")
    writes = ("indirect_lowres", "specular_lowres")
    lowres = True

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx)
        s = ctx.settings
        self.trace_diffuse, self.trace_specular = splits_diffuse(s), splits_specular(s)
        self.writes = tuple(n for n, on in (("indirect_lowres", self.trace_diffuse),
                                            ("specular_lowres", self.trace_specular)) if on)

    def _targets(self, ctx: PassContext) -> None:
        s = ctx.settings
        size = lowres_size(s.render_size, int(s.trace.gi_scale))
        if not splits_specular(s):
            self.indirect, self.fbo = lighting_target(ctx.gpu, "indirect_lowres", size)
            return
        mem = ctx.gpu.memory
        self.indirect, self.specular = (mem.texture("lighting", n, size, 4, "f4") for n in ("indirect_lowres",
                                                                                             "specular_lowres"))
        for t in (self.indirect, self.specular):
            t.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.fbo = mem.framebuffer("lighting", [self.indirect, self.specular])

    @classmethod
    def wanted(cls, settings: Any) -> bool:
        return lowres_wanted(settings)

    def execute(self, frame: Frame) -> bool:
        lowres = frame.read("gbuffer_lowres")
        dirs = rotated_about_normal(self.dirs, lowres.rotation * GOLDEN_ANGLE) if lowres.rotation else self.dirs
        self._trace(frame, lowres, dirs)
        for name in self.writes:  # the diffuse term, the specular one or both
            frame.write(name, self.indirect if name == "indirect_lowres" else self.specular)
        return True
