"""Drawing the scene into a depth map (a whole map, or one tile of an atlas), shared by every shadow map:
the sun's cascades, the injection maps and the point lights' cube atlases."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import moderngl
import numpy as np

from vbct.gpu_scene import mat4_bytes, set_uniforms
from vbct.scene_chunks import ClipVolume
from vbct.transforms import relative_to, translation


class DepthDrawer:
    """The depth-only program and the render state of a shadow map: no culling (thin two-sided geometry casts
    from both sides) and a slope-scaled polygon offset."""

    def __init__(self, gpu: Any, scene: Any, slope_bias: tuple[float, float] = (2.0, 4.0)) -> None:
        self.gpu, self.scene, self.slope_bias = gpu, scene, slope_bias
        self.program = gpu.shaders.program("common/scene.vert", "shadow.frag")
        # Static chunks and dynamic objects without a cut-out material: no fragment stage
        # (shaders/shadow_opaque.frag). The depth map is the same: depth-tested writes keep the nearest depth
        # whatever the draw order, and the vertex stage (the same source) rasterizes the same depths.
        self.opaque = gpu.shaders.program("common/scene.vert", "shadow_opaque.frag")
        # Cumulative work counters (draw calls and triangles submitted, static and dynamic apart): the shadow
        # caches' tests and frame stats read differences of these. They count what was asked for; what chunk
        # culling left of it is in GpuScene.draw_counts.
        self.counts = {"static_draws": 0, "static_triangles": 0, "dynamic_draws": 0, "dynamic_triangles": 0}

    def begin(self) -> None:
        ctx = self.gpu.ctx
        self.scene.bind_materials()
        set_uniforms(self.program, **self.scene.material_uniforms())
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)
        ctx.polygon_offset = self.slope_bias

    def end(self) -> None:
        self.gpu.ctx.polygon_offset = (0.0, 0.0)

    def draw(self, fbo: moderngl.Framebuffer, view_proj: np.ndarray, origin: np.ndarray, time: float,
             viewport: tuple[int, int, int, int] | None = None, clear: bool = True, static: bool = True,
             dynamic: bool = True, only_dynamic: int | Sequence[int] | None = None,
             region: tuple[int, int, int, int] | None = None) -> None:
        """Draw the scene (its ``static`` geometry and/or its ``dynamic`` objects, or the dynamic object(s)
        ``only_dynamic`` alone) at ``time`` with the world -> clip ``view_proj``, relative to ``origin``
        (float64: the large translations cancel before the cast). ``region``: the texels of ``viewport`` the
        draw can change (the caller's scissor); chunks outside it are not submitted."""
        if viewport is not None:
            fbo.viewport = viewport
        fbo.use()  # moderngl applies a framebuffer's viewport when it is bound
        if clear:
            fbo.clear(depth=1.0, viewport=viewport)
        o = np.asarray(origin, dtype=np.float64)
        to_clip = mat4_bytes(relative_to(view_proj, o))
        # Only what lies in the map's clip volume (the near and far planes clip too), or in the region's part of
        # it: a scrolled cascade draws strips a few texels wide, and the vertex work is the cost.
        crop = np.eye(4) if region is None or viewport is None else region_crop(viewport, region)
        cull = ClipVolume(crop @ np.asarray(view_proj, np.float64))
        split = static and only_dynamic is None
        frame = translation(-o)
        self.opaque["u_view_proj"].write(to_clip)  # type: ignore[union-attr]
        self.program["u_view_proj"].write(to_clip)  # type: ignore[union-attr]
        if split:
            self.scene.draw(self.opaque, time, static=True, dynamic=False, world_to_frame=frame, cull=cull,
                            cutout=False)
            self.scene.draw(self.program, time, static=True, dynamic=False, world_to_frame=frame, cull=cull,
                            cutout=True)
        objects = _objects(only_dynamic, len(self.scene.dynamic) if dynamic else 0)
        self._draw_dynamic(objects, time, frame, cull)
        self._count(static and only_dynamic is None, objects)

    def _draw_dynamic(self, objects: list[int], time: float, frame: np.ndarray, cull: ClipVolume) -> None:
        """Each dynamic object through the program its materials need (the same depths, any order); one
        GpuScene.draw when they all share a program and are all the scene's (its animation matrices computed
        once: the sky maps draw the movers into 24 tiles a frame, ~0.4 ms of Python a call on llvmpipe)."""
        cutout = self.scene.cutout_dynamic
        if objects and len(objects) == len(self.scene.dynamic) and len({bool(cutout[i]) for i in objects}) == 1:
            program = self.program if cutout[objects[0]] else self.opaque
            self.scene.draw(program, time, static=False, dynamic=True, world_to_frame=frame, cull=cull)
            return
        for i in objects:
            program = self.program if cutout[i] else self.opaque
            self.scene.draw(program, time, static=False, only_dynamic=i, world_to_frame=frame, cull=cull)

    def _count(self, static: bool, objects: list[int]) -> None:
        c, scene = self.counts, self.scene
        if static and scene.static.index_count:
            c["static_draws"] += 1
            c["static_triangles"] += scene.static.index_count // 3
        drawn = [scene.dynamic[i] for i in objects]
        c["dynamic_draws"] += len(drawn)
        c["dynamic_triangles"] += sum(b.index_count // 3 for b in drawn)


def _objects(only: int | Sequence[int] | None, count: int) -> list[int]:
    """The dynamic objects a draw asks for: ``only`` (one or several), else all ``count`` of them."""
    if only is None:
        return list(range(count))
    return [int(only)] if isinstance(only, (int, np.integer)) else [int(i) for i in only]


def region_crop(viewport: tuple[int, int, int, int], region: tuple[int, int, int, int]) -> np.ndarray:
    """Clip -> clip matrix that maps ``region`` (texels of ``viewport``, grown by a texel each side) onto the
    whole clip square: ClipVolume of it @ view_proj keeps what can reach the region (conservative: a chunk's
    fragments lie inside its box's image)."""
    vx, vy, vw, vh = viewport
    x, y, w, h = region
    crop = np.eye(4)
    for axis, (v0, size, r0, extent) in enumerate(((vx, vw, x, w), (vy, vh, y, h))):
        lo = 2.0 * (r0 - 1 - v0) / size - 1.0  # NDC of the grown region's edges
        hi = 2.0 * (r0 + extent + 1 - v0) / size - 1.0
        crop[axis, axis] = 2.0 / (hi - lo)
        crop[axis, 3] = -(hi + lo) / (hi - lo)
    return crop
