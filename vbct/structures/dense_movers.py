"""The dense grid's moving objects, updated by replay (issue 12, item 1): each object's contribution to the
integer sums is recorded when it is added, and removed next time by replaying that record, not by
rasterizing the old pose again -- half the conservative raster work, the part of a mover update that costs.

A record (``AccumulatorRecord``, vbct/structures/lattice.py) holds every channel of the grid's voxel model over
a box, in one SSBO the voxelizer sums into with buffer atomics (ACC_BUFFER): on llvmpipe they cost less than
the image atomics into the grid, which dominate a conservative mover's raster (measured: about two thirds of
it). The voxelizer sees the grid's own lattice (same origin, voxel size and dims, hence the same float
arithmetic and the same fragments) with storage dims of the record's side and a wrap origin putting the clip
box's min corner at texel 0; it writes only inside its clip box, so the record holds exactly the integers the
object would have added to the grid. ``shaders/voxel_replay.comp`` then adds new - old per voxel of the two
boxes' union and zeroes the old record: the sums end bit-identical to subtracting at the old pose and adding
at the new one (modular uint arithmetic, order-independent).

All moved objects are voxelized into their records first and replayed after: with no finish between their
draws, objects in different raster tiles (``mover_tiles``) are shaded on different llvmpipe threads.

Two records per object (old, new) swap each update. Their side is the object's bounding-box diagonal in
voxels plus the lattice box's margins, which any rotation fits; a scaled-up object grows them (the old record
is replayed out first, the replaced buffers released through GpuMemory).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from vbct.gl import Gpu
from vbct.gpu_scene import set_uniforms
from vbct.passes.voxelize import Lattice, Voxelizer, dispatch_box
from vbct.structures.lattice import (
    AccumulatorRecord,
    Box,
    Counters,
    VoxelAccumulators,
    box_union,
    box_volume,
)

# lattice_box grows an object's bounds by floor/ceil (< 1 voxel each side) and a 1-voxel margin each side.
BOX_SLACK_VOXELS = 4


class RecordPair:
    """One object's two records (old pose, new pose) and the box the old one covers (the dense grid: its
    lattice's voxels; a clipmap level: global voxels, since the level's window moves)."""

    def __init__(self, gpu: Gpu, group: str, name: str, side: int, like: VoxelAccumulators) -> None:
        self.side = side
        self.sets = [AccumulatorRecord(gpu, group, f"{name}_record{k}", side, like) for k in range(2)]
        self.old: int = 0  # index into sets of the record holding the object's contribution
        self.box: Any = None  # what sets[old] covers (None: nothing recorded)

    def release(self) -> None:
        for s in self.sets:
            s.release()


@dataclass(frozen=True)
class Move:
    """Dynamic object ``index`` voxelized at ``time`` into the clip box ``box`` of ``lattice``, in raster tile
    ``tile`` (Voxelizer.run); ``diagonal_voxels``: its bounding-box diagonal in voxels (the record's size)."""

    index: int
    lattice: Lattice
    box: Box
    time: float
    diagonal_voxels: float
    tile: tuple[int, int] = (0, 1)


def mover_tiles(triangles: list[int], tiles: int = 2) -> list[tuple[int, int]]:
    """A raster tile per object (Voxelizer.run ``tile``), balancing their triangles over at most ``tiles``
    tiles (largest first, each to the lightest tile; llvmpipe here has 2 raster threads). A lone object gets
    tile 0 of 1: the usual raster, bit for bit. Fixed per scene, so an object keeps its tile."""
    count = max(1, min(tiles, len(triangles)))
    load = [0] * count
    out = [(0, count)] * len(triangles)
    for i in sorted(range(len(triangles)), key=lambda i: (-triangles[i], i)):
        k = load.index(min(load))
        load[k] += triangles[i]
        out[i] = (k, count)
    return out


class MoverRecords:
    """Add-with-record and replay-subtract for the dense grid's dynamic objects (see the module docstring)."""

    def __init__(self, gpu: Gpu, group: str, voxelizer: Voxelizer, accumulators: VoxelAccumulators) -> None:
        self.gpu = gpu
        self.group = group
        self.voxelizer = voxelizer
        self.accumulators = accumulators
        self.program = gpu.shaders.compute("voxel_replay.comp", accumulators.defines())
        self.records: dict[int, RecordPair] = {}
        self.replayed_voxels = 0  # voxels the replay pass visited (union boxes), in all
        self.grown = 0  # records replaced by larger ones

    def update(self, moves: list[Move], counters: Counters) -> None:
        """Each moved object voxelized at its new pose into its spare record, all before any replay (draws in
        different tiles rasterize in parallel); then per object one replay pass removes its recorded
        contribution from the sums and adds the new one."""
        recs = [self._records(m) for m in moves]
        for m, rec in zip(moves, recs, strict=True):
            self.voxelizer.run(record_lattice(m.lattice, m.box, rec.side), "accumulate", counters,
                               accumulators=rec.sets[1 - rec.old], time=m.time, only_dynamic=m.index,
                               clip_min=m.box[0], clip_max=m.box[1], tile=m.tile, barrier=False)
        self.gpu.ctx.memory_barrier()
        for m, rec in zip(moves, recs, strict=True):
            self._replay(rec, m.box)
            rec.old, rec.box = 1 - rec.old, m.box

    def _records(self, m: Move) -> RecordPair:
        """Object ``m.index``'s records, replaced by larger ones (the old contribution replayed out first) when
        its box outgrew them."""
        side = min(max(m.lattice.dims), math.ceil(m.diagonal_voxels) + BOX_SLACK_VOXELS)
        side = max(side, *(hi - lo for lo, hi in zip(m.box[0], m.box[1], strict=True)))
        rec = self.records.get(m.index)
        if rec is not None and rec.side < side:  # grown past its records: remove the old one, then reallocate
            self._replay(rec, None)
            rec.release()
            rec = None
            self.grown += 1
        if rec is None:
            rec = RecordPair(self.gpu, self.group, f"mover{m.index}", side, self.accumulators)
            self.records[m.index] = rec
        return rec

    def _replay(self, rec: RecordPair, new_box: Box | None) -> None:
        """sums += record(new_box) - record(rec.box) over the two boxes' union, zeroing the old record.
        ``new_box`` None: only remove."""
        empty: Box = ((0, 0, 0), (0, 0, 0))
        boxes = [b for b in (rec.box, new_box) if b is not None and box_volume(b)]
        if not boxes:
            return
        union = boxes[0] if len(boxes) == 1 else box_union(boxes[0], boxes[1])
        old_box, new = rec.box or empty, new_box or empty
        prog = self.program
        self.accumulators.bind()
        rec.sets[rec.old].bind(4)
        rec.sets[1 - rec.old].bind(5)
        set_uniforms(prog, u_box_min=union[0], u_box_max=union[1], u_old_min=old_box[0], u_old_max=old_box[1],
                     u_new_min=new[0], u_new_max=new[1], u_record_side=rec.side, **self.accumulators.uniforms())
        dispatch_box(prog, union[0], union[1])
        self.gpu.ctx.memory_barrier()
        self.replayed_voxels += box_volume(union)

    def release(self) -> None:
        for rec in self.records.values():
            rec.release()
        self.records.clear()


def record_lattice(lattice: Lattice, box: Box, side: int) -> Lattice:
    """``lattice`` addressed into a record of ``side``^3 texels whose texel 0 is voxel ``box[0]``: the same
    origin, voxel size and dims (the voxelizer's arithmetic is unchanged), toroidal storage of the record's side."""
    return Lattice(origin=np.asarray(lattice.origin, np.float64), voxel_size=lattice.voxel_size, dims=lattice.dims,
                   storage_dims=(side, side, side),
                   wrap_origin=tuple(int(-b) % side for b in box[0]))  # type: ignore[arg-type]
