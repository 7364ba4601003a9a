"""Reduced-resolution diffuse GI (``--gi-scale 2|4``, and the temporal path at any scale):

- ``gi_downsample`` (reads ``gbuffer``, writes ``gbuffer_lowres``): one full-res pixel per S x S block, the
  nearest (or this frame's jittered one), copied as it is (shaders/gi/downsample.frag);
- the diffuse cones are traced on it (vbct.passes.conetrace.LowResConeTracePass -> ``indirect_lowres``); the
  specular cone stays full-rate unless ``--specular-rate gi`` (then it is traced there too, ``specular_lowres``,
  and ``gi_specular_upsample`` upsamples it as ``gi_upsample`` does the diffuse term);
- ``gi_upsample`` (reads both G-buffers and ``indirect_lowres``, writes ``indirect``): joint bilateral
  upsampling (shaders/gi/bilateral.glsl). With ``--temporal on`` vbct.passes.temporal does this instead.

At ``--gi-scale 1 --temporal off`` none of these passes is in the graph: the frame is today's full-rate trace.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import moderngl
import numpy as np

from vbct.gl import Gpu
from vbct.gpu_scene import set_uniforms
from vbct.passes.base import Frame, Fullscreen, PassContext, RenderPass, lighting_target
from vbct.transforms import look_at_rotation
from vbct.units import Units

# Low-res target name (as the cone tracer samples it) -> (components, dtype), as the full-res G-buffer's.
LOWRES_TARGETS = {"lr_position": (4, "f4"), "lr_normal": (4, "f2"), "lr_geometric": (4, "f2")}
DEPTH_TOLERANCE = 0.02  # relative plane distance where a tap's weight reaches 0 (2 % of the view depth)


def splits_diffuse(settings: Any) -> bool:
    """Whether the diffuse cones leave the full-rate tracer: a GI scale above 1 or temporal accumulation, with
    a diffuse or AO term traced (the voxel debug view never splits)."""
    t = settings.trace
    return ((t.gi_scale > 1 or t.temporal == "on") and settings.view != "voxels"
            and bool(set(settings.traced_terms) & {"diffuse", "ao"}))


def splits_specular(settings: Any) -> bool:
    """Whether the specular cone leaves the full-rate tracer too (``--specular-rate gi`` at a GI scale above 1,
    the specular term traced): traced with the diffuse cones on the low-res G-buffer, upsampled by
    ``gi_specular_upsample``. A rough cone's radiance varies as slowly over the image as a diffuse cone's."""
    t = settings.trace
    return (t.specular_rate == "gi" and t.gi_scale > 1 and settings.view != "voxels"
            and "specular" in settings.traced_terms)


def lowres_wanted(settings: Any) -> bool:
    """Whether the low-res G-buffer and tracer are in the graph: some cone leaves the full-rate tracer."""
    return splits_diffuse(settings) or splits_specular(settings)


def lowres_size(size: tuple[int, int], scale: int) -> tuple[int, int]:
    return (max(1, math.ceil(size[0] / scale)), max(1, math.ceil(size[1] / scale)))


def camera_forward(frame: Frame) -> tuple[float, float, float]:
    """The camera's forward axis in world (= camera-relative) space: view depth = dot(position, forward)."""
    rot = look_at_rotation(frame.camera.eye, frame.camera.target, frame.camera.up)
    return tuple(float(x) for x in -rot[2, :3])  # type: ignore[return-value]


class LowResGBuffer:
    """The low-res G-buffer: its targets are bound under the names the cone tracer samples (``g_position``,
    ``g_normal``, ``g_geometric``), or as ``lr_*`` for the upsampling passes. ``jitter`` is this frame's
    pixel of each block (None: nearest depth), ``rotation`` the index of this frame's cone rotation."""

    def __init__(self, gpu: Gpu, size: tuple[int, int], scale: int) -> None:
        mem = gpu.memory
        self.scale = scale
        self.size = size
        self.textures = {name: mem.texture("gbuffer", name, size, c, dtype) for name, (c, dtype) in
                         LOWRES_TARGETS.items()}
        for tex in self.textures.values():
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.fbo = mem.framebuffer("gbuffer", list(self.textures.values()))
        self.jitter: tuple[int, int] | None = None
        self.rotation = 0

    def bind(self, program: Any, units: Units, as_gbuffer: bool = True) -> None:
        for name, tex in self.textures.items():
            uniform = name.replace("lr_", "g_") if as_gbuffer else name
            if uniform in program:
                unit = units.texture()
                tex.use(unit)
                program[uniform].value = unit


