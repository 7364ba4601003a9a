"""Clipmap moving objects by record and replay (the dense grid's scheme, vbct/structures/dense_movers.py, made
exact under window moves): re-voxelizing a moved object's old and new boxes draws every static triangle in
them, which at a coarse level is most of the scene (Sponza 64^3 x 6, level 5: 0.5-1 s per box, three movers
a frame), while the object alone is a few thousand triangles.

At a *replay level* the sums never hold a dynamic object from any voxelization of the scene: exposed slabs and
whole levels are voxelized from the static geometry alone (ClipmapUpdater), and each object's contribution
enters only through its record -- the object voxelized alone, in the level's lattice of this frame, into an
SSBO over its box (lattice.AccumulatorRecord; same origin, voxel size and dims as the level, hence the same
fragments). Every frame the level's window moved or an object moved, each object in the level is recorded
anew and ``voxel_replay.comp`` (REPLAY_TOROIDAL) adds new record - old record per voxel: the old one only on
the voxels the level kept (the fresh ones never had it), the new one everywhere in its box. By induction
every voxel then holds static + the current records, exactly (modular integer sums), whatever lattice the
kept voxels' static part was voxelized in: a moved object's voxels equal a rebuild's bit for bit.

A level replays when every dynamic object's record fits ``MAX_RECORD_SIDE`` voxels a side there (the object's
diagonal in level voxels plus the box slack): the coarse levels, where re-voxelizing boxes cost most; at the
finer ones an object's box holds few static triangles and ClipmapUpdater re-voxelizes it whole, as before.

A frame records every replay level's objects at once, after the levels' static draws and with no finish
between (llvmpipe queues them in one scene): each record in one of the two tiles of the voxelizer's 2-tile
framebuffer (``record_tiles``), each level's static geometry in tile k mod 2 (update.static_tile), so the two
raster threads shade both tiles together; then one barrier and the replays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from vbct.gl import Gpu
from vbct.gpu_scene import set_uniforms
from vbct.passes.voxelize import Lattice, Voxelizer, dispatch_box
from vbct.structures.dense_movers import BOX_SLACK_VOXELS, RecordPair, mover_tiles, record_lattice
from vbct.structures.lattice import Box, Counters, VoxelAccumulators, box_union, box_volume

MAX_RECORD_SIDE = 32  # voxels: 2 records of 32^3 x 17 channels = 4.5 MiB per object and level at most
EMPTY: Box = ((0, 0, 0), (0, 0, 0))


def record_side(obj: Any, local: tuple[np.ndarray, np.ndarray], time: float, voxel: float, n: int) -> int:
    """Voxels a side a record of ``obj`` needs at a level of voxel size ``voxel``: its diagonal at ``time``
    (any rotation fits) plus lattice_box's slack, at most the level's N."""
    scale = float(np.linalg.norm(obj.animation.matrix(time)[:3, :3], 2))
    diagonal = float(np.linalg.norm(local[1] - local[0])) * scale / voxel
    return min(n, math.ceil(diagonal) + BOX_SLACK_VOXELS)


@dataclass(frozen=True)
class LevelJob:
    """A replay level's movers this frame: ``lattice`` (this frame's window, whose voxel 0 is global voxel
    ``origin``), each object's box (this lattice's voxels, empty outside the window) and record side, the box
    the level kept (None: nothing) and the level's counters."""

    k: int
    lattice: Lattice
    origin: np.ndarray
    kept: Box | None
    boxes: list[Box]
    sides: list[int]
    time: float
    counters: Counters


def record_tiles(triangles: list[int], levels: list[bool]) -> list[list[tuple[int, int]]]:
    """Per level, per object, the raster tile of its records (Voxelizer.run ``tile``, of 2: the voxelizer's one
    2-tile framebuffer): every (level, object) pair of the ``levels`` that record, balanced by triangles over
    both tiles (dense_movers.mover_tiles: largest first), since a frame records them all in one llvmpipe scene
    and each tile is one thread's. Fixed per scene (a full rebuild draws the objects in the same tiles)."""
    pairs = [(k, i) for k, on in enumerate(levels) if on for i in range(len(triangles))]
    out = [[(0, 2)] * len(triangles) for _ in levels]
    for (k, i), (tile, _) in zip(pairs, mover_tiles([triangles[i] for _, i in pairs]), strict=True):
        out[k][i] = (tile, 2)
    return out


