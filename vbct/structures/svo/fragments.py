"""SVO stage 1, ``svo_voxel_list``: the voxel fragment lists (the shared voxelizer, shaders/voxelize.*).

The voxelizer's ``count`` mode sizes each list exactly, then ``append`` fills it (uvec4 per fragment,
positions packed 10 bits per axis: at most 1024^3 leaves). llvmpipe caps one SSBO binding at 128 MiB (8 Mi
fragments): past that the lattice is cut into x slabs (counted, bisected until each fits) and each slab gets
its own list; every later stage loops over the lists. The static geometry's lists are built once, the
dynamic objects' lists again whenever they moved.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import moderngl

from vbct.errors import VbctError
from vbct.passes.base import Frame
from vbct.passes.voxelize import Lattice, Voxelizer
from vbct.structures.lattice import Box, Counters, whole
from vbct.structures.svo.kernels import FRAGMENT_BYTES, MEM_PREFIX, SvoKernels


@dataclass
class FragmentList:
    buffer: moderngl.Buffer
    nodes: moderngl.Buffer | None  # per fragment: its node at the last level flagged (the node build's)
    count: int
    box: Box
    name: str = ""  # its GpuMemory name
    stride: int = 1  # uvec4 per record: 1, or FOLDED_STRIDE for folded static leaves (vbct/structures/svo/fold.py)


@dataclass(frozen=True)
class FragmentSet:
    """What ``svo_voxel_list`` publishes: every current list, and whether any was (re)built this frame."""

    lists: tuple[FragmentList, ...]
    rebuilt: bool = False

    def __bool__(self) -> bool:
        return self.rebuilt


class FragmentLists:
    def __init__(self, kernels: SvoKernels, voxelizer: Voxelizer, lattice: Lattice, counters: Counters,
                 max_list_bytes: int, has_dynamic: bool) -> None:
        self.k, self.voxelizer, self.lattice, self.counters = kernels, voxelizer, lattice, counters
        self.max_list_bytes, self.has_dynamic = max_list_bytes, has_dynamic
        self.static_lists: list[FragmentList] = []  # voxelized once
        self.dynamic_lists: list[FragmentList] = []  # voxelized again whenever the dynamic objects moved
        self.built_time: float | None = None
        self.work: dict[str, int] = {}
        # Directional voxels: folds the static lists into one record per leaf once built (svo/fold.py).
        self.fold: Callable[[list[FragmentList]], list[FragmentList]] | None = None

    @property
    def lists(self) -> list[FragmentList]:
        return self.static_lists + self.dynamic_lists

    def execute(self, frame: Frame) -> bool:
        moved = bool(frame.read("scene_motion").moved)
        rebuild = self.built_time is None or moved
        if rebuild:
            self.build(frame.time)
            self.built_time = frame.time
        frame.write("svo_fragments", FragmentSet(tuple(self.lists), rebuild))
        return rebuild

    def build(self, time: float) -> list[FragmentList]:
        """What did not move is not re-voxelized: static lists once, the dynamic objects' lists again."""
        if self.built_time is None or not self.static_lists:
            self.release()
            self.static_lists = self._build_lists(time, static=True, dynamic=False, tag="s")
            if self.fold is not None and self.has_dynamic:  # a static scene builds its octree once: nothing to fold
                self.static_lists = self.fold(self.static_lists)
        if self.has_dynamic and not self._append_again(time):
            self.release(self.dynamic_lists)
            self.dynamic_lists = self._build_lists(time, static=False, dynamic=True, tag="d", slack=True)
        self.work["fragments"] = sum(f.count for f in self.lists)
        self.work["fragment_lists"] = len(self.lists)
        return self.lists

    def release(self, lists: list[FragmentList] | None = None) -> None:
        """Free fragment lists (all by default) and every per-fragment node buffer (the node build remakes them)."""
        mem = self.k.gpu.memory
        for f in self.lists if lists is None else lists:
            mem.release(f.name)
        self.release_nodes()
        if lists is None:
            self.static_lists, self.dynamic_lists = [], []

    def release_nodes(self) -> None:
        """Free every per-fragment node buffer (the node build remakes them)."""
        for name in [n for n in self.k.names() if n.startswith("fragment_nodes")]:
            self.k.release(name)
        for f in self.lists:
            f.nodes = None

    def _count(self, time: float, box: Box, static: bool, dynamic: bool) -> int:
        self.counters.reset()
        self.voxelizer.run(self.lattice, "count", self.counters, time=time, clip_min=box[0], clip_max=box[1],
                           static=static, dynamic=dynamic)
        return int(self.counters.read()[0])

    def _slabs(self, time: float, static: bool, dynamic: bool) -> list[tuple[Box, int]]:
        """x slabs of the lattice and their fragment counts, bisected until each list fits one binding."""
        cap = self.max_list_bytes // FRAGMENT_BYTES
        n = self.k.n
        pending = [(whole(n), self._count(time, whole(n), static, dynamic))]
        boxes: list[tuple[Box, int]] = []
        while pending:
            box, count = pending.pop()
            if count <= cap:
                boxes.append((box, count))
                continue
            x0, x1 = box[0][0], box[1][0]
            if x1 - x0 <= 1:
                raise VbctError(f"SVO {n}^3: one slab of the lattice holds {count:,} voxel fragments, more than the "
                                f"{cap:,} that fit one {self.max_list_bytes / 2**20:g} MiB storage binding; "
                                f"use a smaller --voxels or --coverage binary")
            xm = (x0 + x1) // 2
            for a, b in ((x0, xm), (xm, x1)):
                sub: Box = ((a, 0, 0), (b, n, n))
                pending.append((sub, self._count(time, sub, static, dynamic)))
        boxes.sort(key=lambda bc: bc[0][0][0])
        return boxes

    def _append_again(self, time: float) -> bool:
        """The dynamic objects appended straight into last frame's one dynamic list, when they fit its room (no
        count pass: one raster of the movers instead of two); False: they must be counted and sized again."""
        if len(self.dynamic_lists) != 1 or self.built_time is None:
            return False
        f = self.dynamic_lists[0]
        room = f.buffer.size // FRAGMENT_BYTES
        self.counters.reset()
        self.voxelizer.run(self.lattice, "append", self.counters, time=time, fragment_list=f.buffer, capacity=room,
                           clip_min=f.box[0], clip_max=f.box[1], static=False, dynamic=True)
        c = self.counters.read()
        if c[2] or int(c[3]) > room:
            return False
        f.count = int(c[3])
        return True

    def _build_lists(self, time: float, static: bool, dynamic: bool, tag: str,
                     slack: bool = False) -> list[FragmentList]:
        """Count, then append into exactly sized lists (``slack``: with a quarter more room, which the next
        frames append into while the objects fit: ``_append_again``)."""
        lists = []
        for i, (box, count) in enumerate(self._slabs(time, static, dynamic)):
            name = f"fragments_{tag}{i}"
            room = count + count // 4 + 1024 if slack else count
            if room * FRAGMENT_BYTES > self.max_list_bytes:
                room = count
            buf = self.k.buffer(name, room * FRAGMENT_BYTES)
            if count:
                self.counters.reset()
                self.voxelizer.run(self.lattice, "append", self.counters, time=time, fragment_list=buf,
                                   capacity=count, clip_min=box[0], clip_max=box[1], static=static, dynamic=dynamic)
                c = self.counters.read()
                if c[2] or int(c[3]) != count:
                    raise VbctError(f"SVO voxel list: the append pass produced {int(c[3]):,} fragments where the "
                                    f"count pass found {count:,} (non-deterministic rasterization?)")
            lists.append(FragmentList(buf, None, count, box, MEM_PREFIX + name))
        return lists
