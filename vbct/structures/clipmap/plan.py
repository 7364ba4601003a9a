"""Clipmap update planning (NumPy only): which lattice boxes of each level a frame re-voxelizes, re-injects and
re-filters, and the frame resources that carry them from pass to pass.

``incremental``: the slabs a camera move exposes, and each moving dynamic object's old and new box
(everything in them is re-voxelized from scratch, so it is exact without subtraction; at a replay level,
vbct/structures/clipmap/movers.py, the object is replayed from records instead and the boxes are what resolve
and injection cover); ``full`` (and the
first frame): every level whole. Voxels that leave a level's inner region (level k-1 moved) hold
downsampled values and are re-injected. When objects move, injection and the inner-region downsample also
cover a per-voxel region of each level (``changed_region``: the objects' boxes and shadow volumes,
vbct/structures/region.py), carried beside the boxes as ``LevelBoxes.regions``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vbct.passes.voxelize import Lattice
from vbct.shadow_regions import ShadowInvalidation
from vbct.structures.lattice import (
    Box,
    box_difference,
    box_intersect,
    box_union,
    box_volume,
    lattice_box,
    shift_box,
    whole,
    window,
)
from vbct.structures.region import Region, coarsen, invalidated_voxels

LevelBoxList = tuple[tuple[Box, ...], ...]  # per level: lattice boxes


@dataclass(frozen=True)
class LevelBoxes:
    """Per level, the lattice boxes a pass changed this frame and, beside them, a per-voxel region (``regions``:
    None or empty for none; all empty: nothing changed)."""

    levels: LevelBoxList
    regions: tuple[Region | None, ...] = ()

    def __bool__(self) -> bool:
        return any(self.levels) or any(r is not None for r in self.regions)

    def region(self, k: int) -> Region | None:
        return self.regions[k] if self.regions else None

    def all_boxes(self, k: int) -> tuple[Box, ...]:
        """Level k's boxes and its region's bounding box (what a box-wise consumer, the atlas copy, covers)."""
        r = self.region(k)
        return self.levels[k] + ((r.box,) if r is not None else ())


@dataclass(frozen=True)
class ClipmapUpdate(LevelBoxes):
    """What ``voxelize`` publishes (and ``resolve`` passes on): the boxes re-voxelized per level, the boxes to
    re-inject besides them (voxels that left the inner region), and the levels skipped (empty, no geometry)."""

    reinject: LevelBoxList = ()
    skip: tuple[bool, ...] = ()
    objects: LevelBoxList = ()  # the moving objects' boxes among ``levels`` (the rest: exposed slabs)

    def unmasked(self, k: int) -> list[Box]:
        """Level k's voxels injected whole after a move of the objects: the exposed slabs and inner exits."""
        objects = self.objects[k] if self.objects else ()
        return [b for b in self.levels[k] if b not in objects] + list(self.reinject[k])


def exposed_boxes(old: np.ndarray | None, new: np.ndarray, n: int, full: bool) -> list[Box]:
    """A level's lattice boxes a move of its window from ``old`` to ``new`` exposes (whole: a jump, or full)."""
    if full or old is None or np.any(np.abs(new - old) >= n):
        return [whole(n)]
    return [shift_box(b, new) for b in box_difference(window(new, n), window(old, n))]


# A moving object's two boxes are voxelized as one (one draw of the scene instead of two) where that adds at
# most 10 % to their voxels: the work then stays within 1.1x of the changed region, which holds both boxes.
MERGE_SLACK = 1.1


def object_boxes(lattice: Lattice, n: int, old: tuple[np.ndarray, np.ndarray],
                 new: tuple[np.ndarray, np.ndarray]) -> list[Box]:
    """A moving object's old and new lattice boxes (one voxel margin), merged into their bounding box when
    that holds few voxels besides theirs (MERGE_SLACK; the voxels it adds are re-voxelized, resolved and
    injected too)."""
    pair = [b for b in (lattice_box(lattice, *old, n), lattice_box(lattice, *new, n)) if box_volume(b)]
    if len(pair) == 2:
        union = box_union(pair[0], pair[1])
        inter = box_intersect(pair[0], pair[1])
        both = box_volume(pair[0]) + box_volume(pair[1]) - (box_volume(inter) if inter else 0)
        if box_volume(union) <= MERGE_SLACK * both:
            return [union]
    return pair


