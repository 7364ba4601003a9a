"""Deferred G-buffer: albedo+specular (RGBA8), shading normal+roughness, camera-relative position (world -
eye: ``GBuffer.eye`` is the eye of the frame drawn), emission, geometric normal (float targets), depth.
Reads the scene; writes ``gbuffer``.

Drawn as a visibility buffer (Burns & Hunt 2013): pass 1 rasterizes depth and each pixel's nearest triangle id
(shaders/gbuffer_visibility.frag; only cut-out materials do colour work there, their mask), pass 2 resolves the
targets once per pixel from that triangle (shaders/gbuffer.frag, vbct/passes/gbuffer_geometry.py). On llvmpipe
shading every depth-passing fragment was 2.2x the pixels of a Sponza view; the resolve shades each pixel once."""

from __future__ import annotations

from typing import Any

import moderngl
import numpy as np

from vbct.gl import Gpu
from vbct.gpu_scene import TEXTURE_UNIT_SPECULAR, mat4_bytes, set_uniforms
from vbct.passes.base import Frame, Fullscreen, PassContext, RenderPass
from vbct.passes.gbuffer_geometry import GeometryTextures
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
        # Pass 1's target: 0 = nothing drawn, else the nearest triangle (vbct.passes.gbuffer_geometry.visibility_id).
        self.visibility = mem.texture("gbuffer", "g_visibility", size, 1, "u4")
        self.visibility.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.visibility_fbo = mem.framebuffer("gbuffer", [self.visibility], self.depth)
        self.fbo = mem.framebuffer("gbuffer", list(self.textures.values()))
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
        # Pass 1: chunks without a cut-out material through a stage with no discard (depth tested and written
        # before it runs), then the cut-out chunks and the movers through the one with the mask's discard.
        self.opaque = gpu.shaders.program("common/scene.vert", "gbuffer_visibility.frag")
        self.cutout = gpu.shaders.program("common/scene.vert", "gbuffer_visibility.frag", defines={"GBUFFER_CUTOUT": 1})
        self.resolve = Fullscreen(gpu, "gbuffer.frag", defines={"GBUFFER_MOTION": 1} if self.motion else None)
        self.geometry = GeometryTextures(gpu, ctx.scene)
        self._previous_clip: np.ndarray | None = None  # world -> the previous frame's clip (float64)

    def execute(self, frame: Frame) -> bool:
        self._visibility(frame)
        models = self.scene.model_matrices(frame.time)
        previous = self._previous(frame, frame.read("scene_motion")) if self.motion else (frame.view_proj, models)
        self.geometry.update(frame.world_to_camera_relative, models, *previous)
        ctx = self.gpu.ctx
        ctx.disable(moderngl.DEPTH_TEST)
        self.gbuffer.fbo.use()  # every pixel is written: no clear
        prog = self.resolve.program
        self.scene.bind_materials()
        set_uniforms(prog, **self.scene.material_uniforms(), **ray_uniforms(frame))
        # After the material arrays' units, through Units: it unbinds a sampler object an earlier pass left on a
        # unit (a structure's mipmapped sampler left where g_objects is bound made it incomplete: NaN positions).
        alloc = Units.for_program("gbuffer_resolve")
        for _ in range(TEXTURE_UNIT_SPECULAR + 1):  # the material arrays' units, bound above
            alloc.texture()
        visibility_unit, *geometry_units = (alloc.texture() for _ in range(4))
        self.geometry.bind(prog, geometry_units)
        self.gbuffer.visibility.use(visibility_unit)
        prog["g_visibility"].value = visibility_unit  # type: ignore[union-attr]
        self.resolve.draw()
        self.gbuffer.eye = frame.eye
        frame.write("gbuffer", self.gbuffer)
        return True

    def _visibility(self, frame: Frame) -> None:
        """Pass 1: depth and the nearest triangle's id in every pixel."""
        ctx = self.gpu.ctx
        fbo = self.gbuffer.visibility_fbo
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)  # two-sided as every surface: the resolve turns normals to the viewer
        self.scene.bind_materials()
        cull = ClipVolume(frame.view_proj)  # only what the camera sees
        for prog, cutout, dynamic in ((self.opaque, False, False), (self.cutout, True, True)):
            set_uniforms(prog, **self.scene.material_uniforms())
            prog["u_view_proj"].write(mat4_bytes(frame.relative_view_proj))  # type: ignore[union-attr]
            self.scene.draw(prog, frame.time, dynamic=dynamic, world_to_frame=frame.world_to_camera_relative,
                            cull=cull, cutout=cutout)

    def _previous(self, frame: Frame, motion: Any) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """(world -> previous clip, previous object transforms); the first frame is its own previous one."""
        clip = frame.view_proj
        previous = self._previous_clip if self._previous_clip is not None else clip
        self._previous_clip = clip
        return previous, motion.previous


def ray_uniforms(frame: Frame) -> dict[str, np.ndarray]:
    """The resolve's pixel rays: camera-relative direction through window position (x, y) = origin + x dx + y dy,
    from the inverse of the relative view-projection (float64) at the far plane (linear in x, y there)."""
    w, h = frame.size
    inverse = np.linalg.inv(frame.relative_view_proj)

    def ray(x: float, y: float) -> np.ndarray:
        p = inverse @ np.array([2.0 * x / w - 1.0, 2.0 * y / h - 1.0, 1.0, 1.0])
        return p[:3] / p[3]

    origin = ray(0.0, 0.0)
    return {"u_ray_origin": origin, "u_ray_dx": ray(1.0, 0.0) - origin, "u_ray_dy": ray(0.0, 1.0) - origin}