class LevelMovers:
    """Records of every dynamic object at each replay level of one clipmap (module docstring)."""

    def __init__(self, gpu: Gpu, group: str, prefix: str, voxelizer: Voxelizer,
                 accumulators: list[VoxelAccumulators]) -> None:
        self.gpu, self.group, self.prefix, self.voxelizer = gpu, group, prefix, voxelizer
        self.accumulators = accumulators
        self.program = gpu.shaders.compute("voxel_replay.comp", {**accumulators[0].defines(), "REPLAY_TOROIDAL": 1})
        self.records: dict[tuple[int, int], RecordPair] = {}
        self.replayed_voxels = 0

    def update(self, jobs: list[LevelJob], tiles: list[list[tuple[int, int]]]) -> None:
        """Every replay level's job of this frame (``LevelJob``): each object recorded at ``time`` over its box
        in the level's lattice, in its raster tile (``tiles[k][i]``, record_tiles) and with no finish
        between the draws (llvmpipe shades the tiles on different threads); then, after one barrier, each
        record replayed as new - old, the old only on the level's kept box."""
        queued: list[tuple[LevelJob, RecordPair, Box | None]] = []
        for job in jobs:
            for i, (box, side) in enumerate(zip(job.boxes, job.sides, strict=True)):
                rec = self.records.get((job.k, i))
                if rec is None and not box_volume(box):
                    continue
                if rec is not None and rec.side < side:  # grown past its records: take it out, reallocate
                    self.gpu.ctx.memory_barrier()  # after the level's static draws (left unfinished)
                    self._replay(job.k, rec, None, job.kept, job.origin, job.lattice)
                    rec.release()
                    rec = None
                if rec is None:
                    rec = self.records[(job.k, i)] = RecordPair(self.gpu, self.group, f"{self.prefix}L{job.k}_mover{i}",
                                                              side, self.accumulators[job.k])
                new = box if box_volume(box) else None
                if new is not None:
                    self.voxelizer.run(record_lattice(job.lattice, new, rec.side), "accumulate", job.counters,
                                       accumulators=rec.sets[1 - rec.old], time=job.time, only_dynamic=i,
                                       clip_min=new[0], clip_max=new[1], exact_clip=True, tile=tiles[job.k][i],
                                       barrier=False)
                queued.append((job, rec, new))
        self.gpu.ctx.memory_barrier()  # also the static draws' (ClipmapUpdater._revoxelize): before resolve
        for job, rec, new in queued:
            self._replay(job.k, rec, new, job.kept, job.origin, job.lattice)

    def _replay(self, k: int, rec: RecordPair, new: Box | None, kept: Box | None, origin: np.ndarray,
                lattice: Lattice) -> None:
        """sums += record(new) - record(old) (the old only on ``kept``) over the boxes' union; the old record is
        zeroed and the new one becomes current. ``new`` None: only remove."""
        old: Box | None = None
        if rec.box is not None:
            old = (tuple(int(x) for x in rec.box[0] - origin), tuple(int(x) for x in rec.box[1] - origin))  # type: ignore[assignment]
        boxes = [b for b in (old, new) if b is not None]
        if boxes:
            union = boxes[0] if len(boxes) == 1 else box_union(boxes[0], boxes[1])
            prog = self.program
            self.accumulators[k].bind()
            rec.sets[rec.old].bind(4)
            rec.sets[1 - rec.old].bind(5)
            o, nb, kb = old or EMPTY, new or EMPTY, kept or EMPTY
            set_uniforms(prog, **lattice.uniforms(), u_box_min=union[0], u_box_max=union[1], u_old_min=o[0],
                         u_old_max=o[1], u_new_min=nb[0], u_new_max=nb[1], u_kept_min=kb[0], u_kept_max=kb[1],
                         u_record_side=rec.side, **self.accumulators[k].uniforms())
            dispatch_box(prog, union[0], union[1])
            self.gpu.ctx.memory_barrier()
            self.replayed_voxels += box_volume(union)
        if new is not None:
            rec.old = 1 - rec.old
            rec.box = (np.asarray(new[0], np.int64) + origin, np.asarray(new[1], np.int64) + origin)
        else:
            rec.box = None

    def release(self) -> None:
        for rec in self.records.values():
            rec.release()
        self.records.clear()