def inner_exits(old_fine: np.ndarray | None, new_fine: np.ndarray, old_own: np.ndarray | None,
                new_own: np.ndarray, n: int) -> list[Box]:
    """Voxels of level k that level k-1's move took out of its inner region (they hold downsampled values)."""
    if old_fine is None or old_own is None:
        return []
    half = n // 2
    out = []
    for b in box_difference(window(old_fine // 2, half), window(new_fine // 2, half)):
        clipped = box_intersect(shift_box(b, new_own), whole(n))
        if clipped is not None:
            out.append(clipped)
    return out


def downsample_boxes(changed: list[Box], own_injected: list[Box], fine: np.ndarray, own: np.ndarray,
                     inner: Box) -> list[Box]:
    """Level k's inner voxels to re-filter from level k-1: those whose children changed (level k-1's boxes
    mapped up) and those injection overwrote with directly voxelized values; the whole inner region when
    that is as much."""
    todo: list[Box] = []
    for b in changed:
        g0, g1 = np.asarray(b[0]) + fine, np.asarray(b[1]) + fine
        todo.append((tuple((g0 // 2 - own).tolist()), tuple((-(-g1 // 2) - own).tolist())))  # type: ignore[arg-type]
    todo += own_injected
    todo = [c for c in (box_intersect(b, inner) for b in todo) if c is not None]
    if sum(box_volume(b) for b in todo) >= box_volume(inner):
        todo = [inner]
    return todo


def changed_region(lattice: Lattice, n: int, inv: ShadowInvalidation, objects: tuple[Box, ...],
                   unmasked: list[Box], inner: Box | None) -> Region | None:
    """Level voxels to re-inject after objects moved, besides the ``unmasked`` boxes: those in their boxes or
    shadow volumes, per voxel (dilated by one), less the inner region (``inner``: the downsample of the finer
    level overwrites it, from children that are up to date)."""
    region = invalidated_voxels(lattice, n, inv, objects)
    if region is None:
        return None
    return region.without(unmasked + ([inner] if inner is not None else []))


def coarser_region(changed: Region | None, fine: np.ndarray, own: np.ndarray, inner: Box,
                   boxes: list[Box]) -> Region | None:
    """Level k's inner voxels with a child in level k-1's changed region, less the ``boxes`` filtered whole."""
    if changed is None:
        return None
    offset = tuple(int(x) for x in fine // 2 - own)  # origins are even: fine voxel v's parent is v // 2 + this
    parents = coarsen(changed, offset).within(inner)  # type: ignore[arg-type]
    return None if parents is None else parents.without(boxes)


def atlas_boxes(lo: tuple[int, int, int], hi: tuple[int, int, int], n: int, borders_only: bool = False) -> list[Box]:
    """Atlas texels (block coordinates 0..N+1) fed by the storage box [lo, hi): atlas t holds storage
    (t - 1) mod N, so the box itself lands at +1, and storage texel 0 / N-1 also feed the borders N+1 / 0.
    ``borders_only``: without the box itself (directional voxels write it in place)."""
    per_axis = []
    for a in range(3):
        ranges = [(lo[a] + 1, hi[a] + 1)]
        if lo[a] == 0:
            ranges.append((n + 1, n + 2))
        if hi[a] == n:
            ranges.append((0, 1))
        per_axis.append(ranges)
    boxes = [((x[0], y[0], z[0]), (x[1], y[1], z[1])) for x in per_axis[0] for y in per_axis[1] for z in per_axis[2]]
    return boxes[1:] if borders_only else boxes  # the first is the box itself (each axis's first range)
