"""Static/dynamic split of a depth map (the sun's cascade atlas, each injection map): a static layer holding the
static geometry alone, redrawn only when a tile's fit or the light changes, and the working layer the shaders
sample: the static layer copied over, then the dynamic objects drawn on top.

The copy is ``glCopyImageSubData`` (GL 4.3; moderngl has no call for it): on llvmpipe a 4096^2 depth copy takes
~9 ms, a 512^2 rectangle ~0.1 ms, where a full-screen depth pass writing ``gl_FragDepth`` takes 125 ms and a
pixel-buffer round trip 98 ms (measured, /proc/loadavg ~2). ``moderngl.Context.copy_framebuffer`` copies no
depth. Only what differs is copied: the tiles whose static layer was just redrawn and the rectangles the
dynamic objects covered when last drawn (their boxes projected into the tile, a texel of margin), so a frame in
which only objects moved copies a few small rectangles and draws the objects alone.

Exactness: the working layer then holds what clearing it and drawing static then dynamic geometry would
(the same draws, in the same order, into the same depth values), bit for bit: tests/test_shadow_cache.py.

Scrolling: a refitted tile whose new map is the old one moved by whole texels of the same grid (``texel_shift``:
the cached cascades keep their texel size across refits) keeps the overlap of its static layer, moved through
the working layer (a copy may not overlap itself), and draws the static geometry only into the exposed strips
(scissored): on Sponza's camera path at 60 frames a refit then costs 0.4-0.5x a full tile redraw. The result
equals a fresh draw up to float32 rounding (the copied texels were drawn with a matrix a whole-texel translation
apart): a few depth ulps, and rarely a texel on a triangle's edge.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import moderngl
import numpy as np

from vbct.gl_raw import GL_TEXTURE_2D, copy_image
from vbct.structures.lattice import box_corners, object_world_bounds, parts_bounds

Rect = tuple[int, int, int, int]  # x, y, width, height in texels
Box = tuple[np.ndarray, np.ndarray]


def copy_depth(src: moderngl.Texture, dst: moderngl.Texture, rect: Rect, to: tuple[int, int] | None = None) -> None:
    """Copy the texels ``rect`` of ``src`` into ``dst`` (same format) at ``to`` (default: the same place), on
    the GPU."""
    x, y, w, h = rect
    tx, ty = (x, y) if to is None else to
    copy_image(src, dst, GL_TEXTURE_2D, (x, y, 0), (tx, ty, 0), (w, h, 1))


def footprint(view_proj: np.ndarray, boxes: Sequence[Box], viewport: Rect) -> Rect | None:
    """The texels of ``viewport`` that geometry inside ``boxes`` (world) can cover under ``view_proj``
    (world -> clip), with a texel of margin; None when it covers none. A box reaching behind a perspective
    projection's eye covers the whole viewport (its corners do not bound its image)."""
    vx, vy, vw, vh = viewport
    live = [(lo, hi) for lo, hi in boxes if np.all(np.asarray(lo) <= np.asarray(hi))]
    if not live:
        return None
    corners = np.concatenate([box_corners(lo, hi) for lo, hi in live])
    clip = np.c_[corners, np.ones(len(corners))] @ np.asarray(view_proj, np.float64).T
    if np.any(clip[:, 3] <= 0.0):
        return viewport
    xy = clip[:, :2] / clip[:, 3:4]
    x0 = max(vx, math.floor(vx + (xy[:, 0].min() * 0.5 + 0.5) * vw) - 1)
    x1 = min(vx + vw, math.ceil(vx + (xy[:, 0].max() * 0.5 + 0.5) * vw) + 1)
    y0 = max(vy, math.floor(vy + (xy[:, 1].min() * 0.5 + 0.5) * vh) - 1)
    y1 = min(vy + vh, math.ceil(vy + (xy[:, 1].max() * 0.5 + 0.5) * vh) + 1)
    return (x0, y0, x1 - x0, y1 - y0) if x1 > x0 and y1 > y0 else None


