"""The SVO's affected nodes when objects move (static/dynamic segregation, vbct/structures/svo/segregation.py):
per depth, which occupied nodes get a new value and which a new brick, as two node lists (``Selection``).

The leaf region is the dense grid's changed region (vbct/structures/region.py ``invalidated_voxels``): leaves
whose centre lies in a moved object's old or new box or in their shadow volumes (sun prisms, point-light
frusta), dilated by one leaf for the shadow lookups' offset and PCF footprint, plus every leaf the dynamic
objects' lattice boxes touch (their fragments' leaves, old and new). Values change there; bricks in that region
dilated by one cell (a brick's 27 texels gather the 26 neighbours' values). One level up a node's value changes
where one of its children's does (``coarsen``: flags propagate to the ancestors level by level), its brick in
that dilated by one cell of its depth. The masks are built on the CPU over the region's box only, uploaded
into one r8ui image per depth (bit 0: value, bit 1: brick) over the union of this and the last upload's box,
and ``svo_select.comp`` lists each depth's occupied nodes whose cell is marked.
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

from vbct.gpu_scene import set_uniforms
from vbct.passes.voxelize import Lattice
from vbct.shadow_regions import ShadowInvalidation
from vbct.structures.lattice import Box, box_union
from vbct.structures.reference import dilate
from vbct.structures.region import Region, coarsen, invalidated_voxels
from vbct.structures.svo.kernels import SvoKernels
from vbct.structures.svo.pool import NodePool

IMAGE_UNIT_MASK = 6  # svo_select.comp u_mask
SSBO_NODE_CELL, SSBO_SELECT_COUNT, SSBO_VALUE_LIST, SSBO_BRICK_LIST = 0, 1, 6, 7


@dataclass(frozen=True)
class Selection:
    """Per depth: the segment of both lists (``base``), and how many nodes get a new value / a new brick."""

    base: np.ndarray
    values: np.ndarray
    bricks: np.ndarray
    value_list: moderngl.Buffer
    brick_list: moderngl.Buffer

    def listed(self, depth: int, bricks: bool) -> tuple[moderngl.Buffer, int, int]:
        """(list, first entry, count) of depth ``depth``'s value or brick list."""
        count = self.bricks[depth] if bricks else self.values[depth]
        return (self.brick_list if bricks else self.value_list), int(self.base[depth]), int(count)


def leaf_region(lattice: Lattice, n: int, inv: ShadowInvalidation, extra: tuple[Box, ...]) -> Region | None:
    """The dense grid's ``invalidated_voxels`` over the leaves (each volume over its own bounds' voxels, this
    frame's slab of any deferred volume), dilated by one leaf, plus the ``extra`` boxes."""
    return invalidated_voxels(lattice, n, inv, extra)


def level_masks(region: Region, depth: int) -> list[tuple[Box, np.ndarray]]:
    """Per depth 0..D: (box, uint8 mask over it), bit 0 where a value changes, bit 1 where a brick does; the
    leaf region ``region`` at depth D, its ancestors' cells above."""
    out: list[tuple[Box, np.ndarray]] = []
    values = region
    for d in range(depth, -1, -1):
        size = 1 << d
        lo = tuple(max(0, a - 1) for a in values.box[0])
        hi = tuple(min(size, b + 1) for b in values.box[1])
        grown = np.zeros(tuple(b - a for a, b in zip(lo, hi, strict=True)), bool)
        grown[tuple(slice(a - g, b - g) for a, b, g in zip(values.box[0], values.box[1], lo, strict=True))] = \
            values.mask
        byte = grown.astype(np.uint8) | (dilate(grown, 1).astype(np.uint8) << 1)
        out.append(((lo, hi), byte))  # type: ignore[arg-type]
        if d:
            values = coarsen(values, (0, 0, 0))
    return out[::-1]


class AffectedNodes:
    """The per-depth mask images and the selection pass (see the module docstring)."""

    def __init__(self, kernels: SvoKernels, depth: int) -> None:
        self.k, self.depth = kernels, depth
        mem = kernels.gpu.memory
        self.masks = []
        for d in range(depth + 1):
            s = 1 << d
            tex = mem.texture3d(kernels.group, f"svo_affected_mask{d}", (s, s, s), 1, "u1", replace=True)
            tex.write(bytes(s ** 3))
            self.masks.append(tex)
        self.uploaded: list[Box | None] = [None] * (depth + 1)  # what each mask holds marks in

    def upload(self, region: Region) -> None:
        """This frame's masks: last frame's marks cleared, this frame's written."""
        for d, (box, byte) in enumerate(level_masks(region, self.depth)):
            old = self.uploaded[d]
            frame = box if old is None else box_union(old, box)
            data = np.zeros(tuple(b - a for a, b in zip(frame[0], frame[1], strict=True)), np.uint8)
            data[tuple(slice(a - f, b - f) for a, b, f in zip(box[0], box[1], frame[0], strict=True))] = byte
            (x0, y0, z0), (x1, y1, z1) = frame
            self.masks[d].write(np.ascontiguousarray(data.transpose(2, 1, 0)).tobytes(),
                                viewport=(x0, y0, z0, x1 - x0, y1 - y0, z1 - z0))
            self.uploaded[d] = box

    def select(self, pool: NodePool, cells: moderngl.Buffer, ranges: list[list[tuple[int, int]]],
               everything: bool) -> Selection:
        """Per depth, the occupied nodes of ``ranges[d]`` ((first, count) node ranges) the masks mark (all of them
        when ``everything``)."""
        D = self.depth
        sizes = np.array([sum(c for _, c in ranges[d]) for d in range(D + 1)], np.int64)
        base = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        total = int(sizes.sum())
        value_list = self.k.buffer("value_list", total * 4)
        brick_list = self.k.buffer("brick_list", total * 4)
        counts = self.k.buffer("select_count", 8 * (D + 1), zero=True)
        prog = self.k.prog("svo_select.comp")
        pool.bind()
        cells.bind_to_storage_buffer(SSBO_NODE_CELL)
        counts.bind_to_storage_buffer(SSBO_SELECT_COUNT)
        value_list.bind_to_storage_buffer(SSBO_VALUE_LIST)
        brick_list.bind_to_storage_buffer(SSBO_BRICK_LIST)
        for d in range(D + 1):
            self.masks[d].bind_to_image(IMAGE_UNIT_MASK, read=True, write=False)
            for first, count in ranges[d]:
                set_uniforms(prog, **pool.uniforms(), u_first=first, u_count=count, u_list_base=int(base[d]),
                             u_level=d, u_all=int(everything))
                self.k.run(prog, count, 256)
        self.k.barrier()
        c = np.frombuffer(counts.read(), np.uint32).reshape(D + 1, 2).astype(np.int64)
        return Selection(base, c[:, 0].copy(), c[:, 1].copy(), value_list, brick_list)
