"""Clipmap passes ``filter`` (each level's inner region -- the voxels level k-1 also covers -- becomes the 2x
downsample of level k-1 where that changed, ``clipmap_downsample.comp``; as in Panteleev: where levels overlap
they agree like mip levels, so blending between them shows no seam) and ``borders`` (what changed, copied into
the sampling atlas with the wrap borders those storage texels feed, ``clipmap_atlas.comp``).

Measured why an atlas: with one sampler per level, the tracer's choice of level in divergent code made
llvmpipe fetch from every level it switches over -- 759 ms against 222 ms for the atlas (atrium, 320x180,
64^3 x 6). Per-level REPEAT textures need no copy (the first version); the atlas costs a copy of what changed
and (N+2)^3/N^3 of the radiance memory again.

After objects moved, a level's changed voxels are boxes and a per-voxel region (plan.LevelBoxes.regions); the
downsample then covers, besides the boxes, the parents of the finer level's changed region through the region
mask (plan.coarser_region), and the atlas copy that region's bounding box (a copy of unchanged texels writes
what is there). The GPU counts the voxels filtered (counters[7]).
"""

from __future__ import annotations

from typing import Any

from vbct.gl import Gpu
from vbct.gpu_scene import set_uniforms
from vbct.passes.base import Frame
from vbct.structures.clipmap.geometry import LevelGeometry
from vbct.structures.clipmap.plan import LevelBoxes, atlas_boxes, coarser_region, downsample_boxes
from vbct.structures.clipmap.storage import LevelStorage
from vbct.structures.lattice import Box, box_volume
from vbct.structures.region import Region, region_union


class LevelFilter:
    def __init__(self, gpu: Gpu, geometry: LevelGeometry, storage: LevelStorage, structure: Any) -> None:
        self.gpu, self.geo, self.store, self.structure = gpu, geometry, storage, structure
        defines = {"FACES": 1} if storage.faces else {}
        self.downsample = gpu.shaders.compute("clipmap_downsample.comp", {**defines, "REGION_MASK": 1})
        self.atlas_program = gpu.shaders.compute("clipmap_atlas.comp", defines or None)
        self.filtered: list[int] = [0] * geometry.levels  # voxels filtered per level this frame (stats)

    def filter(self, frame: Frame) -> bool:
        injected: LevelBoxes = frame.read("voxel_radiance")
        levels = self.geo.levels
        self.filtered = [0] * levels
        filtered: list[list[Box]] = [[] for _ in range(levels)]
        regions: list[Region | None] = [None] * levels
        changed: list[Box] = list(injected.levels[0])
        changed_region = injected.region(0)
        for k in range(1, levels):
            inner = self.geo.inner_box(k)
            fine, own = self.geo.origins[k - 1], self.geo.origins[k]
            assert inner is not None and fine is not None and own is not None
            todo = downsample_boxes(changed, list(injected.levels[k]), fine, own, inner)
            regions[k] = coarser_region(changed_region, fine, own, inner, todo)
            if todo or regions[k] is not None:
                self._bind_levels(k)
                for b in todo:
                    self._downsample(k, b, None)
                    filtered[k].append(b)
                if regions[k] is not None:
                    self._downsample(k, regions[k].box, regions[k])  # type: ignore[union-attr]
                self.gpu.ctx.memory_barrier()
                self.store.counters_dirty[k] = True
            changed = list(injected.levels[k]) + todo
            changed_region = region_union(injected.region(k), regions[k])
        frame.write("voxel_levels", LevelBoxes(tuple(tuple(injected.levels[k]) + tuple(filtered[k])
                                                     for k in range(levels)),
                                               tuple(region_union(injected.region(k), regions[k])
                                                     for k in range(levels))))
        return any(filtered) or any(r is not None for r in regions)

    def _downsample(self, k: int, box: Box, region: Region | None) -> None:
        """Level k's voxels of ``box`` (only ``region``'s, when given) from level k-1 (bound: _bind_levels)."""
        # The shader needs global indices only mod N (N a power of two: (2g + c) mod N depends on g mod N
        # alone); the int64 index itself may be past int32 far from the world origin.
        n = self.geo.n
        self.store.counters[k].bind()
        self.store.use_region(self.downsample, region)
        set_uniforms(self.downsample, u_box_min=box[0], u_box_max=box[1],
                     u_dst_origin=tuple(int(x) % n for x in self.geo.origins[k]), u_n=n)  # type: ignore[union-attr]
        self.downsample.run(*(-(-(hi - lo) // 4) for lo, hi in zip(box[0], box[1], strict=True)))
        self.filtered[k] += box_volume(box) if region is None else region.voxels

    def _bind_levels(self, k: int) -> None:
        """Level k-1 as the downsample's source and level k as its target (faces: both in the atlas)."""
        if self.store.faces:
            self.store.atlas.bind_to_image(0, read=True, write=True)
            set_uniforms(self.downsample, u_src_z=(k - 1) * self.store.block, u_dst_z=k * self.store.block)
        else:
            self.store.radiance[k - 1].bind_to_image(0, read=True, write=False)
            self.store.radiance[k].bind_to_image(1, read=False, write=True)

    def borders(self, frame: Frame) -> bool:
        """Copy what changed this frame (injected or filtered boxes) into the sampling atlas; the clipmap is
        then complete and published as ``voxels``."""
        changed: LevelBoxes = frame.read("voxel_levels")
        prog, n = self.atlas_program, self.geo.n
        ran = False
        for k in range(self.geo.levels):
            boxes = changed.all_boxes(k)
            if not boxes:
                continue
            faces = self.store.faces
            if faces:  # the atlas is the storage: only the wrap borders are copied, within it
                self.store.atlas.bind_to_image(0, read=True, write=True)
            else:
                self.store.radiance[k].bind_to_image(0, read=True, write=False)
                self.store.atlas.bind_to_image(1, read=False, write=True)
            lattice = self.geo.lattice(k)
            for lattice_box in boxes:
                for lo, hi in lattice.storage_boxes(*lattice_box):
                    for a0, a1 in atlas_boxes(lo, hi, n, borders_only=faces):
                        set_uniforms(prog, u_n=n, u_block_z=k * (n + 2), u_atlas_min=a0, u_atlas_max=a1)
                        prog.run(*(-(-(b - a) // 4) for a, b in zip(a0, a1, strict=True)))
                        ran = True
        if ran:
            self.gpu.ctx.memory_barrier()
        frame.write("voxels", self.structure)
        return ran
