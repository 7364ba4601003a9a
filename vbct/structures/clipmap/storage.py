"""Clipmap storage: per level one RGBA16F N^3 radiance texture, toroidal (global voxel g at texel g mod N),
written one level at a time (the 8-image-unit minimum does not constrain the writers), with the integer sums
(VoxelAccumulators) and resolved attributes (VoxelShading), toroidal the same way, so a level is updated where
it changed only. Sampling: a shared atlas of all levels, each an (N+2)^3 block whose one-texel border holds
the wrapped neighbours (vbct/structures/clipmap/filtering.py keeps it up to date).

Directional voxels (``faces``): the per-face sums (VoxelAccumulators directional) are injected straight into a
face atlas, each level's six faces as (N+2)^3 blocks at (f % 3, f // 3, k) blocks (common/voxel_faces.glsl),
interior texel 1 + (g mod N): the atlas is the storage (no per-level copies of six faces: 6 (N+2)^3 per
level against the isotropic N^3 + (N+2)^3), and the filter pass only refreshes its wrap borders.

Directional injection runs in two passes (vbct/passes/voxel_faces.py ``compact``): the voxels holding fragments
are listed, then lit 64 to a workgroup; one list serves every level in turn, as does one r8ui region mask
(vbct/structures/region.py): injection and the inner-region
downsample of a level over its changed region (moving objects) upload it just before their dispatch."""

from __future__ import annotations

import itertools
from typing import Any

import moderngl
import numpy as np

from vbct.errors import VbctError
from vbct.gl import Gpu
from vbct.gl_limits import supported_3d_texture_size
from vbct.gpu_scene import GpuScene
from vbct.passes.voxel_faces import FACE_BLOCKS, FaceShading, face_block
from vbct.passes.voxelize import InjectFrame, Lattice, VoxelShading, scene_has_injected_emission
from vbct.structures.lattice import Box, Counters, VoxelAccumulators, read_volume, unscaled_radiance, unwrap
from vbct.structures.region import Region, RegionMask

_uid = itertools.count()
LIST_ENTRIES = 64 ** 3  # the injection list's capacity: at least one 512^2 slab


