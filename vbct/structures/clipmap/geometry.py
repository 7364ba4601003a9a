"""Clipmap level geometry: level k's voxel is ``voxel0 * 2^k``; voxel0 = finest extent / N, finest extent =
coarsest extent / 2^(L-1), where the coarsest level holds the whole scene from the camera and its scripted
path (``default_coarsest_extent``); ClipmapSettings.extent overrides the finest extent. Voxels are indexed on
one global grid per level anchored at ClipmapSettings.anchor (default half a finest voxel off the origin);
level k's window is the global voxels [o_k, o_k + N) with o_k = 2 * floor(eye / (2 * voxel_k)) - N / 2, i.e.
snapped to two of its own voxels, so o_k is even, level k-1's window is aligned to level k's voxels, and a
still camera never moves a level.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from vbct.errors import VbctError
from vbct.passes.voxelize import InjectFrame, Lattice, snap_index
from vbct.structures.lattice import Box, box_corners


def default_coarsest_extent(scene: Any) -> float:
    """The coarsest level must hold the whole scene from wherever the camera is: twice the largest max-axis
    distance from the camera (and its scripted path) to a corner of the bounds, plus 10% for the snap
    offset and the blend band -- and at least the scene diagonal (a camera inside a small scene)."""
    lo, hi = scene.bounds()
    corners = box_corners(lo, hi)
    eyes = [scene.camera.eye, *([k.eye for k in scene.camera_path.keys] if scene.camera_path else [])]
    reach = max(float(np.abs(corners - np.asarray(e, dtype=np.float64)).max()) for e in eyes)
    return max(float(np.linalg.norm(hi - lo)) or 1.0, 2.2 * reach)


class LevelGeometry:
    """Where each level's window lies: its voxel size, its origin on its global grid, its lattice."""

    def __init__(self, scene: Any, n: int, levels: int, extent: float | None,
                 anchor: tuple[float, float, float] | None) -> None:
        self.n, self.levels = n, levels
        extent0 = float(extent if extent is not None else default_coarsest_extent(scene) / 2 ** (levels - 1))
        if not (extent0 > 0 and math.isfinite(extent0)):
            raise VbctError(f"clipmap_extent {extent0}: the finest level's extent must be a positive number")
        self.voxel0 = extent0 / n
        # Default anchor half a finest voxel off the world origin: axis-aligned planes at round coordinates
        # (a floor at y = 0) then never lie on a voxel face of any level, where a face position computed at
        # another level origin may round to the other side (a whole layer of voxels flipping on a move).
        self.anchor = np.asarray(anchor if anchor is not None else (0.5 * self.voxel0,) * 3, dtype=np.float64)
        self.origins: list[np.ndarray | None] = [None] * levels  # o_k, global voxel index of lattice voxel 0
        # Injection's fixed reference voxel per level (InjectFrame): the global voxel at the scene's centre.
        lo, hi = scene.bounds()
        centre = (np.asarray(lo, np.float64) + np.asarray(hi, np.float64)) / 2
        self.references = [np.floor((centre - self.anchor) / self.level_voxel(k)).astype(np.int64)
                           for k in range(levels)]

    def level_voxel(self, k: int) -> float:
        return self.voxel0 * 2.0 ** k

    def origin_index(self, eye: np.ndarray, k: int) -> np.ndarray:
        return snap_index(eye, self.anchor, self.level_voxel(k), multiple=2) - np.int64(self.n // 2)

    def move_to(self, eye: np.ndarray) -> list[np.ndarray | None]:
        """Snap every level's window to ``eye``; returns the previous origins."""
        old = list(self.origins)
        self.origins = [self.origin_index(eye, k) for k in range(self.levels)]
        return old

    def lattice(self, k: int, origin: np.ndarray | None = None) -> Lattice:
        o = self.origins[k] if origin is None else origin
        assert o is not None
        return Lattice.on_grid(self.anchor, self.level_voxel(k), o, (self.n,) * 3, storage_dims=(self.n,) * 3)

    def inject_frame(self, k: int) -> InjectFrame:
        """Level k's voxels as voxels of a lattice fixed at its reference voxel: injection then computes a
        voxel's position from its global index alone (an incremental update injects what a rebuild does)."""
        o = self.origins[k]
        assert o is not None
        ref = self.references[k]
        shift = o - ref
        if np.any(np.abs(shift) >= 2 ** 30):
            raise VbctError(f"clipmap level {k}: the window is {int(np.abs(shift).max())} voxels from the scene")
        return InjectFrame(self.anchor + ref.astype(np.float64) * self.level_voxel(k),
                           tuple(int(x) for x in shift))  # type: ignore[arg-type]

    def inner_box(self, k: int) -> Box | None:
        """Level k's voxels that level k-1 also covers, in level k's lattice voxels."""
        if k == 0:
            return None
        fine, own = self.origins[k - 1], self.origins[k]
        assert fine is not None and own is not None
        lo = fine // 2 - own
        return (tuple(int(x) for x in lo), tuple(int(x) + self.n // 2 for x in lo))  # type: ignore[return-value]

    def world_bounds(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        lat = self.lattice(k)
        return lat.origin, lat.origin + lat.voxel_size * self.n