def texel_shift(old: np.ndarray, new: np.ndarray, size: int) -> tuple[int, int] | None:
    """Whole texels (dx, dy) by which the orthographic map ``new`` (world -> clip) is ``old`` moved across its
    own grid (same rotation, scale and depth range: new texel u holds what old texel u + (dx, dy) held), or
    None if it is not such a move."""
    old, new = np.asarray(old, np.float64), np.asarray(new, np.float64)
    # The scale is 2 / ((cx + h) - (cx - h)): equal up to the rounding of that difference, not bit for bit.
    if not (np.allclose(old[:2, :3], new[:2, :3], rtol=1e-12, atol=0.0) and np.array_equal(old[2:], new[2:])):
        return None
    d = (old[:2, 3] - new[:2, 3]) * (size / 2.0)
    r = np.round(d)
    if np.any(np.abs(d - r) > 1e-3):
        return None
    return int(r[0]), int(r[1])


class MoverBoxes:
    """World boxes of the scene's dynamic objects at a time (their parts' bounds scanned once)."""

    def __init__(self, scene: Any) -> None:
        self.objects = list(scene.scene.dynamic_objects)
        self.local = [parts_bounds(o.parts) for o in self.objects]

    def at(self, time: float) -> list[Box]:
        return [object_world_bounds(o, time, b) for o, b in zip(self.objects, self.local, strict=True)]


@dataclass(frozen=True)
class DepthTile:
    """One map of a depth texture: its world -> clip matrix, the origin it is drawn relative to, its texels."""

    view_proj: np.ndarray
    origin: np.ndarray
    viewport: Rect


