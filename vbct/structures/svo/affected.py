"""The SVO's affected nodes when objects move (static/dynamic segregation, vbct/structures/svo/segregation.py):
per depth, which occupied nodes get a new value and which a new brick, as two node lists (``Selection``).

The leaf region is the dense grid's changed region (vbct/structures/region.py ``invalidated_voxels``): leaves
whose centre lies in a moved object's old or new box or in their shadow volumes (sun prisms, point-light
frusta), dilated by one leaf for the shadow lookups' offset and PCF footprint, plus every leaf the dynamic
objects' lattice boxes touch (their fragments' leaves, old and new). Values change there; bricks in that region
dilated by one cell (a brick's 27 texels gather the 26 neighbours' values). One level up a node's value changes
where one of its children's does (``coarsen``: flags propagate to the ancestors level by level), its brick in
that dilated by one cell of its depth. The masks are built on the CPU over the region's box only; their marked
cells (bit 0: value, bit 1: brick) are uploaded as one list, and ``svo_select.comp`` descends from the root to
each marked cell's node and lists it when occupied: the work follows the few thousand marked cells, not the
pool's hundreds of thousands of nodes (Sponza 128^3: 348k nodes scanned before).
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

from vbct.gpu_scene import set_uniforms
from vbct.structures.lattice import Box
from vbct.structures.region import Region, coarsen, dilate_cube
from vbct.structures.svo.kernels import SvoKernels
from vbct.structures.svo.pool import NodePool

SSBO_MARKED_CELLS, SSBO_SELECT_COUNT, SSBO_VALUE_LIST, SSBO_BRICK_LIST = 0, 1, 6, 7  # svo_select.comp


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
        byte = grown.astype(np.uint8) | (dilate_cube(grown, 1).astype(np.uint8) << 1)
        out.append(((lo, hi), byte))  # type: ignore[arg-type]
        if d:
            values = coarsen(values, (0, 0, 0))
    return out[::-1]


def marked_cells(region: Region, depth: int) -> list[np.ndarray]:
    """Per depth 0..D, the cells ``level_masks`` marks, one uint32 each: the cell packed 10 bits per axis (like
    the fragment positions), its mask's two bits above (svo_select.comp SVO_SELECT_CELLS)."""
    out = []
    for (lo, _), byte in level_masks(region, depth):
        x, y, z = np.nonzero(byte)
        m = byte[x, y, z].astype(np.uint32)
        x, y, z = (np.asarray(a, np.uint32) + np.uint32(o) for a, o in zip((x, y, z), lo, strict=True))
        out.append((m << 30) | (x << 20) | (y << 10) | z)
    return out


class AffectedNodes:
    """The marked cells and the selection pass (see the module docstring)."""

    def __init__(self, kernels: SvoKernels, depth: int) -> None:
        self.k, self.depth = kernels, depth
        self.cell_ranges: list[tuple[int, int]] = [(0, 0)] * (depth + 1)  # per depth: (first, count) marked cells
        self.region: Region | None = None  # what the last upload marked
        self.cells: moderngl.Buffer | None = None  # its marked cells

    def upload(self, region: Region) -> None:
        """This frame's marked cells, all depths in one buffer."""
        cells = marked_cells(region, self.depth)
        counts = [len(c) for c in cells]
        firsts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        self.cell_ranges = [(int(f), c) for f, c in zip(firsts, counts, strict=True)]
        data = np.concatenate(cells).astype(np.uint32)
        self.cells = self.k.buffer("marked_cells", data.nbytes)
        if data.size:
            self.cells.write(data.tobytes())
        self.region = region

    def select(self, pool: NodePool, ranges: list[list[tuple[int, int]]], everything: bool) -> Selection:
        """Per depth, the occupied nodes of the marked cells (the last ``upload``), or when ``everything`` those
        of ``ranges[d]`` ((first, count) node ranges)."""
        D = self.depth
        if everything:
            sizes = np.array([sum(c for _, c in ranges[d]) for d in range(D + 1)], np.int64)
        else:
            sizes = np.array([c for _, c in self.cell_ranges], np.int64) * np.array([bool(r) for r in ranges])
        base = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        total = int(sizes.sum())
        value_list = self.k.buffer("value_list", total * 4)
        brick_list = self.k.buffer("brick_list", total * 4)
        counts = self.k.buffer("select_count", 8 * (D + 1), zero=True)
        prog = self.k.prog("svo_select.comp", **({} if everything else {"SVO_SELECT_CELLS": 1}))
        pool.bind()
        counts.bind_to_storage_buffer(SSBO_SELECT_COUNT)
        value_list.bind_to_storage_buffer(SSBO_VALUE_LIST)
        brick_list.bind_to_storage_buffer(SSBO_BRICK_LIST)
        if not everything:
            assert self.cells is not None
            self.cells.bind_to_storage_buffer(SSBO_MARKED_CELLS)
        for d in range(D + 1):
            work = ranges[d] if everything else [self.cell_ranges[d]] if sizes[d] else []
            for first, count in work:
                set_uniforms(prog, **pool.uniforms(), u_first=first, u_count=count, u_list_base=int(base[d]),
                             u_level=d, **({} if everything else {"u_root": int(pool.level_offset[0])}))
                self.k.run(prog, count, 256)
        self.k.barrier()
        c = np.frombuffer(counts.read(), np.uint32).reshape(D + 1, 2).astype(np.int64)
        return Selection(base, c[:, 0].copy(), c[:, 1].copy(), value_list, brick_list)