def jitter_sequence(scale: int) -> list[tuple[int, int]]:
    """Every pixel of an S x S block once, in a bit-reversed (radical-inverse) order so that any run of
    consecutive frames covers the block evenly."""
    n = scale * scale
    bits = max(1, (n - 1).bit_length())
    order = sorted(range(n), key=lambda i: int(f"{i:0{bits}b}"[::-1], 2))
    return [(i % scale, i // scale) for i in order]


class GiDownsamplePass(RenderPass):
    name = "gi_downsample"
    reads = ("gbuffer",)
    writes = ("gbuffer_lowres",)

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx.gpu, ctx.scene)
        t = ctx.settings.trace
        self.scale = int(t.gi_scale)
        self.temporal = t.temporal == "on"
        self.lowres = LowResGBuffer(ctx.gpu, lowres_size(ctx.settings.render_size, self.scale),
                                    self.scale)
        self.quad = Fullscreen(ctx.gpu, "gi/downsample.frag")
        self.sequence = jitter_sequence(self.scale)
        self.frame_index = 0

    @classmethod
    def wanted(cls, settings: Any) -> bool:
        return lowres_wanted(settings)

    def execute(self, frame: Frame) -> bool:
        gbuffer = frame.read("gbuffer")
        if frame.cut:  # a camera cut: the sequence starts again, as in a fresh renderer (vbct.camera_cut)
            self.frame_index = 0
        k = self.frame_index
        self.frame_index += 1
        lr = self.lowres
        # Temporal: block pixel k mod S^2, and a new cone rotation once every pixel of the block had its turn,
        # so each full-res pixel sees a different rotation at each of its visits.
        lr.jitter = self.sequence[k % len(self.sequence)] if self.temporal else None
        lr.rotation = k // len(self.sequence) if self.temporal else 0
        prog = self.quad.program
        lr.fbo.use()
        self.gpu.ctx.disable(moderngl.DEPTH_TEST)
        gbuffer.bind(prog, Units.for_program(self.name))
        set_uniforms(prog, u_scale=self.scale, u_jitter=lr.jitter if lr.jitter is not None else (-1, -1),
                     u_forward=camera_forward(frame))
        self.quad.draw()
        frame.write("gbuffer_lowres", lr)
        return True


def bind_upsampling(prog: Any, units: Units, gbuffer: Any, lowres: LowResGBuffer, term: Any, frame: Frame) -> None:
    """What shaders/gi/bilateral.glsl needs: both G-buffers, the low-res term and the weights' constants."""
    gbuffer.bind(prog, units)
    lowres.bind(prog, units, as_gbuffer=False)
    unit = units.texture()
    term.use(unit)
    set_uniforms(prog, t_lowres=unit, u_scale=lowres.scale, u_depth_tolerance=DEPTH_TOLERANCE,
                 u_forward=camera_forward(frame))


class GiUpsamplePass(RenderPass):
    """Joint bilateral upsampling of a low-res term (``reads[2]``) into the full-res resource ``writes[0]``."""

    name = "gi_upsample"
    reads = ("gbuffer", "gbuffer_lowres", "indirect_lowres")
    writes = ("indirect",)
    target_name = "indirect_upsampled"
    defines: ClassVar[dict[str, object] | None] = None

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx.gpu, ctx.scene)
        size = ctx.settings.render_size
        self.target, self.fbo = lighting_target(ctx.gpu, self.target_name, size)
        self.quad = Fullscreen(ctx.gpu, "gi/upsample.frag", defines=self.defines)

    @classmethod
    def wanted(cls, settings: Any) -> bool:
        return splits_diffuse(settings) and settings.trace.temporal != "on"

    def execute(self, frame: Frame) -> bool:
        prog = self.quad.program
        self.fbo.use()
        self.gpu.ctx.disable(moderngl.DEPTH_TEST)
        bind_upsampling(prog, Units.for_program(self.name), frame.read("gbuffer"), frame.read("gbuffer_lowres"),
                        frame.read(self.reads[2]), frame)
        self.quad.draw()
        frame.write(self.writes[0], self.target)
        return True


class SpecularUpsamplePass(GiUpsamplePass):
    """The low-res specular cone (``--specular-rate gi``) brought to full resolution the same way, unless
    gi_temporal is in the graph (then it upsamples it with the diffuse term's taps)."""

    name = "gi_specular_upsample"
    reads = ("gbuffer", "gbuffer_lowres", "specular_lowres")
    writes = ("specular",)
    target_name = "specular_upsampled"
    # The pixel's specular weight, which the low-res cone is traced without (conetrace.frag).
    defines: ClassVar[dict[str, object] | None] = {"SPECULAR_WEIGHT": 1}

    @classmethod
    def wanted(cls, settings: Any) -> bool:
        # With temporal accumulation of the diffuse cones gi_temporal upsamples it (vbct.passes.temporal).
        return splits_specular(settings) and not (splits_diffuse(settings) and settings.trace.temporal == "on")


def read_rgba(tex: moderngl.Texture) -> np.ndarray:
    """(H, W, 4) float32 of a 4-channel float texture (f2 or f4), GL order (row 0 at the bottom)."""
    w, h = tex.size
    return np.frombuffer(tex.read(), tex.dtype).reshape(h, w, 4).astype(np.float32)