class CachedDepth:
    """The static and the working layer of one depth texture (GpuMemory group ``group``: released with the
    owner's namespace). ``texture`` / ``fbo`` are the working layer, the one to sample."""

    def __init__(self, memory: Any, group: str, name: str, size: tuple[int, int]) -> None:
        self.size = (int(size[0]), int(size[1]))
        self.static = memory.depth_texture(group, f"{name}_static", self.size)
        self.static_fbo = memory.framebuffer(group, depth=self.static)
        self.texture = memory.depth_texture(group, name, self.size)
        self.fbo = memory.framebuffer(group, depth=self.texture)
        self.static_fbo.clear(depth=1.0)  # texels no tile covers read as unshadowed, as a cleared map's do
        self.fbo.clear(depth=1.0)
        self._dirty: list[Rect] = []  # working texels that differ from the static layer (or are stale)
        self.copied_texels = 0  # cumulative, for the counters

    def update(self, drawer: Any, tiles: Sequence[DepthTile], stale: Sequence[bool], boxes: Sequence[Box],
               time: float, shifts: Sequence[tuple[int, int] | None] | None = None,
               moving: Sequence[bool] | None = None) -> bool:
        """Redraw the static layer of the ``stale`` tiles (a tile whose new map is its old one moved by whole
        texels, ``shifts``, keeps the overlap and draws the exposed strips only); then restore the working
        layer from the static one where it differs and draw the dynamic objects (``boxes``: their world boxes
        at ``time``) over it. The caller calls only when a tile is stale or a mover moved. ``moving``: the tiles
        whose dynamic objects are redrawn (default all; the others keep theirs, as last drawn). Returns whether
        anything was drawn."""
        drew = False
        for k, (tile, redraw) in enumerate(zip(tiles, stale, strict=True)):
            if redraw:
                shift = shifts[k] if shifts is not None else None
                strips = self._scroll(tile.viewport, shift) if shift is not None else self._cleared([tile.viewport])
                for strip in strips:  # the texels no copy can fill: all of the tile unless it scrolled
                    self.static_fbo.scissor = strip
                    drawer.draw(self.static_fbo, tile.view_proj, tile.origin, time, viewport=tile.viewport,
                                clear=False, dynamic=False, region=None if strip == tile.viewport else strip)
                    self.static_fbo.scissor = None
                self._dirty.append(tile.viewport)
                drew = True
        redo = self._restore(tiles, None if moving is None else [m or st for m, st in zip(moving, stale, strict=True)])
        for tile in redo:  # each object only where it can cover texels (vertex work is the cost), in one call
            rects = [footprint(tile.view_proj, [box], tile.viewport) for box in boxes]
            seen = [i for i, rect in enumerate(rects) if rect is not None]
            if seen:
                drawer.draw(self.fbo, tile.view_proj, tile.origin, time, viewport=tile.viewport, clear=False,
                            static=False, only_dynamic=seen)
                self._dirty.extend(rect for rect in rects if rect is not None)
                drew = True
        return drew

    def _restore(self, tiles: Sequence[DepthTile], moving: Sequence[bool] | None) -> list[DepthTile]:
        """Copy the static layer over the dirty rectangles of the ``moving`` tiles (all when None, or when a
        rectangle lies in no single tile) and return those tiles; the other tiles' rectangles stay dirty."""
        owner = _owners(self._dirty, [t.viewport for t in tiles])
        if moving is None or -1 in owner:
            moving = [True] * len(tiles)
        keep, per_tile = [], {}
        for rect, k in zip(self._dirty, owner, strict=True):
            if k == -1:
                self._copy(self.static, self.texture, rect, rect[:2])
            elif moving[k]:
                per_tile.setdefault(k, []).append(rect)
            else:
                keep.append(rect)
        # One copy per tile, of its rectangles' bounding box (inside the tile): every mover seen in a restored
        # tile is drawn again over it (update), so the tile ends the same, with one copy instead of one a
        # rectangle (llvmpipe waits for the queued draws at each copy).
        for rects in per_tile.values():
            x0, y0 = min(r[0] for r in rects), min(r[1] for r in rects)
            x1, y1 = max(r[0] + r[2] for r in rects), max(r[1] + r[3] for r in rects)
            self._copy(self.static, self.texture, (x0, y0, x1 - x0, y1 - y0), (x0, y0))
        self._dirty = keep
        return [t for t, m in zip(tiles, moving, strict=True) if m]

    def _scroll(self, tile: Rect, shift: tuple[int, int]) -> list[Rect]:
        """Move the static tile's content by ``shift`` (through the same place of the working layer: no copy
        may overlap itself), clear what is left and return those strips; the whole tile if nothing overlaps."""
        (x, y, w, h), (dx, dy) = tile, shift
        ow, oh = w - abs(dx), h - abs(dy)
        if ow <= 0 or oh <= 0:
            return self._cleared([tile])
        ux, uy = x + max(0, -dx), y + max(0, -dy)  # the overlap in the new map
        self._copy(self.static, self.texture, (ux + dx, uy + dy, ow, oh), (ux, uy))
        self._copy(self.texture, self.static, (ux, uy, ow, oh), (ux, uy))
        strips = [r for r in ((x + ow if dx > 0 else x, y, abs(dx), h),  # exposed columns, full height
                              (ux, y + oh if dy > 0 else y, ow, abs(dy)))  # exposed rows above the overlap
                  if r[2] > 0 and r[3] > 0]
        return self._cleared(strips)

    def _cleared(self, rects: list[Rect]) -> list[Rect]:
        for r in rects:
            self.static_fbo.clear(depth=1.0, viewport=r)
        return rects

    def _copy(self, src: moderngl.Texture, dst: moderngl.Texture, rect: Rect, to: tuple[int, int]) -> None:
        copy_depth(src, dst, rect, to)
        self.copied_texels += rect[2] * rect[3]

    def invalidate(self) -> None:
        """The whole working layer must come from the static one again (it was cleared or drawn over)."""
        self._dirty = [(0, 0, *self.size)]


def _owners(rects: Sequence[Rect], tiles: Sequence[Rect]) -> list[int]:
    """Per rectangle, the first tile that holds it whole (-1: none): all pairs at once (a frame's dirty
    rectangles times a sky atlas's 24 tiles were ~20k Python tests a frame)."""
    if not rects or not tiles:
        return [-1] * len(rects)
    r, t = np.asarray(rects, np.int64)[:, None, :], np.asarray(tiles, np.int64)[None, :, :]
    inside = (t[..., 0] <= r[..., 0]) & (t[..., 1] <= r[..., 1]) & (r[..., 0] + r[..., 2] <= t[..., 0] + t[..., 2]) \
        & (r[..., 1] + r[..., 3] <= t[..., 1] + t[..., 3])
    return np.where(inside.any(axis=1), inside.argmax(axis=1), -1).tolist()
