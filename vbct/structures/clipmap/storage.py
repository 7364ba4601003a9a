"""Clipmap storage: per level one RGBA16F N^3 radiance texture, toroidal (global voxel g at texel g mod N),
written one level at a time (the 8-image-unit minimum does not constrain the writers), with the integer sums
(VoxelAccumulators) and resolved attributes (VoxelShading), toroidal the same way, so a level is updated where
it changed only. Sampling: a shared atlas of all levels, each an (N+2)^3 block whose one-texel border holds
the wrapped neighbours (vbct/structures/clipmap/filtering.py keeps it up to date)."""

from __future__ import annotations

import itertools
from typing import Any

import moderngl
import numpy as np

from vbct.errors import VbctError
from vbct.gl import Gpu
from vbct.gl_limits import supported_3d_texture_size
from vbct.gpu_scene import GpuScene
from vbct.passes.voxelize import VoxelShading, scene_has_injected_emission
from vbct.structures.lattice import Counters, VoxelAccumulators, read_volume, unscaled_radiance, unwrap

_uid = itertools.count()


class LevelStorage:
    def __init__(self, gpu: Gpu, scene: GpuScene, group: str, n: int, levels: int, coverage: str) -> None:
        self.n, self.levels = n, levels
        depth = levels * (n + 2)  # the sampling atlas stacks the levels: checked before anything is allocated
        max_3d = supported_3d_texture_size(gpu.caps.max_3d_texture_size)
        if depth > max_3d:
            raise VbctError(f"clipmap {n}^3 x {levels}: the levels' sampling atlas would be {depth} texels deep, over "
                            f"the 3D texture limit of {max_3d} (vbct/gl_limits.py); use fewer --levels or "
                            f"a smaller --voxels")
        prefix = f"{group}{next(_uid)}_"
        size = (n, n, n)
        emission = scene_has_injected_emission(scene)
        self.counters: list[Counters] = []
        self.accumulators: list[VoxelAccumulators] = []
        self.shading: list[VoxelShading] = []
        self.radiance: list[moderngl.Texture3D] = []
        for k in range(levels):
            p = f"{prefix}L{k}_"
            self.counters.append(Counters(gpu, group, f"{p}counters"))
            acc = VoxelAccumulators(gpu, group, size, emission, prefix=p)
            self.accumulators.append(acc)
            self.shading.append(VoxelShading(gpu, scene, group, size, coverage, acc, prefix=p))
            self.radiance.append(gpu.memory.texture3d(group, f"{p}radiance", size, 4, "f2"))
        # What the cone tracer samples: every level's storage copied with wrap borders into one atlas
        # texture (clipmap_atlas.comp), so one sampler serves all levels.
        self.atlas = gpu.memory.texture3d(group, f"{prefix}radiance_atlas", (n + 2, n + 2, depth), 4, "f2")
        self.sampler = gpu.memory.sampler(group, filter=(moderngl.LINEAR, moderngl.LINEAR), repeat_x=False,
                                          repeat_y=False, repeat_z=False)
        self.radiance_scale = self.shading[0].radiance_scale

    # --- read-back for tests and tools (lattice order: voxel v of the level's window at index v) ----------
    def read_counters(self) -> np.ndarray:
        """(levels, 8) GPU counter words of this frame's work per level (see lattice.Counters)."""
        return np.stack([c.read() for c in self.counters])

    def read_level(self, k: int, wrap: Any, raw: bool = False) -> np.ndarray:
        """Level k radiance as (N, N, N, 4) [x, y, z]; unscaled float32 unless ``raw`` (fp16 as stored, scaled)."""
        arr = unwrap(read_volume(self.radiance[k], (self.n,) * 3, 4, "f2"), wrap)
        return arr.copy() if raw else unscaled_radiance(arr, self.radiance_scale)

    def read_attribute(self, k: int, wrap: Any, which: str = "albedo") -> np.ndarray:
        tex = self.shading[k].albedo if which == "albedo" else self.shading[k].normal
        n = self.n
        return unwrap(np.frombuffer(tex.read(), np.uint8).reshape(n, n, n, 4).transpose(2, 1, 0, 3), wrap).copy()

    def read_accumulator(self, k: int, wrap: Any, channel: int) -> np.ndarray:
        return self.accumulators[k].read_lattice_channel(channel, wrap)