class LevelStorage:
    def __init__(self, gpu: Gpu, scene: GpuScene, group: str, n: int, levels: int, coverage: str,
                 faces: bool = False) -> None:
        self.n, self.levels, self.faces = n, levels, faces
        self.block = n + 2  # one level's (face) block side in the atlas: N and its two wrap borders
        depth = levels * self.block  # the sampling atlas stacks the levels: checked before anything is allocated
        blocks = FACE_BLOCKS if faces else (1, 1, 1)
        dims = (self.block * blocks[0], self.block * blocks[1], depth)
        max_3d = supported_3d_texture_size(gpu.caps.max_3d_texture_size)
        if max(dims) > max_3d:
            raise VbctError(f"clipmap {n}^3 x {levels}: the levels' sampling atlas would be {dims[0]} x {dims[1]} x "
                            f"{dims[2]} texels, over the 3D texture limit of {max_3d} (vbct/gl_limits.py); "
                            f"use fewer --levels or a smaller --voxels")
        prefix = f"{group}{next(_uid)}_"
        self.prefix = prefix  # every allocation of this storage is named with it (memory accounting)
        size = (n, n, n)
        emission = scene_has_injected_emission(scene)
        self.counters: list[Counters] = []
        self.accumulators: list[VoxelAccumulators] = []
        self.shading: list[VoxelShading | FaceShading] = []
        self.radiance: list[moderngl.Texture3D] = []  # isotropic only: per-level toroidal storage
        # Directional injection in two passes (voxel_inject_faces.comp INJECT_LIST): one list serves every level,
        # since levels inject one after another; 1 MiB at most (FaceShading splits bigger boxes into z slabs).
        entries = min(n ** 3, LIST_ENTRIES)
        inject_list = gpu.memory.buffer(group, f"{prefix}inject_list", reserve=4 * (1 + entries)) if faces else None
        for k in range(levels):
            p = f"{prefix}L{k}_"
            self.counters.append(Counters(gpu, group, f"{p}counters"))
            acc = VoxelAccumulators(gpu, group, size, emission, prefix=p, directional=faces)
            self.accumulators.append(acc)
            if faces:
                self.shading.append(FaceShading(gpu, scene, coverage, acc, region_mask=True, compact=inject_list))
            else:
                self.shading.append(VoxelShading(gpu, scene, group, size, coverage, acc, prefix=p, region_mask=True))
                self.radiance.append(gpu.memory.texture3d(group, f"{p}radiance", size, 4, "f2"))
        # What the cone tracer samples: every level with wrap borders in one atlas texture (isotropic: copied from
        # the storage by clipmap_atlas.comp), so one sampler serves all levels.
        self.atlas = gpu.memory.texture3d(group, f"{prefix}radiance_{'faces' if faces else 'atlas'}", dims, 4, "f2")
        self.sampler = gpu.memory.sampler(group, filter=(moderngl.LINEAR, moderngl.LINEAR), repeat_x=False,
                                          repeat_y=False, repeat_z=False)
        self.radiance_scale = self.shading[0].radiance_scale
        self.region_mask = RegionMask(gpu, group, n, name=f"{prefix}region_mask")
        self.counters_dirty = [True] * levels  # a level's counters hold this frame's work: reset them next frame

    def use_region(self, program: object, region: Region | None) -> None:
        """Bind the region mask for ``program``, uploaded with ``region`` (None: every voxel of the box)."""
        if region is not None:
            self.region_mask.upload(region)
        self.region_mask.bind(program, region is not None)

    def inject(self, k: int, lattice: Lattice, counters: Counters, shadows: object, box: Box,
               bias_voxels: float, region: Region | None = None, frame: InjectFrame | None = None) -> None:
        """Radiance of level k's voxels in the lattice box (only ``region``'s, when given; its box is ``box``):
        into its storage texture, or (faces) into the interior of its six face blocks of the atlas; positions
        in ``frame`` (the level's fixed reference, LevelGeometry.inject_frame)."""
        shading = self.shading[k]

        def prepare(prog: moderngl.ComputeShader) -> None:
            self.use_region(prog, region)

        if isinstance(shading, FaceShading):
            shading.inject(lattice, counters, shadows, self.atlas, box[0], box[1], face_stride=self.block,
                           out_offset=(1, 1, 1 + k * self.block), bias_voxels=bias_voxels, prepare=prepare,
                           frame=frame)
        else:
            shading.inject(lattice, counters, shadows, self.radiance[k], box[0], box[1], bias_voxels=bias_voxels,
                           prepare=prepare, frame=frame)

    # --- read-back for tests and tools (lattice order: voxel v of the level's window at index v) ----------
    def read_counters(self) -> np.ndarray:
        """(levels, 8) GPU counter words of this frame's work per level (see lattice.Counters)."""
        return np.stack([c.read() for c in self.counters])

    def read_level(self, k: int, wrap: Any, raw: bool = False) -> np.ndarray:
        """Level k radiance as (N, N, N, 4) [x, y, z]; unscaled float32 unless ``raw`` (fp16 as stored, scaled);
        directional voxels: the mean of the six faces (read_faces has each)."""
        if self.faces:
            return self.read_faces(k, wrap, raw).mean(axis=0)
        arr = unwrap(read_volume(self.radiance[k], (self.n,) * 3, 4, "f2"), wrap)
        return arr.copy() if raw else unscaled_radiance(arr, self.radiance_scale)

    def read_faces(self, k: int, wrap: Any, raw: bool = False) -> np.ndarray:
        """Directional voxels: level k as (6, N, N, N, 4) [face, x, y, z], face f = +x -x +y -y +z -z."""
        atlas = read_volume(self.atlas, self.atlas.size, 4, "f2")
        b, n = self.block, self.n
        out = np.stack([unwrap(atlas[bx * b + 1:bx * b + 1 + n, by * b + 1:by * b + 1 + n, k * b + 1:k * b + 1 + n],
                               wrap) for bx, by, _ in map(face_block, range(6))])
        return out.astype(np.float32) if raw else unscaled_radiance(out, self.radiance_scale)

    def read_attribute(self, k: int, wrap: Any, which: str = "albedo") -> np.ndarray:
        shading = self.shading[k]
        if not isinstance(shading, VoxelShading):
            raise VbctError("clipmap: directional voxels keep no resolved attributes (their sums are injected)")
        tex = shading.albedo if which == "albedo" else shading.normal
        n = self.n
        return unwrap(np.frombuffer(tex.read(), np.uint8).reshape(n, n, n, 4).transpose(2, 1, 0, 3), wrap).copy()

    def read_accumulator(self, k: int, wrap: Any, channel: int) -> np.ndarray:
        return self.accumulators[k].read_lattice_channel(channel, wrap)
