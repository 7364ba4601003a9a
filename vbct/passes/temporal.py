"""Temporal accumulation of the diffuse cones (``--temporal on``; shaders/gi/temporal.frag).

``gi_temporal`` reads ``gbuffer`` (with its motion-vector target), ``gbuffer_lowres`` (this frame's jittered
samples) and ``indirect_lowres`` (their cones, rotated this frame), and writes ``indirect``: the upsampled
current frame blended with the reprojected, validated and clamped history. The history (colour, view depth +
object ID + history length, normal) is two sets of full-res textures made through GpuMemory, written and read
in turn; the set written this frame is next frame's history. With ``--specular-rate gi`` it also reads
``specular_lowres`` and writes ``specular``: the low-res specular cone upsampled with the same taps, no history.
"""

from __future__ import annotations

from typing import Any

import moderngl
import numpy as np

from vbct.gpu_scene import set_uniforms
from vbct.passes.base import Frame, Fullscreen, PassContext, RenderPass
from vbct.passes.gi_lowres import bind_upsampling, lowres_size, read_rgba, splits_diffuse, splits_specular
from vbct.units import Units

HISTORY_TARGETS = {"h_color": "f4", "h_geo": "f4", "h_normal": "f2"}  # shaders/gi/temporal.frag outputs
CLAMP_TARGETS = ("t_clamp_lo", "t_clamp_hi")  # shaders/gi/temporal_clamp.frag outputs
MAX_HISTORY = 8  # N_max exact samples: at gi-scale 2 a still pixel averages its last 8 visits (32 frames)
# Clamp to mean +- gamma sigma of the current 3 x 3 neighbourhood (YCoCg). Diffuse light at a surface point
# changes only when the scene does (an object or a light moved: scene_motion), never with the camera, so the
# clamp is tight only then. In a still scene a loose box keeps the history through the cone rotation, whose
# change is spatially coherent (one rotation per frame) and which a tight box takes for a lighting change:
# flicker on the atrium's dolly (vbct.stability, dense 32^3 isotropic, 128x72) is 0.050 at 1.5 sigma, 0.043 at 3. When
# something moved, the first frame after the atrium's block jumps keeps 0.38 of the old light on the static
# surfaces whose light changed at 1 sigma, 0.78 at 3 (tests/test_temporal.py, isotropic voxels).
GAMMA_STILL = 3.0
GAMMA_MOVING = 1.0
HISTORY_DEPTH = 0.03  # a history tap whose view depth is off by > 3 % of the expected one is another surface
HISTORY_NORMAL_COS = 0.9  # ... or whose normal is > 25.8 degrees off


class TemporalPass(RenderPass):
    name = "gi_temporal"
    reads = ("gbuffer", "gbuffer_lowres", "indirect_lowres", "scene_motion")
    writes = ("indirect",)

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx.gpu, ctx.scene)
        size = ctx.settings.render_size
        mem = ctx.gpu.memory
        self.sets: list[dict[str, moderngl.Texture]] = []
        for i in range(2):
            textures = {name: mem.texture("lighting", f"history{i}_{name}", size, 4, dtype)
                        for name, dtype in HISTORY_TARGETS.items()}
            for tex in textures.values():
                tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self.sets.append(textures)
        # --specular-rate gi: the low-res specular cone is upsampled here too, with the diffuse term's taps (one
        # pass instead of a gi_specular_upsample that computes the same weights again), into a 4th target.
        self.specular: moderngl.Texture | None = None
        extra: list[moderngl.Texture] = []
        if splits_specular(ctx.settings):  # (this pass is in the graph only when the diffuse cones split too)
            self.reads = (*self.reads, "specular_lowres")
            self.writes = ("indirect", "specular")
            self.specular = mem.texture("lighting", "specular_upsampled", size, 4, "f4")
            self.specular.filter = (moderngl.NEAREST, moderngl.NEAREST)
            extra = [self.specular]
        self.fbos = [mem.framebuffer("lighting", [*t.values(), *extra]) for t in self.sets]
        self.quad = Fullscreen(ctx.gpu, "gi/temporal.frag", defines={"TEMPORAL_SPECULAR": 1} if extra else None)
        # The history clamp box per low-res texel (gi/temporal_clamp.frag), float32 so that the full-res clamp
        # reads the values it would compute itself: Sponza 640x360 gi_temporal ~53 -> ~37 fetches a pixel.
        low = lowres_size(size, int(ctx.settings.trace.gi_scale))
        self.box = {name: mem.texture("lighting", f"temporal_{name}", low, 4, "f4") for name in CLAMP_TARGETS}
        for tex in self.box.values():
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.box_fbo = mem.framebuffer("lighting", list(self.box.values()))
        self.box_quad = Fullscreen(ctx.gpu, "gi/temporal_clamp.frag")
        self.frames = 0

    @classmethod
    def wanted(cls, settings: Any) -> bool:
        return splits_diffuse(settings) and settings.trace.temporal == "on"

    def execute(self, frame: Frame) -> bool:
        if frame.cut:
            self.reset()
        prog = self.quad.program
        write, read = self.frames % 2, (self.frames + 1) % 2
        self.gpu.ctx.disable(moderngl.DEPTH_TEST)
        motion = frame.read("scene_motion")
        gamma = GAMMA_MOVING if motion.moved or motion.lights_changed else GAMMA_STILL
        self._clamp_box(frame, gamma)
        self.fbos[write].use()
        units = Units.for_program(self.name)
        bind_upsampling(prog, units, frame.read("gbuffer"), frame.read("gbuffer_lowres"),
                        frame.read("indirect_lowres"), frame)
        textures = {**self.sets[read], **self.box}
        if self.specular is not None:
            textures["t_specular_lowres"] = frame.read(self.reads[-1])  # "specular_lowres"
        for name, tex in textures.items():
            unit = units.texture()
            tex.use(unit)
            set_uniforms(prog, **{name: unit})
        set_uniforms(prog, u_history_valid=int(self.frames > 0), u_max_history=float(MAX_HISTORY),
                     u_history_depth=HISTORY_DEPTH, u_history_normal_cos=HISTORY_NORMAL_COS)
        self.quad.draw()
        self.frames += 1
        frame.write("indirect", self.sets[write]["h_color"])
        for name in self.writes[1:]:  # "specular", with --specular-rate gi
            frame.write(name, self.specular)
        return True

    def _clamp_box(self, frame: Frame, gamma: float) -> None:
        """This frame's clamp box (mean +- gamma sigma of each low-res texel's 3 x 3) into ``self.box``."""
        prog = self.box_quad.program
        self.box_fbo.use()
        units = Units.for_program("gi_temporal_clamp")
        frame.read("gbuffer_lowres").bind(prog, units, as_gbuffer=False)
        unit = units.texture()
        frame.read("indirect_lowres").use(unit)
        set_uniforms(prog, t_lowres=unit, u_gamma=gamma)
        self.box_quad.draw()

    def reset(self) -> None:
        """Forget the history (a camera cut): the next frame is the upsampled current one; the jitter and
        cone rotation sequence goes on."""
        self.frames = 0

    def history_length(self) -> np.ndarray:
        """(H, W) exact samples in each pixel's history after the last frame (GL order), for tests/reports."""
        return read_rgba(self.sets[(self.frames + 1) % 2]["h_geo"])[..., 2]
