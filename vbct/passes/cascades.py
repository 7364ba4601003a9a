"""The camera view's sun shadow: view-fitted, texel-snapped cascades (CSM) in one depth atlas.

Reads ``scene_motion``; writes ``sun_cascades`` (read by the direct-lighting pass). The view frustum, up to
the camera's far plane or the farthest scene corner, is cut by the practical split scheme (vbct/shadow_fit.py)
into ``shadow_cascades`` slices; each slice's map is a square around its bounding sphere, so its extent does
not change as the camera turns, and its centre is snapped to whole texels in a light frame that depends on the
sun alone, so a moving camera moves the texel grid by whole texels and edges do not shimmer. Which fits a
frame keeps is ``shadow_mode``'s (vbct/cascade_keeper.py: ``exact`` refits every view, ``cached`` keeps a fit
with a margin while the view stays inside it). The atlas has a static layer (vbct/shadow_cache.py): a
cascade's static geometry is redrawn only when its fit or the sun changed; when only objects moved, the
changed rectangles are copied from it and the dynamic objects drawn over them; a still frame draws nothing.

One atlas (tiles side by side, two per row) rather than one texture per cascade: one sampler, whichever
cascade a pixel picks (on llvmpipe every bound sampler a shader may switch between gets fetched).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import moderngl
import numpy as np

from vbct.cascade_keeper import CascadeKeeper
from vbct.gpu_scene import set_uniforms
from vbct.passes.base import Frame, PassContext, RenderPass
from vbct.passes.shadow_draw import DepthDrawer
from vbct.shadow_cache import CachedDepth, DepthTile, MoverBoxes, texel_shift
from vbct.shadow_fit import CLIP_TO_TEXTURE, SunFit, cascade_spheres, cascade_splits, shadow_distance
from vbct.transforms import normalize, relative_to
from vbct.units import Units

MAX_CASCADES = 4  # shaders/common/sun_cascades.glsl
NORMAL_OFFSET_TEXELS = 1.5  # the lookup moves this many texels of its cascade along the normal


def atlas_layout(count: int) -> tuple[int, int]:
    """Columns and rows of the cascade atlas: two per row."""
    cols = min(count, 2)
    return cols, -(-count // cols)


@dataclass
class SunCascades:
    """This frame's cascades: the atlas, each cascade's fit and its atlas tile."""

    atlas: moderngl.Texture | None
    fits: list[SunFit]
    tiles: list[tuple[float, float, float, float]]  # (u0, v0, u1, v1) in atlas coordinates
    splits: list[float]
    normal_offset_texels: float = NORMAL_OFFSET_TEXELS

    def tile_matrix(self, i: int) -> np.ndarray:
        """World -> atlas coordinates of cascade i (float64)."""
        u0, v0, u1, v1 = self.tiles[i]
        to_tile = np.diag([u1 - u0, v1 - v0, 1.0, 1.0])
        to_tile[0, 3], to_tile[1, 3] = u0, v0
        return to_tile @ CLIP_TO_TEXTURE @ self.fits[i].view_proj

    def bind(self, program: Any, units: Units, origin: np.ndarray | None = None) -> None:
        """The uniforms of shaders/common/sun_cascades.glsl, relative to ``origin`` (the eye)."""
        o = np.zeros(3) if origin is None else np.asarray(origin, dtype=np.float64)
        unit = units.texture()
        n = len(self.fits)
        mats = np.tile(np.eye(4, dtype="f4"), (MAX_CASCADES, 1, 1))
        tiles, texels = np.zeros((MAX_CASCADES, 4), "f4"), np.zeros(MAX_CASCADES, "f4")
        for i in range(n):
            mats[i] = relative_to(self.tile_matrix(i), o)
            tiles[i], texels[i] = self.tiles[i], self.fits[i].texel_world
        if self.atlas is not None:
            self.atlas.use(unit)
        set_uniforms(program, u_cascade_atlas=unit, u_cascade_count=n, u_sun_normal_offset=self.normal_offset_texels)
        if "u_cascade_matrix" in program:
            program["u_cascade_matrix"].write(np.ascontiguousarray(mats.transpose(0, 2, 1)).tobytes())  # type: ignore[index]
            program["u_cascade_tile"].write(tiles.tobytes())  # type: ignore[index]
            program["u_cascade_texel_world"].write(texels.tobytes())  # type: ignore[index]


class CascadePass(RenderPass):
    name = "cascades"
    reads = ("scene_motion",)
    writes = ("sun_cascades",)

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx.gpu, ctx.scene)
        s = ctx.settings
        self.count, self.size = int(s.shadow_cascades), int(s.shadow_size)
        self.aspect = s.width / s.height
        self.lo, self.hi = ctx.scene.scene.bounds()
        self.cols, self.rows = atlas_layout(self.count)
        self.cache: CachedDepth | None = None
        if ctx.scene.scene.sun is not None:
            self.cache = CachedDepth(ctx.gpu.memory, "shadow", "sun_cascades",
                                     (self.cols * self.size, self.rows * self.size))
            self.cache.texture.compare_func = "<="  # sampler2DShadow: hardware 2x2 PCF under the 3x3 taps
            self.cache.texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.drawer = DepthDrawer(ctx.gpu, ctx.scene)
        self.movers = MoverBoxes(ctx.scene)
        self.keeper = CascadeKeeper(s.shadow_mode, self.count, self.size, self.lo, self.hi)
        self.tiles = [(c / self.cols, r / self.rows, (c + 1) / self.cols, (r + 1) / self.rows)
                      for i in range(self.count) for c, r in [(i % self.cols, i // self.cols)]]
        self.origins: list[np.ndarray] = [np.zeros(3)] * self.count  # what each tile's static layer was drawn from
        self.fits: list[SunFit] = []
        self.splits: list[float] = []
        self.redrawn: list[int] = []

    @property
    def atlas(self) -> moderngl.Texture | None:
        """The atlas the lookups sample (the working layer: static geometry and the dynamic objects)."""
        return None if self.cache is None else self.cache.texture

    def spheres(self, frame: Frame) -> list[tuple[np.ndarray, float]]:
        cam = frame.camera
        far = shadow_distance(frame.eye, cam.near, cam.far, self.lo, self.hi)
        self.splits = cascade_splits(cam.near, far, self.count)
        forward = normalize(np.asarray(cam.target, np.float64) - frame.eye)
        return cascade_spheres(frame.eye, forward, cam.fov_y_deg, self.aspect, self.splits, self.size)

    def execute(self, frame: Frame) -> bool:
        motion = frame.read("scene_motion")
        if self.cache is None:
            frame.write("sun_cascades", SunCascades(None, [], [], []))
            return False
        sun = np.asarray(self.scene.scene.sun.direction, np.float64)  # type: ignore[union-attr]
        old = self.fits
        # A camera cut refits and redraws every cascade, as the first frame does: the stagger would leave the
        # near cascades on the old pose for a few frames (their pixels falling through to coarser ones), and
        # the cut frame is then a fresh renderer's first frame (vbct.camera_cut).
        refit_all = motion.lights_changed or frame.cut
        self.fits, stale = self.keeper.choose(sun, self.spheres(frame), refit_all)
        # A refit that moved its map by whole texels keeps the overlap of its static layer (and its origin).
        scroll = self.keeper.mode == "cached" and bool(old) and not refit_all  # exact: true redraws
        shifts = [texel_shift(a.view_proj, b.view_proj, self.size) if s and scroll else None
                  for a, b, s in zip(old or self.fits, self.fits, stale, strict=True)]
        self.redrawn = [i for i, x in enumerate(stale) if x]  # cascades whose static layer this frame redraws
        frame.write("sun_cascades", SunCascades(self.atlas, self.fits, self.tiles, self.splits, NORMAL_OFFSET_TEXELS))
        if not any(stale) and not motion.moved:
            return False  # no fit, light or caster changed: the atlas is current
        before = dict(self.drawer.counts)
        for i in range(self.count):
            if stale[i] and shifts[i] is None:
                self.origins[i] = np.array(frame.eye, np.float64)
        tiles = [DepthTile(f.view_proj, self.origins[i], (i % self.cols * self.size, i // self.cols * self.size,
                                                            self.size, self.size)) for i, f in enumerate(self.fits)]
        self.drawer.begin()
        try:
            self.cache.update(self.drawer, tiles, stale, self.movers.at(frame.time), frame.time, shifts)
        finally:
            self.drawer.end()
        frame.stats["sun_cascades"] = {"splits": [round(x, 6) for x in self.splits],
                                       "texel_world": [f.texel_world for f in self.fits],
                                       "redrawn": self.redrawn,
                                       "scrolled": [i for i, x in enumerate(shifts) if x is not None],
                                       **{k: v - before[k] for k, v in self.drawer.counts.items()}}
        return True
