"""What a moved object's shadow touches: shadow volumes of its old and new boxes, published by the ShadowPass
as ``shadow_invalidation`` for whatever caches shadowed light (voxel radiance: the interactive issue).

A sun volume is the box's light-space bounding box extruded away from the sun (a prism along the light; a
superset of the exact shadow of the box, exact for a box aligned with the light frame); a point-light volume
is the set of points whose segment to the light crosses the box (exact for the box). Both come with a
world-space bounding box clipped to the scene, for cheap overlap tests before the exact ``contains``.

A volume can also be deferred (``Deferred``: the movers' sky volumes under ``sky_update K``,
vbct/passes/sky_defer.py): this frame only its voxels in one slab of K along a scene axis, counted in the
voxels of whichever lattice asks (``ShadowInvalidation.on``), so every structure gets the same slab of its own
lattice from the one invalidation object.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from vbct.shadow_fit import sun_rotation
from vbct.structures.lattice import box_corners

Box = tuple[np.ndarray, np.ndarray]
# A voxel's slab counts its global row floor(origin / voxel + SLAB_PHASE) + i: a moving lattice (a clipmap level,
# origin = anchor + index x voxel) then puts a world voxel in the same slab wherever its window lies. The phase
# keeps the floor away from the fractions a default anchor gives (0.5 voxel0: 1/2, 1/4, ... of a level's voxel),
# where float rounding of origin / voxel could flip a whole row between two frames.
SLAB_PHASE = 0.318
# contains_grid's rounding bound, relative to the magnitude of the terms summed: float64 sums of three products
# err by a few 2^-53; 1e-9 leaves a million-fold margin and still sends almost no point to the exact test.
GRID_MARGIN = 1e-9


class Lattice(Protocol):  # vbct.passes.voxelize.Lattice (not imported: the passes import this module)
    origin: np.ndarray
    voxel_size: float
    dims: tuple[int, int, int]


@dataclass(frozen=True)
class SunVolume:
    rotation: np.ndarray  # world -> light (z towards the sun)
    lo: np.ndarray  # light-space (x, y, z) min of the caster box
    hi: np.ndarray

    def contains(self, points: np.ndarray) -> np.ndarray:
        q = np.asarray(points, np.float64) @ self.rotation[:3, :3].T
        x, y = q[:, 0], q[:, 1]  # per axis: the same comparisons as np.all over (x, y), without its reduction
        inside = (x >= self.lo[0]) & (x <= self.hi[0]) & (y >= self.lo[1]) & (y <= self.hi[1])
        return inside & (q[:, 2] <= self.hi[2])  # at or behind the box's sunward face

    def contains_grid(self, axes: list[np.ndarray]) -> np.ndarray:
        """``contains`` over the grid of points (axes[0][i], axes[1][j], axes[2][k]) as an [i, j, k] array, the
        same answer for every point, without a (points x 3) product: a light-space coordinate is a per-(i, j)
        sum plus a term monotonic in k, so along each k row the prism (convex) is one interval of k, found by
        bisection. Where a coordinate is within its rounding of a bound (GRID_MARGIN of the terms' magnitude),
        the point goes through ``contains`` itself."""
        rot = self.rotation[:3, :3]
        ax = [np.asarray(a, np.float64) for a in axes]
        nk = len(ax[2])
        sure = [np.zeros((len(ax[0]), len(ax[1])), np.int64), np.full((len(ax[0]), len(ax[1])), nk, np.int64)]
        maybe = [sure[0].copy(), sure[1].copy()]
        for c, lower in ((0, self.lo[0]), (1, self.lo[1]), (2, -np.inf)):
            plane = ax[0][:, None] * rot[c, 0] + ax[1][None, :] * rot[c, 1]
            along = ax[2] * rot[c, 2]
            m = GRID_MARGIN * (np.abs(plane).max(initial=0.0) + np.abs(along).max(initial=0.0))
            lo_t, hi_t = lower - plane, self.hi[c] - plane  # the bounds on ``along``
            for out, grow in ((sure, -m), (maybe, m)):
                a, b = _monotonic_range(along, lo_t - grow, hi_t + grow)
                np.maximum(out[0], a, out=out[0])
                np.minimum(out[1], b, out=out[1])
        k = np.arange(nk)[None, None, :]
        inside = (k >= sure[0][..., None]) & (k < sure[1][..., None])
        unsure = (k >= maybe[0][..., None]) & (k < maybe[1][..., None]) & ~inside
        idx = np.nonzero(unsure)
        if len(idx[0]):
            points = np.stack([ax[a][idx[a]] for a in range(3)], axis=1)
            inside[idx] = self.contains(points)
        return inside


def _monotonic_range(values: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per element of ``lower`` / ``upper`` (same shape), the index range [a, b) of the monotonic 1-D ``values``
    strictly between them (b <= a: none)."""
    n = len(values)
    if n < 2 or values[-1] == values[0]:  # constant: all or none
        v = values[0] if n else 0.0
        hit = (lower < v) & (v < upper)
        return np.zeros(lower.shape, np.int64), np.where(hit, n, 0)
    if values[-1] > values[0]:
        return np.searchsorted(values, lower, "right"), np.searchsorted(values, upper, "left")
    rev = values[::-1]
    a, b = np.searchsorted(rev, lower, "right"), np.searchsorted(rev, upper, "left")
    return n - b, n - a


@dataclass(frozen=True)
class PointVolume:
    light: np.ndarray  # world position
    lo: np.ndarray  # caster box (world)
    hi: np.ndarray

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Whether the segment light -> p meets the box (slab test with t in [0, 1])."""
        p = np.asarray(points, np.float64)
        d = p - self.light
        with np.errstate(divide="ignore", invalid="ignore"):
            t0, t1 = (self.lo - self.light) / d, (self.hi - self.light) / d
        near = np.where(np.isnan(t0), -np.inf, np.minimum(t0, t1))
        far = np.where(np.isnan(t1), np.inf, np.maximum(t0, t1))
        # a zero direction component: inside the slab or not at all
        flat = d == 0
        outside = flat & ((self.light < self.lo) | (self.light > self.hi))
        near = np.where(flat, -np.inf, near)
        far = np.where(flat, np.inf, far)
        tn, tf = near.max(axis=1), far.min(axis=1)
        return (tn <= tf) & (tf >= 0.0) & (tn <= 1.0) & ~outside.any(axis=1)


@dataclass(frozen=True)
class Deferred:
    """A volume (with its world bounds) whose voxels this frame are those in slab ``part`` of ``parts``."""

    volume: Any  # anything with contains(points) -> bool array
    bounds: Box
    axis: int  # the world axis the slabs cut
    part: int
    parts: int


@dataclass(frozen=True)
class InSlab:
    """``volume`` restricted to the voxel centres of slab ``part``: rows g of ``thickness`` voxels (global rows,
    see SLAB_PHASE), slab (g // thickness) mod ``parts``. Tested first, so the volume sees only that slab."""

    volume: Any
    axis: int
    voxel: float
    thickness: int
    parts: int
    part: int

    def contains(self, points: np.ndarray) -> np.ndarray:
        p = np.atleast_2d(np.asarray(points, np.float64))
        g = np.floor(p[:, self.axis] / self.voxel + (SLAB_PHASE - 0.5)).astype(np.int64)  # a centre: row + 1/2
        i = np.nonzero((g // self.thickness) % self.parts == self.part)[0]
        out = np.zeros(len(p), bool)
        if len(i):
            out[i] = self.volume.contains(p[i])
        return out


def slab_pieces(d: Deferred, lattice: Lattice) -> tuple[InSlab, list[Box]]:
    """``d`` on ``lattice``: its slab test and its bounds cut to the slab's rows of the lattice (at most two runs:
    a slab is ceil(dims / parts) rows, so a window of dims rows meets it at most twice)."""
    a, v = d.axis, float(lattice.voxel_size)
    n = int(lattice.dims[a])
    thickness = -(-n // d.parts)
    g0 = int(np.floor(float(lattice.origin[a]) / v + SLAB_PHASE))
    rows = ((g0 + np.arange(n)) // thickness) % d.parts == d.part
    edges = np.flatnonzero(np.diff(np.concatenate([[0], rows.astype(np.int8), [0]])))
    pieces = []
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        lo, hi = np.array(d.bounds[0], np.float64), np.array(d.bounds[1], np.float64)
        lo[a] = max(lo[a], float(lattice.origin[a]) + start * v)
        hi[a] = min(hi[a], float(lattice.origin[a]) + stop * v)
        if lo[a] <= hi[a]:
            pieces.append((lo, hi))
    return InSlab(d.volume, a, v, thickness, d.parts, d.part), pieces


@dataclass(frozen=True)
class ShadowInvalidation:
    """This frame's invalidated region: everything (``everything``: first frame, a light changed) or the moved
    objects' old and new boxes and their shadow volumes (empty when nothing moved)."""

    everything: bool
    boxes: tuple[Box, ...] = ()  # moved objects' old and new boxes (world)
    volumes: tuple[Any, ...] = ()  # SunVolume, PointVolume, the sky's SkyVolumes, InSlab: contains(points)
    bounds: tuple[Box, ...] = field(default=())  # world AABB of each volume, clipped to the scene
    deferred: tuple[Deferred, ...] = ()  # volumes due this frame in one slab only (``on`` resolves them)

    def __bool__(self) -> bool:
        return self.everything or bool(self.boxes) or bool(self.volumes) or bool(self.deferred)

    def on(self, lattice: Lattice) -> ShadowInvalidation:
        """This invalidation for ``lattice``'s voxels: each deferred volume becomes a volume of its slab's voxels
        of this lattice (bounds cut to the slab's rows), so a region built from it is exactly this frame's share."""
        if not self.deferred:
            return self
        volumes, bounds = list(self.volumes), list(self.bounds)
        for d in self.deferred:
            slab, pieces = slab_pieces(d, lattice)
            volumes += [slab] * len(pieces)
            bounds += pieces
        return dataclasses.replace(self, volumes=tuple(volumes), bounds=tuple(bounds), deferred=())

    def contains(self, points: np.ndarray) -> np.ndarray:
        p = np.atleast_2d(np.asarray(points, np.float64))
        if self.everything:
            return np.ones(len(p), bool)
        hit = np.zeros(len(p), bool)
        for lo, hi in self.boxes:
            hit |= np.all((p >= lo) & (p <= hi), axis=1)
        for v in (*self.volumes, *(d.volume for d in self.deferred)):  # deferred whole: lattice-free, a superset
            hit |= v.contains(p)
        return hit


def sun_volume(direction: np.ndarray, lo: np.ndarray, hi: np.ndarray, scene: Box) -> tuple[SunVolume, Box]:
    rot = sun_rotation(direction)
    q = box_corners(lo, hi) @ rot[:3, :3].T
    vol = SunVolume(rot, q.min(axis=0), q.max(axis=0))
    reach = float(np.linalg.norm(scene[1] - scene[0])) + float(np.linalg.norm(hi - lo))
    d = np.asarray(direction, np.float64) / np.linalg.norm(direction)
    pts = np.concatenate([box_corners(lo, hi), box_corners(lo, hi) - d * reach])
    return vol, _clip(pts, scene)


def point_volume(light: np.ndarray, lo: np.ndarray, hi: np.ndarray, scene: Box, angle: float = 0.0
                 ) -> tuple[PointVolume, Box]:
    """``angle``: the lookup footprint (radians) around a point's ray to the light: the box is grown by it at
    its farthest corner's distance, so a point whose PCF taps see the box is inside."""
    light = np.asarray(light, np.float64)
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    if angle > 0.0:
        grow = angle * float(np.linalg.norm(box_corners(lo, hi) - light, axis=1).max())
        lo, hi = lo - grow, hi + grow
    vol = PointVolume(light, lo, hi)
    if np.all((light >= lo) & (light <= hi)):
        return vol, (scene[0].copy(), scene[1].copy())  # a light inside the box shadows everything around it
    reach = float(np.linalg.norm(scene[1] - scene[0]))
    corners = box_corners(lo, hi)
    rays = corners - light
    far = corners + rays / np.maximum(np.linalg.norm(rays, axis=1, keepdims=True), 1e-300) * reach
    return vol, _clip(np.concatenate([corners, far]), scene)


def _clip(points: np.ndarray, scene: Box) -> Box:
    return np.maximum(points.min(axis=0), scene[0]), np.minimum(points.max(axis=0), scene[1])


def invalidation(boxes: list[Box], sun: np.ndarray | None, lights: list[np.ndarray], scene: Box,
                 point_angle: float = 0.0) -> ShadowInvalidation:
    """The volumes of each moved box under the sun (direction towards it) and every point light (``point_angle``:
    their shadow lookups' footprint, radians)."""
    vols, bounds = [], []
    for lo, hi in boxes:
        made = ([sun_volume(sun, lo, hi, scene)] if sun is not None else []) + \
            [point_volume(p, lo, hi, scene, point_angle) for p in lights]
        for v, b in made:
            vols.append(v)
            bounds.append(b)
    return ShadowInvalidation(False, tuple(boxes), tuple(vols), tuple(bounds))
