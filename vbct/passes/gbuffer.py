"""Deferred G-buffer: albedo+specular (RGBA8), shading normal+roughness, camera-relative position (world -
eye: ``GBuffer.eye`` is the eye of the frame drawn), emission, geometric normal (float targets), depth.
Reads the scene; writes ``gbuffer``."""

from __future__ import annotations

from typing import Any

import moderngl
import numpy as np

from vbct.gl import Gpu
from vbct.gpu_scene import mat4_bytes, set_uniforms
from vbct.passes.base import Frame, PassContext, RenderPass
from vbct.scene_chunks import ClipVolume
from vbct.units import Units

# name -> (components, dtype); location order matches shaders/gbuffer.frag
GBUFFER_TARGETS = {
    "g_albedo": (4, "f1"),
    "g_normal": (4, "f2"),
    "g_position": (4, "f4"),
    "g_emission": (4, "f2"),
    "g_geometric": (4, "f2"),
}


# With temporal accumulation: previous-frame uv, object ID and previous view depth (shaders/gbuffer.frag).
MOTION_TARGET = ("g_motion", (4, "f4"))


class GBuffer:
    def __init__(self, gpu: Gpu, size: tuple[int, int], motion: bool = False) -> None:
        mem = gpu.memory
        self.size = size
        targets = dict(GBUFFER_TARGETS, **dict([MOTION_TARGET])) if motion else GBUFFER_TARGETS
        self.textures = {name: mem.texture("gbuffer", name, size, c, dtype) for name, (c, dtype) in
                         targets.items()}
        for tex in self.textures.values():
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.depth = mem.depth_texture("gbuffer", "g_depth", size)
        self.fbo = gpu.memory.framebuffer("gbuffer", list(self.textures.values()), self.depth)
        self.eye = np.zeros(3)  # float64 eye of the last frame: g_position holds world - eye

    def world_positions(self) -> np.ndarray:
        """(H, W, 4) float64 of the last frame, row 0 at the *bottom* (GL order): xyz world position (eye
        added back in float64), w = 1 where geometry was drawn."""
        w, h = self.size
        rel = np.frombuffer(self.textures["g_position"].read(), dtype="f4").reshape(h, w, 4).astype(np.float64)
        rel[..., :3] += self.eye * (rel[..., 3:4] != 0.0)
        return rel

    def bind(self, program: moderngl.Program | moderngl.ComputeShader, units: Units) -> None:
        """Bind every target that ``program`` samples, on units from ``units``."""
        for name, tex in self.textures.items():
            if name in program:
                unit = units.texture()
                tex.use(unit)
                program[name].value = unit  # type: ignore[union-attr]


class GBufferPass(RenderPass):
    name = "gbuffer"
    reads = ("scene_motion",)
    writes = ("gbuffer",)

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx.gpu, ctx.scene)
        gpu = ctx.gpu
        self.motion = ctx.settings.trace.temporal == "on"  # a motion-vector target for the history reprojection
        self.gbuffer = GBuffer(gpu, ctx.settings.render_size, motion=self.motion)
        self.program = gpu.shaders.program("common/scene.vert", "gbuffer.frag",
                                           defines={"GBUFFER_MOTION": 1} if self.motion else None)
        self._previous_clip: np.ndarray | None = None  # world -> the previous frame's clip (float64)

    def execute(self, frame: Frame) -> bool:
        ctx = self.gpu.ctx
        fbo = self.gbuffer.fbo
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)
        self.scene.bind_materials()
        set_uniforms(self.program, **self.scene.material_uniforms())
        self.program["u_view_proj"].write(mat4_bytes(frame.relative_view_proj))  # type: ignore[union-attr]
        previous = self._previous(frame, frame.read("scene_motion")) if self.motion else None
        self.scene.draw(self.program, frame.time, world_to_frame=frame.world_to_camera_relative, previous=previous,
                        cull=ClipVolume(frame.view_proj))  # only what the camera sees
        self.gbuffer.eye = frame.eye
        frame.write("gbuffer", self.gbuffer)
        return True

    def _previous(self, frame: Frame, motion: Any) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """(world -> previous clip, previous object transforms); the first frame is its own previous one."""
        clip = frame.view_proj
        previous = self._previous_clip if self._previous_clip is not None else clip
        self._previous_clip = clip
        return previous, motion.previous
