"""Clipmap passes ``voxelize`` (clear + re-voxelize the planned boxes; at a replay level the static geometry
there, the dynamic objects through their records: vbct/structures/clipmap/movers.py), ``resolve`` (sums -> attributes in
those boxes) and ``inject`` (radiance in those boxes and where voxels left an inner region; everywhere when a
light changed; when objects moved, also the voxels of their old and new boxes and shadow volumes, tested per
voxel: plan.changed_region). Geometry is cut to each box without hardware clipping (Voxelizer.run exact_clip):
every voxel then gets exactly the fragments a whole-level voxelization gives it. A level whose window holds
no geometry is skipped once it is known to be empty.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vbct.gpu_scene import GpuScene
from vbct.passes.base import Frame
from vbct.passes.voxelize import Voxelizer
from vbct.structures.clipmap.geometry import LevelGeometry
from vbct.structures.clipmap.movers import MAX_RECORD_SIDE, LevelJob, LevelMovers, record_side, record_tiles
from vbct.structures.clipmap.plan import (
    ClipmapUpdate,
    LevelBoxes,
    changed_region,
    exposed_boxes,
    inner_exits,
    object_boxes,
)
from vbct.structures.clipmap.storage import LevelStorage
from vbct.structures.lattice import (
    Box,
    box_difference,
    box_intersect,
    check_accumulator_overflow,
    disjoint,
    lattice_box,
    object_world_bounds,
    parts_bounds,
    shift_box,
    whole,
    window,
)

Bounds = tuple[np.ndarray, np.ndarray]


def static_tile(k: int) -> tuple[int, int]:
    """Voxelizer.run ``tile`` of level k's static geometry, in every update and rebuild: the levels alternate
    between the two tiles of one framebuffer (the movers' records share it: a switch flushes llvmpipe's scene),
    so slabs of consecutive levels, drawn with no finish between, are shaded on two threads at once."""
    return (k % 2, 2)


def _overlaps(lo: np.ndarray, hi: np.ndarray, geo: Bounds) -> bool:
    return bool(np.all(lo < geo[1]) and np.all(geo[0] < hi))


class ClipmapUpdater:
    def __init__(self, scene: GpuScene, geometry: LevelGeometry, storage: LevelStorage, voxelizer: Voxelizer,
                 mode: str, bias_voxels: float, movers: LevelMovers) -> None:
        self.scene, self.geo, self.store, self.voxelizer, self.movers = scene, geometry, storage, voxelizer, movers
        self.mode, self.bias_voxels = mode, bias_voxels
        levels = geometry.levels
        # Geometry bounds: static once, dynamic objects per frame (levels/boxes outside them draw nothing).
        self.static_box = parts_bounds(scene.scene.parts)
        self.local_boxes = [parts_bounds(o.parts) for o in scene.scene.dynamic_objects]
        # State kept between frames.
        self.empty = [False] * levels  # level known to hold only empty voxels
        self.dynamic_state: dict[int, tuple[float, np.ndarray, np.ndarray]] = {}  # object -> (time, lo, hi)
        # Moving objects re-inject (and re-filter) their region per voxel; False: whole levels, as a light
        # change does (the oracle tests/test_clipmap_dynamic.py compares a moving camera's update with).
        self.use_region = True
        # Levels whose moving objects go through records (vbct/structures/clipmap/movers.py), decided once.
        recordable = [bool(self.local_boxes) and max(self._sides(k, 0.0)) <= MAX_RECORD_SIDE for k in range(levels)]
        # The records' raster tiles, balanced over two (movers.record_tiles): llvmpipe shades them at once.
        self.tiles = record_tiles([sum(p.triangle_count for p in o.parts) for o in scene.scene.dynamic_objects],
                                  recordable)
        self.replay = [mode != "full" and r for r in recordable]
        # Where an update records objects, a full rebuild draws each in its record's tile too (the same raster
        # arithmetic: its sums equal an update's, bit for bit, with the objects spread over the tiles).
        self.tiled = [mode == "full" and r for r in recordable]

    def _sides(self, k: int, time: float) -> list[int]:
        return [record_side(o, b, time, self.geo.level_voxel(k), self.geo.n)
                for o, b in zip(self.scene.scene.dynamic_objects, self.local_boxes, strict=True)]

    # --- voxelize -----------------------------------------------------------------------------------
    def voxelize(self, frame: Frame) -> bool:
        """Move the windows to the eye and re-voxelize what the move exposes and what moving objects touch
        (the clipmap compares each object's pose with the one it last voxelized, per structure)."""
        self._reset_counters()
        full = self.mode == "full" or self.geo.origins[0] is None
        time = frame.time
        objects = range(len(self.local_boxes))
        now = {i: object_world_bounds(self.scene.scene.dynamic_objects[i], time, self.local_boxes[i])
               for i in objects}
        moved = [] if full else [i for i in objects if self.dynamic_state.get(i, (None,))[0] != time]
        geo = (np.min([self.static_box[0], *(b[0] for b in now.values())], axis=0),
               np.max([self.static_box[1], *(b[1] for b in now.values())], axis=0))
        old = self.geo.move_to(frame.eye)
        boxes: list[tuple[Box, ...]] = []
        moving: list[tuple[Box, ...]] = []  # per level, the moving objects' boxes
        skip: list[bool] = []
        jobs: list[LevelJob] = []
        ran = False
        for k in range(self.geo.levels):
            level = exposed_boxes(old[k], self.geo.origins[k], self.geo.n, full)  # type: ignore[arg-type]
            mine: list[Box] = []
            for i in moved if whole(self.geo.n) not in level else ():  # (a whole level holds the boxes)
                _, plo, phi = self.dynamic_state[i]  # old and new place, re-voxelized with everything in them
                mine += object_boxes(self.geo.lattice(k), self.geo.n, (plo, phi), now[i])
            has_geometry = _overlaps(*self.geo.world_bounds(k), geo)
            # A level with no geometry whose voxels are already all empty stays so: nothing to do.
            skip.append(not has_geometry and self.empty[k])
            if skip[k]:
                level, mine = [], []
            self.empty[k] = not has_geometry  # after this frame's update the level holds exactly this
            if self.replay[k]:
                did = self._replay_level(k, level, bool(moved) and not skip[k], old[k], geo, time, now, jobs)
            else:
                did = self._revoxelize(k, level + mine, geo, time)
            ran |= did
            boxes.append(tuple(level + mine))
            moving.append(tuple(mine))
            self.store.counters_dirty[k] |= did
        self.movers.update(jobs, self.tiles)  # every level's records drawn together: both raster tiles busy
        for i in objects:
            self.dynamic_state[i] = (time, *now[i])
        reinject = tuple(() if k == 0 or full or skip[k] else
                         tuple(inner_exits(old[k - 1], self.geo.origins[k - 1], old[k],  # type: ignore[arg-type]
                                           self.geo.origins[k], self.geo.n))  # type: ignore[arg-type]
                         for k in range(self.geo.levels))
        frame.write("voxel_sums", ClipmapUpdate(tuple(boxes), reinject=reinject, skip=tuple(skip),
                                                objects=tuple(moving)))
        return ran

    def _reset_counters(self) -> None:
        for k in range(self.geo.levels):
            if self.store.counters_dirty[k]:
                self.store.counters[k].reset()
                self.store.counters_dirty[k] = False

    def _replay_level(self, k: int, level: list[Box], moved: bool, old: np.ndarray | None, geo: Bounds,
                      time: float, now: dict[int, Bounds], jobs: list[LevelJob]) -> bool:
        """A replay level: the exposed boxes from the static geometry alone; if the window or an object moved,
        its movers' job (every object re-recorded and replayed, vbct/structures/clipmap/movers.py) into ``jobs``."""
        ran = self._revoxelize(k, level, geo, time, dynamic=False)
        if not (level or moved):
            return ran
        jobs.append(self._mover_job(k, level, old, time, now))
        return True

    def _mover_job(self, k: int, level: list[Box], old: np.ndarray | None, time: float,
                   now: dict[int, Bounds]) -> LevelJob:
        """Replay level k's movers this frame: every object's box in this frame's window, the box it kept."""
        n, new = self.geo.n, self.geo.origins[k]
        assert new is not None
        kept = None
        if old is not None and whole(n) not in level:
            inter = box_intersect(window(old, n), window(new, n))
            kept = None if inter is None else shift_box(inter, new)
        lattice = self.geo.lattice(k)
        return LevelJob(k, lattice, np.asarray(new, np.int64), kept,
                        [lattice_box(lattice, *now[i], n) for i in sorted(now)], self._sides(k, time), time,
                        self.store.counters[k])

    def _revoxelize(self, k: int, boxes: list[Box], geo: Bounds, time: float, dynamic: bool = True) -> bool:
        """Clear each box's sums and voxelize the geometry in it (boxes outside the geometry stay clear;
        ``dynamic`` False: the static geometry alone, at a replay level)."""
        lat = self.geo.lattice(k)
        for j, box in enumerate(boxes):
            self.store.accumulators[k].clear_lattice_box(lat, box[0], box[1])
            blo = lat.origin + np.asarray(box[0]) * lat.voxel_size
            bhi = lat.origin + np.asarray(box[1]) * lat.voxel_size
            if not _overlaps(blo, bhi, geo):
                continue
            tiled = dynamic and self.tiled[k]
            draws = [(None, static_tile(k))] + ([(i, t) for i, t in enumerate(self.tiles[k])] if tiled else [])
            for only, tile in draws:
                self.voxelizer.run(lat, "accumulate", self.store.counters[k], accumulators=self.store.accumulators[k],
                                   time=time, clip_min=box[0], clip_max=box[1], exact_clip=True,
                                   dynamic=dynamic and not tiled, static=only is None, only_dynamic=only, tile=tile,
                                   barrier=False)
            if j < len(boxes) - 1:  # the next box's clear may overlap this one; the level's last draw goes on
                self.voxelizer.gpu.ctx.memory_barrier()  # in the scene with the next levels' (the movers' barrier)
        return bool(boxes)

    # --- resolve and inject ---------------------------------------------------------------------------
    def resolve(self, frame: Frame) -> bool:
        update: ClipmapUpdate = frame.read("voxel_sums")
        for k, boxes in enumerate(update.levels):
            for box in disjoint(boxes):  # an object's old and new box, a slab, may overlap: each voxel once
                self.store.shading[k].resolve(self.geo.lattice(k), self.store.counters[k], box[0], box[1])
        if update:
            for k, boxes in enumerate(update.levels):
                if boxes:
                    check_accumulator_overflow(self.store.counters[k].read(),
                                               f"clipmap level {k} ({self.geo.n}^3) voxelization")
        frame.write("voxel_attributes", update)
        return bool(update)

    def inject(self, frame: Frame) -> bool:
        """Radiance where voxels changed: the re-voxelized boxes and inner exits; every voxel when a light
        changed (or the first frame); after objects moved, the slabs and exits whole and, per level, the
        voxels of the objects' boxes and shadow volumes (plan.changed_region) through the region mask."""
        update: ClipmapUpdate = frame.read("voxel_attributes")
        n, levels = self.geo.n, self.geo.levels
        todo = [list(boxes) + list(extra) for boxes, extra in zip(update.levels, update.reinject, strict=True)]
        regions: list[Any] = [None] * levels
        if frame.read("shadows_changed"):
            inv = frame.read("shadow_invalidation")
            if inv.everything or not self.use_region:
                todo = [[] if skip else [whole(n)] for skip in update.skip]
            else:
                todo = [[] if skip else update.unmasked(k) for k, skip in enumerate(update.skip)]
                regions = [None if skip or whole(n) in todo[k] else
                           changed_region(self.geo.lattice(k), n, inv, update.objects[k], todo[k],
                                          self.geo.inner_box(k)) for k, skip in enumerate(update.skip)]
        shadows: Any = frame.read("shadow_maps")
        for k in range(levels):
            lattice = self.geo.lattice(k)
            frame_k = self.geo.inject_frame(k) if todo[k] or regions[k] is not None else None
            for box in self._outside_inner(k, todo[k]):
                self.store.inject(k, lattice, self.store.counters[k], shadows, box, self.bias_voxels, frame=frame_k)
            if regions[k] is not None:
                self.store.inject(k, lattice, self.store.counters[k], shadows, regions[k].box, self.bias_voxels,
                                  regions[k], frame=frame_k)
            self.store.counters_dirty[k] |= bool(todo[k]) or regions[k] is not None
        injected = LevelBoxes(tuple(tuple(boxes) for boxes in todo), tuple(regions))
        frame.write("voxel_radiance", injected)
        return bool(injected)

    def _outside_inner(self, k: int, boxes: list[Box]) -> list[Box]:
        """The boxes less level k's inner region: the filter pass overwrites every injected box's inner voxels
        with the downsample of level k-1 (plan.downsample_boxes covers them: the published boxes stay whole),
        so injecting them was wasted (a jumped level: 1/8 of its voxels; Sponza's bench: 10-16 % of a slab)."""
        inner = self.geo.inner_box(k) if k else None
        if inner is None:
            return boxes
        return [piece for box in boxes for piece in box_difference(box, inner)]
