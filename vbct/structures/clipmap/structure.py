"""The clipmap structure: its level geometry, storage, update and filter stages wired into passes, its
sampler binding, statistics and read-backs."""

from __future__ import annotations

from typing import Any

import moderngl
import numpy as np

from vbct.errors import VbctError
from vbct.gl import Gpu
from vbct.gpu_scene import GpuScene, set_uniforms
from vbct.passes.base import RenderPass
from vbct.passes.voxelize import Lattice, Voxelizer
from vbct.structures.base import StructurePass, VoxelStructure, relative_origin
from vbct.structures.clipmap.filtering import LevelFilter
from vbct.structures.clipmap.geometry import LevelGeometry
from vbct.structures.clipmap.movers import LevelMovers
from vbct.structures.clipmap.storage import LevelStorage
from vbct.structures.clipmap.update import ClipmapUpdater
from vbct.structures.lattice import Box, Counters, VoxelAccumulators
from vbct.units import Units


class ClipmapStructure(VoxelStructure):
    name = "clipmap"
    sampler_glsl = "structures/clipmap.glsl"

    def __init__(self, gpu: Gpu, scene: GpuScene, settings: Any) -> None:
        super().__init__(gpu, scene, settings)
        cfg = self.config  # ClipmapSettings: N a power of two from 16 to 512, 1 to 8 levels
        self.n, self.levels, self.mode = int(cfg.voxels), int(cfg.levels), str(cfg.update)
        self.geometry = LevelGeometry(scene.scene, self.n, self.levels, cfg.extent, cfg.anchor)
        self.geometry.anchor = self.geometry.anchor + cfg.lattice_shift(self.geometry.voxel0)
        self.band = float(cfg.blend_voxels)
        self.model, self.coverage = str(cfg.model()), str(cfg.coverage_used())
        if self.model not in ("isotropic", "directional"):
            raise VbctError(f"clipmap: --voxel-model {self.model} is not supported (isotropic or directional; "
                            f"crassin is dense only)")
        self.faces = self.model == "directional"
        self.store = LevelStorage(gpu, scene, self.name, self.n, self.levels, self.coverage, faces=self.faces)
        self.radiance_scale = self.store.radiance_scale
        voxelizer = Voxelizer(gpu, scene, self.coverage, directional=self.faces)
        movers = LevelMovers(gpu, self.name, self.store.prefix, voxelizer, self.store.accumulators)
        self.updater = ClipmapUpdater(scene, self.geometry, self.store, voxelizer,
                                      self.mode, float(cfg.inject_bias_voxels), movers)
        self.filters = LevelFilter(gpu, self.geometry, self.store, self)

    # --- geometry of the levels (LevelGeometry) -------------------------------------------------------
    @property
    def voxel0(self) -> float:
        return self.geometry.voxel0

    @property
    def anchor(self) -> np.ndarray:
        return self.geometry.anchor

    @property
    def origins(self) -> list[np.ndarray | None]:
        return self.geometry.origins

    def level_voxel(self, k: int) -> float:
        return self.geometry.level_voxel(k)

    def lattice(self, k: int, origin: np.ndarray | None = None) -> Lattice:
        return self.geometry.lattice(k, origin)

    def inner_box(self, k: int) -> Box | None:
        return self.geometry.inner_box(k)

    # --- storage (LevelStorage) -----------------------------------------------------------------------
    @property
    def accumulators(self) -> list[VoxelAccumulators]:
        return self.store.accumulators

    @property
    def counters(self) -> list[Counters]:
        return self.store.counters

    @property
    def radiance(self) -> list[moderngl.Texture3D]:
        return self.store.radiance

    @property
    def atlas(self) -> moderngl.Texture3D:
        return self.store.atlas

    # --- interface ----------------------------------------------------------------------------------
    def passes(self) -> list[RenderPass]:
        up, f = self.updater, self.filters
        return [StructurePass(self, "voxelize", up.voxelize, writes=("voxel_sums",)),
                StructurePass(self, "resolve", up.resolve, reads=("voxel_sums",), writes=("voxel_attributes",)),
                StructurePass(self, "inject", up.inject, reads=("voxel_attributes", "shadow_maps", "shadows_changed",
                                                                   "shadow_invalidation"), writes=("voxel_radiance",)),
                StructurePass(self, "filter", f.filter, reads=("voxel_radiance",), writes=("voxel_levels",)),
                StructurePass(self, "borders", f.borders, reads=("voxel_levels",), writes=("voxels",))]

    def glsl_defines(self) -> dict[str, object]:
        return {"CLIP_LEVELS": self.levels, **({"CLIP_FACES": 1} if self.faces else {})}

    def bind(self, program: moderngl.Program | moderngl.ComputeShader, units: Units,
             origin: np.ndarray | None = None) -> None:
        origins, wraps = np.zeros((self.levels, 3), "f4"), np.zeros((self.levels, 3), "f4")
        for k in range(self.levels):
            if self.origins[k] is not None:
                origins[k] = relative_origin(self.lattice(k).origin, origin)
                wraps[k] = (self.origins[k] % self.n) / self.n  # type: ignore[operator]
        unit = units.texture()
        self.store.atlas.use(unit)
        self.store.sampler.use(unit)
        set_uniforms(program, u_clip_atlas=unit, u_clip_origin=origins, u_clip_wrap=wraps,
                     u_clip_voxel0=float(self.voxel0), u_clip_n=float(self.n), u_clip_band=float(self.band))

    def voxel_size(self) -> float:
        return float(self.voxel0)

    def trace_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        top = self.levels - 1
        if self.origins[top] is None:
            return self.scene.scene.bounds()
        return self.geometry.world_bounds(top)

    def stats(self) -> dict[str, Any]:
        counts = self.read_counters()
        levels = []
        for k in range(self.levels):
            lat = self.lattice(k) if self.origins[k] is not None else None
            levels.append({"voxel_size": self.level_voxel(k), "extent": self.level_voxel(k) * self.n,
                           "origin": None if lat is None else [float(x) for x in lat.origin],
                           "fragments": int(counts[k, 0]), "fs_invocations": int(counts[k, 1]),
                           "voxels_resolved": int(counts[k, 4]), "voxels_injected": int(counts[k, 6]),
                           "voxels_filtered": int(self.filters.filtered[k]), "empty": bool(self.updater.empty[k])})
        storage = ("wrap-bordered RGBA16F face atlas (6 faces per level, toroidal)" if self.faces else
                   "toroidal RGBA16F texture per level + wrap-bordered atlas")
        return {"voxels": self.n, "levels": self.levels, "update": self.mode, "coverage": self.coverage,
                "voxel_model": self.model, "voxel_size": self.voxel_size(), "storage": storage,
                "updated_voxels": int(counts[:, 4].sum()), "per_level": levels}

    # --- read-back for tests and tools (lattice order) -------------------------------------------------
    def _wrap(self, k: int) -> list[int]:
        o = self.origins[k]
        assert o is not None
        return [int(x) % self.n for x in o]

    def read_counters(self) -> np.ndarray:
        """(levels, 8) GPU counter words of this frame's work per level (see lattice.Counters)."""
        return self.store.read_counters()

    def read_level(self, k: int, raw: bool = False) -> np.ndarray:
        """Level k radiance as (N, N, N, 4) [x, y, z] in lattice order; unscaled float32 unless ``raw`` (fp16
        as stored, scaled)."""
        return self.store.read_level(k, self._wrap(k), raw)

    def read_faces(self, k: int, raw: bool = False) -> np.ndarray:
        """Directional voxels: level k as (6, N, N, N, 4) [face, x, y, z] in lattice order, face f = +x -x +y -y
        +z -z."""
        return self.store.read_faces(k, self._wrap(k), raw)

    def read_attribute(self, k: int, which: str = "albedo") -> np.ndarray:
        return self.store.read_attribute(k, self._wrap(k), which)

    def read_accumulator(self, k: int, channel: int) -> np.ndarray:
        return self.store.read_accumulator(k, self._wrap(k), channel)
