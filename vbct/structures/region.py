"""A lattice's changed region when objects move and lights do not (issue 12, item 1): the dense grid's and
each clipmap level's.

The voxels to re-inject are those inside the moved objects' old and new boxes or their shadow volumes
(``shadow_invalidation``, vbct/shadow_regions.py), tested per voxel centre -- not the volumes' bounding box,
which for a sun prism is often most of the grid -- then dilated by one voxel: injection looks the shadow maps
up one voxel along the normal (``inject_bias_voxels``) with a 3x3 PCF footprint, so a voxel whose centre is
just outside a volume can still see the moved caster. The resolved boxes are added as they are.

The mask lives in an r8ui image the injection shaders read (shaders/common/region_mask.glsl); only the
region's bounding box is dispatched and uploaded, and voxels outside the mask return before any work.
The clipmap also filters its inner regions over a region (``coarsen``: the parents of a finer level's region).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vbct.gl import Gpu
from vbct.gpu_scene import set_uniforms
from vbct.passes.voxelize import Lattice
from vbct.shadow_regions import ShadowInvalidation
from vbct.structures.lattice import Box, box_intersect, box_union, box_volume, lattice_box

IMAGE_UNIT_MASK = 6  # beside the injection shaders' 0..5 (at most 8 image uniforms per stage)


@dataclass(frozen=True)
class Region:
    """Voxels to re-inject: a bounding box and the mask over it ([x, y, z] bool, the box's shape)."""

    box: Box
    mask: np.ndarray

    @property
    def voxels(self) -> int:
        return int(self.mask.sum())

    def without(self, boxes: list[Box] | tuple[Box, ...]) -> Region | None:
        """The region less the voxels of ``boxes`` (work the caller does unmasked); None when nothing is left."""
        mask = self.mask.copy()
        for b in boxes:
            inter = box_intersect(self.box, b)
            if inter is not None:
                mask[_local(inter, self.box)] = False
        return Region(self.box, mask) if mask.any() else None

    def within(self, box: Box) -> Region | None:
        """The region's voxels inside ``box``; None when none are."""
        inter = box_intersect(self.box, box)
        if inter is None:
            return None
        mask = self.mask[_local(inter, self.box)]
        return Region(inter, mask.copy()) if mask.any() else None


def _local(box: Box, frame: Box) -> tuple[slice, slice, slice]:
    """``box`` (inside ``frame``) as slices of an array over ``frame``."""
    return tuple(slice(a - o, b - o) for a, b, o in zip(box[0], box[1], frame[0], strict=True))  # type: ignore


def region_union(a: Region | None, b: Region | None) -> Region | None:
    """Voxels in either region (over the union of their boxes)."""
    if a is None or b is None:
        return a if b is None else b
    box = box_union(a.box, b.box)
    mask = np.zeros(tuple(h - lo for lo, h in zip(box[0], box[1], strict=True)), bool)
    for r in (a, b):
        mask[_local(r.box, box)] |= r.mask
    return Region(box, mask)


def coarsen(region: Region, offset: tuple[int, int, int]) -> Region:
    """The voxels of a lattice of twice the voxel size with a child in ``region``; a fine voxel v has the
    parent v // 2 + offset (the finer lattice's voxel 0 starts a parent: its origin is even in parent units)."""
    lo = np.asarray(region.box[0])
    start = lo // 2
    pad = lo - 2 * start  # 1 where the box starts at an odd voxel: its first parent has one child outside
    mask = np.pad(region.mask, [(int(p), 0) for p in pad])
    mask = np.pad(mask, [(0, s % 2) for s in mask.shape])
    sx, sy, sz = (s // 2 for s in mask.shape)
    parents = mask.reshape(sx, 2, sy, 2, sz, 2).any(axis=(1, 3, 5))
    first = start + np.asarray(offset)
    box = (tuple(int(x) for x in first), tuple(int(x) + s for x, s in zip(first, parents.shape, strict=True)))
    return Region(box, parents)  # type: ignore[arg-type]


def centre_axes(lattice: Lattice, box: Box) -> list[np.ndarray]:
    """Per axis, the world coordinates (float64) of the centres of ``box``'s voxel rows."""
    return [lattice.origin[a] + (np.arange(box[0][a], box[1][a]) + 0.5) * lattice.voxel_size for a in range(3)]


def voxel_centres(lattice: Lattice, box: Box) -> np.ndarray:
    """World centres (float64) of the voxels of ``box``, in [x, y, z] order flattened (C order)."""
    axes = centre_axes(lattice, box)
    out = np.empty((len(axes[0]), len(axes[1]), len(axes[2]), 3))
    # Broadcast copies of the axes' values (what a meshgrid and a stack give, without their temporaries).
    out[..., 0] = axes[0][:, None, None]
    out[..., 1] = axes[1][None, :, None]
    out[..., 2] = axes[2][None, None, :]
    return out.reshape(-1, 3)


def dilate_cube(mask: np.ndarray, radius: int = 1) -> np.ndarray:
    """Binary dilation by a (2r+1)^3 cube, voxels beyond the array empty: vbct.structures.reference.dilate's
    result (tests/test_svo_dynamic.py compares them), as three 1-D passes of shifted ORs -- a cube is the
    product of three segments -- instead of scipy's 27-tap structuring element (a few ms a frame per region)."""
    out = np.asarray(mask, dtype=bool).copy()
    for axis in range(out.ndim):
        src = out.copy()
        n = out.shape[axis]
        for s in range(1, min(radius, n - 1) + 1):
            lo = [slice(None)] * out.ndim
            hi = [slice(None)] * out.ndim
            lo[axis], hi[axis] = slice(0, n - s), slice(s, n)
            out[tuple(lo)] |= src[tuple(hi)]
            out[tuple(hi)] |= src[tuple(lo)]
    return out


def contains_box(volume: object, lattice: Lattice, box: Box) -> np.ndarray:
    """``volume.contains`` over ``box``'s voxel centres as an [x, y, z] array: through ``contains_grid`` where the
    volume has one (the same answers from per-axis terms: vbct/shadow_regions.py SunVolume), else per point."""
    axes = centre_axes(lattice, box)
    grid = getattr(volume, "contains_grid", None)
    if grid is not None:
        return grid(axes)
    return volume.contains(voxel_centres(lattice, box)).reshape(tuple(len(x) for x in axes))  # type: ignore[attr-defined]


def invalidated_voxels(lattice: Lattice, n: int, inv: ShadowInvalidation, extra: tuple[Box, ...] = (),
                       dilation: int = 1) -> Region | None:
    """The voxels whose centres ``inv`` contains, dilated by ``dilation``, plus the ``extra`` boxes; None when
    the region is empty. ``inv.everything`` is the caller's case (a whole rebuild). Deferred volumes count
    this frame's slab of this lattice (ShadowInvalidation.on). Each volume's ``contains`` is evaluated over its
    own bounds' voxels (``dilation`` voxels of margin), not over the union of all bounds: the same voxels within
    ``dilation`` voxels of the scene (each volume's bounds are the volume clipped to the scene, and no geometry
    lies beyond), and a fraction of the tests when the volumes lie apart (three movers' sun prisms, a sky slab
    beside a point light's frustum: Sponza's dense 64^3 region 250 -> ~30 ms a frame)."""
    inv = inv.on(lattice)
    parts = [(lattice_box(lattice, lo, hi, n, margin=dilation), v)
             for v, (lo, hi) in zip(inv.volumes, inv.bounds, strict=True)]
    parts += [(lattice_box(lattice, lo, hi, n, margin=dilation), _InBox(lo, hi)) for lo, hi in inv.boxes]
    parts = [(b, f) for b, f in parts if box_volume(b)]
    boxes = [b for b, _ in parts] + [b for b in extra if box_volume(b)]
    if not boxes:
        return None
    frame = boxes[0]
    for b in boxes[1:]:
        frame = box_union(frame, b)
    mask = np.zeros(tuple(h - lo for lo, h in zip(frame[0], frame[1], strict=True)), bool)
    for b, volume in parts:
        mask[_local(b, frame)] |= contains_box(volume, lattice, b)
    mask = dilate_cube(mask, dilation)
    for b in extra:
        if box_volume(b):
            mask[_local(b, frame)] = True
    return Region(frame, mask) if mask.any() else None


@dataclass(frozen=True)
class _InBox:
    """A moved box itself (closed): per axis, so a grid of centres is tested row by row."""

    lo: np.ndarray
    hi: np.ndarray

    def contains_grid(self, axes: list[np.ndarray]) -> np.ndarray:
        x, y, z = ((ax >= self.lo[a]) & (ax <= self.hi[a]) for a, ax in enumerate(axes))
        return x[:, None, None] & y[None, :, None] & z[None, None, :]


def mip_boxes(box: Box, levels: int) -> list[Box]:
    """Per destination level 1..levels-1, the texels whose children lie in ``box`` at the level below."""
    out: list[Box] = []
    lo, hi = np.array(box[0]), np.array(box[1])
    for _ in range(1, levels):
        lo, hi = lo // 2, -(-hi // 2)
        out.append((tuple(int(x) for x in lo), tuple(int(x) for x in hi)))  # type: ignore[arg-type]
    return out


class RegionMask:
    """The r8ui mask image the injection (and clipmap downsample) shaders test (REGION_MASK); written over the
    region's box only. ``name``: memory names are global (two clipmaps in one context name theirs apart)."""

    def __init__(self, gpu: Gpu, group: str, n: int, name: str = "region_mask") -> None:
        self.texture = gpu.memory.texture3d(group, name, (n, n, n), 1, "u1")
        self.region: Region | None = None

    def upload(self, region: Region) -> None:
        (x0, y0, z0), (x1, y1, z1) = region.box
        data = np.ascontiguousarray(region.mask.astype(np.uint8).transpose(2, 1, 0))  # GL order: x fastest
        self.texture.write(data.tobytes(), viewport=(x0, y0, z0, x1 - x0, y1 - y0, z1 - z0))
        self.region = region

    def bind(self, program: object, use: bool) -> None:
        """Bind for ``program``; ``use`` False: the shader covers every voxel of its box (a full rebuild)."""
        self.texture.bind_to_image(IMAGE_UNIT_MASK, read=True, write=False)
        set_uniforms(program, u_use_region_mask=int(use))  # type: ignore[arg-type]
