"""What a moved object's shadow touches: shadow volumes of its old and new boxes, published by the ShadowPass
as ``shadow_invalidation`` for whatever caches shadowed light (voxel radiance: the interactive issue).

A sun volume is the box's light-space bounding box extruded away from the sun (a prism along the light; a
superset of the exact shadow of the box, exact for a box aligned with the light frame); a point-light volume
is the set of points whose segment to the light crosses the box (exact for the box). Both come with a
world-space bounding box clipped to the scene, for cheap overlap tests before the exact ``contains``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vbct.shadow_fit import sun_rotation
from vbct.structures.lattice import box_corners

Box = tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True)
class SunVolume:
    rotation: np.ndarray  # world -> light (z towards the sun)
    lo: np.ndarray  # light-space (x, y, z) min of the caster box
    hi: np.ndarray

    def contains(self, points: np.ndarray) -> np.ndarray:
        q = np.asarray(points, np.float64) @ self.rotation[:3, :3].T
        inside = np.all((q[:, :2] >= self.lo[:2]) & (q[:, :2] <= self.hi[:2]), axis=1)
        return inside & (q[:, 2] <= self.hi[2])  # at or behind the box's sunward face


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
class ShadowInvalidation:
    """This frame's invalidated region: everything (``everything``: first frame, a light changed) or the moved
    objects' old and new boxes and their shadow volumes (empty when nothing moved)."""

    everything: bool
    boxes: tuple[Box, ...] = ()  # moved objects' old and new boxes (world)
    volumes: tuple[SunVolume | PointVolume, ...] = ()
    bounds: tuple[Box, ...] = field(default=())  # world AABB of each volume, clipped to the scene

    def __bool__(self) -> bool:
        return self.everything or bool(self.boxes)

    def contains(self, points: np.ndarray) -> np.ndarray:
        p = np.atleast_2d(np.asarray(points, np.float64))
        if self.everything:
            return np.ones(len(p), bool)
        hit = np.zeros(len(p), bool)
        for lo, hi in self.boxes:
            hit |= np.all((p >= lo) & (p <= hi), axis=1)
        for v in self.volumes:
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
