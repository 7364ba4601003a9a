"""3D clipmap (Panteleev 2014; the thesis's chapter 4.1.3): L levels of N^3 voxels centred on the camera, level
k's voxel twice level k-1's, so the levels nest and coarse levels reach far with the memory of L small grids.

Geometry: level k's voxel is ``voxel0 * 2^k``; voxel0 = finest extent / N, finest extent = coarsest extent /
2^(L-1), where the coarsest level holds the whole scene from the camera and its scripted path
(default_coarsest_extent); ``options["clipmap_extent"]`` overrides the finest extent. Voxels are indexed on one
global grid per level anchored at ``options["clipmap_anchor"]`` (default half a finest voxel off the origin); level
k's window is the global voxels [o_k, o_k + N) with o_k = 2 * floor(eye / (2 * voxel_k)) - N / 2, i.e. snapped to
two of its own voxels, so o_k is even, level k-1's window is aligned to level k's voxels, and a still camera never
moves a level.

Storage: one RGBA16F N^3 radiance texture per level, toroidal (global voxel g at texel g mod N), written one
level at a time (the 8-image-unit minimum does not constrain the writers). Sampling: a shared atlas of all
levels, each an (N+2)^3 block whose one-texel border holds the wrapped neighbours, refreshed by the
``borders`` pass where a level changed (the changed boxes and the border texels they feed). Measured why:
with one sampler per level, the tracer's choice of level in divergent code made llvmpipe fetch from every
level it switches over -- 759 ms against 222 ms for the atlas (atrium, 320x180, 64^3 x 6). Per-level REPEAT
textures need no copy (the first version); the atlas costs a copy of what changed and (N+2)^3/N^3 of the
radiance memory again.
Per level also the integer sums (VoxelAccumulators) and resolved attributes (VoxelShading), toroidal the same
way, so a level is updated where it changed only.

Passes: voxelize (clear + re-voxelize the changed boxes), resolve (sums -> attributes in those boxes), inject
(radiance in those boxes, or everywhere when the shadow maps changed), filter (each level's inner region --
the voxels level k-1 also covers -- becomes the 2x downsample of level k-1 where that changed, as in
Panteleev: where levels overlap they agree like mip levels, so blending between them shows no seam).
Update modes: ``full`` redoes every level every frame (the thesis); ``incremental`` re-voxelizes the slabs a
camera move exposes and each moving dynamic object's old and new box (everything in them is re-voxelized from
scratch, so it is exact without subtraction). Geometry is cut to each box without hardware clipping
(Voxelizer.run exact_clip): every voxel then gets exactly the fragments a whole-level voxelization gives it.
A level whose window holds no geometry is skipped once it is known to be empty.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import moderngl
import numpy as np

from vbct.errors import VbctError
from vbct.gl import Gpu, read_texture_level
from vbct.gl_limits import supported_3d_texture_size
from vbct.gpu_scene import GpuScene, set_uniforms
from vbct.passes.base import Frame, RenderPass
from vbct.passes.voxelize import (
    Counters,
    Lattice,
    VoxelAccumulators,
    Voxelizer,
    VoxelShading,
    check_accumulator_overflow,
    scene_has_injected_emission,
    snap_index,
)
from vbct.structures.base import StructurePass, VoxelStructure, relative_origin
from vbct.units import Units

Box = tuple[tuple[int, int, int], tuple[int, int, int]]
_uid = itertools.count()


def box_volume(box: Box) -> int:
    return int(np.prod([max(0, b - a) for a, b in zip(box[0], box[1], strict=True)]))


def box_intersect(a: Box, b: Box) -> Box | None:
    lo = tuple(max(x, y) for x, y in zip(a[0], b[0], strict=True))
    hi = tuple(min(x, y) for x, y in zip(a[1], b[1], strict=True))
    if any(h <= lo_ for lo_, h in zip(lo, hi, strict=True)):
        return None
    return (lo, hi)  # type: ignore[return-value]


def box_difference(a: Box, b: Box) -> list[Box]:
    """a minus b as disjoint boxes (at most 6): the slabs a camera move exposes, level by level."""
    inter = box_intersect(a, b)
    if inter is None:
        return [a] if box_volume(a) else []
    out: list[Box] = []
    lo, hi = list(a[0]), list(a[1])
    for axis in range(3):
        if lo[axis] < inter[0][axis]:
            h = list(hi)
            h[axis] = inter[0][axis]
            out.append((tuple(lo), tuple(h)))  # type: ignore[arg-type]
        if inter[1][axis] < hi[axis]:
            lo2 = list(lo)
            lo2[axis] = inter[1][axis]
            out.append((tuple(lo2), tuple(hi)))  # type: ignore[arg-type]
        lo[axis], hi[axis] = inter[0][axis], inter[1][axis]
    return out


def _shift(box: Box, d: Any) -> Box:
    return (tuple(int(x - o) for x, o in zip(box[0], d, strict=True)),  # type: ignore[return-value]
            tuple(int(x - o) for x, o in zip(box[1], d, strict=True)))


def default_coarsest_extent(scene: Any) -> float:
    """The coarsest level must hold the whole scene from wherever the camera is: twice the largest max-axis
    distance from the camera (and its scripted path) to a corner of the bounds, plus 10% for the snap
    offset and the blend band -- and at least the scene diagonal (a camera inside a small scene)."""
    lo, hi = scene.bounds()
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    eyes = [scene.camera.eye, *([k.eye for k in scene.camera_path.keys] if scene.camera_path else [])]
    reach = max(float(np.abs(corners - np.asarray(e, dtype=np.float64)).max()) for e in eyes)
    return max(float(np.linalg.norm(hi - lo)) or 1.0, 2.2 * reach)


class ClipmapStructure(VoxelStructure):
    name = "clipmap"
    sampler_glsl = "structures/clipmap.glsl"

    def __init__(self, gpu: Gpu, scene: GpuScene, settings: Any) -> None:
        super().__init__(gpu, scene, settings)
        cfg = self.config  # ClipmapSettings: N a power of two from 16 to 512, 1 to 8 levels
        n, levels, mode = int(cfg.voxels), int(cfg.levels), str(cfg.update)
        self.n, self.levels, self.mode = n, levels, mode
        extent0 = float(cfg.extent if cfg.extent is not None else
                        default_coarsest_extent(scene.scene) / 2 ** (levels - 1))
        if not (extent0 > 0 and math.isfinite(extent0)):
            raise VbctError(f"clipmap_extent {extent0}: the finest level's extent must be a positive number")
        self.voxel0 = extent0 / n
        # Default anchor half a finest voxel off the world origin: axis-aligned planes at round coordinates
        # (a floor at y = 0) then never lie on a voxel face of any level, where a face position computed at
        # another level origin may round to the other side (a whole layer of voxels flipping on a move).
        self.anchor = np.asarray(cfg.anchor if cfg.anchor is not None else (0.5 * self.voxel0,) * 3,
                                 dtype=np.float64)
        self.band = float(cfg.blend_voxels)
        self.bias_voxels = float(cfg.inject_bias_voxels)
        prefix = f"{self.name}{next(_uid)}_"
        depth = levels * (n + 2)  # the sampling atlas stacks the levels: checked before anything is allocated
        max_3d = supported_3d_texture_size(gpu.caps.max_3d_texture_size)
        if depth > max_3d:
            raise VbctError(f"clipmap {n}^3 x {levels}: the levels' sampling atlas would be {depth} texels deep, over "
                            f"the 3D texture limit of {max_3d} (vbct/gl_limits.py); use fewer --levels or "
                            f"a smaller --voxels")
        size = (n, n, n)
        emission = scene_has_injected_emission(scene)
        self.voxelizer = Voxelizer(gpu, scene, cfg.coverage)
        self.counters: list[Counters] = []
        self.accumulators: list[VoxelAccumulators] = []
        self.shading: list[VoxelShading] = []
        self.radiance: list[moderngl.Texture3D] = []
        for k in range(levels):
            p = f"{prefix}L{k}_"
            self.counters.append(Counters(gpu, self.name, f"{p}counters"))
            acc = VoxelAccumulators(gpu, self.name, size, emission, prefix=p)
            self.accumulators.append(acc)
            self.shading.append(VoxelShading(gpu, scene, self.name, size, cfg.coverage, acc, prefix=p))
            self.radiance.append(gpu.memory.texture3d(self.name, f"{p}radiance", size, 4, "f2"))
        # What the cone tracer samples: every level's storage copied with wrap borders into one atlas
        # texture (clipmap_atlas.comp), so one sampler serves all levels.
        self.atlas = gpu.memory.texture3d(self.name, f"{prefix}radiance_atlas", (n + 2, n + 2, levels * (n + 2)), 4,
                                          "f2")
        self.sampler = gpu.memory.sampler(self.name, filter=(moderngl.LINEAR, moderngl.LINEAR), repeat_x=False,
                                          repeat_y=False, repeat_z=False)
        self.atlas_program = gpu.shaders.compute("clipmap_atlas.comp")
        self.downsample = gpu.shaders.compute("clipmap_downsample.comp")
        self.radiance_scale = self.shading[0].radiance_scale
        # Geometry bounds: static once, dynamic objects per frame (levels/boxes outside them draw nothing).
        self.static_box = _static_bounds(scene)
        self.local_boxes = [(np.min([p.bounds()[0] for p in o.parts], axis=0),
                             np.max([p.bounds()[1] for p in o.parts], axis=0))
                            for o in scene.scene.dynamic_objects]
        # State kept between frames.
        self.origins: list[np.ndarray | None] = [None] * levels  # o_k, global voxel index of lattice voxel 0
        self.empty = [False] * levels  # level known to hold only empty voxels
        self.dynamic_state: dict[int, tuple[float, np.ndarray, np.ndarray]] = {}  # object -> (time, lo, hi)
        self.counters_dirty = [True] * levels
        # One frame's plan, shared by its passes.
        self.boxes: list[list[Box]] = [[] for _ in range(levels)]  # voxelized + resolved (lattice voxels)
        self.inject_boxes: list[list[Box]] = [[] for _ in range(levels)]
        self.skip = [False] * levels
        self.relight_all = False
        self.filtered: list[int] = [0] * levels
        self.filtered_boxes: list[list[Box]] = [[] for _ in range(levels)]
        self.frames = 0

    # --- geometry of the levels ---------------------------------------------------------------------
    def level_voxel(self, k: int) -> float:
        return self.voxel0 * 2.0 ** k

    def origin_index(self, eye: np.ndarray, k: int) -> np.ndarray:
        return snap_index(eye, self.anchor, self.level_voxel(k), multiple=2) - np.int64(self.n // 2)

    def lattice(self, k: int, origin: np.ndarray | None = None) -> Lattice:
        o = self.origins[k] if origin is None else origin
        assert o is not None
        return Lattice.on_grid(self.anchor, self.level_voxel(k), o, (self.n,) * 3, storage_dims=(self.n,) * 3)

    def inner_box(self, k: int) -> Box | None:
        """Level k's voxels that level k-1 also covers, in level k's lattice voxels."""
        if k == 0:
            return None
        fine, own = self.origins[k - 1], self.origins[k]
        assert fine is not None and own is not None
        lo = fine // 2 - own
        return (tuple(int(x) for x in lo), tuple(int(x) + self.n // 2 for x in lo))  # type: ignore[return-value]

    def _whole(self) -> Box:
        return ((0, 0, 0), (self.n,) * 3)  # type: ignore[return-value]

    def _world_to_lattice_box(self, k: int, lo: np.ndarray, hi: np.ndarray) -> Box | None:
        lat = self.lattice(k)
        a = np.floor((lo - lat.origin) / lat.voxel_size) - 1  # one voxel margin, as the dense structure
        b = np.ceil((hi - lat.origin) / lat.voxel_size) + 1
        box = (tuple(int(x) for x in np.clip(a, 0, self.n)), tuple(int(x) for x in np.clip(b, 0, self.n)))
        return box if box_volume(box) else None  # type: ignore[return-value]

    def _object_world_box(self, i: int, time: float) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self.local_boxes[i]
        corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        world = (self.scene.scene.dynamic_objects[i].animation.matrix(time) @ corners.T).T[:, :3]
        return world.min(axis=0), world.max(axis=0)

    # --- interface ----------------------------------------------------------------------------------
    def passes(self) -> list[RenderPass]:
        return [StructurePass(self, "voxelize", self.voxelize, reads=("scene_motion", "shadows_changed"),
                              writes=("voxel_sums",)),
                StructurePass(self, "resolve", self.resolve, reads=("voxel_sums",), writes=("voxel_attributes",)),
                StructurePass(self, "inject", self.inject, reads=("voxel_attributes", "shadow_maps"),
                              writes=("voxel_radiance",)),
                StructurePass(self, "filter", self.filter, reads=("voxel_radiance",), writes=("voxel_levels",)),
                StructurePass(self, "borders", self.borders, reads=("voxel_levels",), writes=("voxels",))]

    def glsl_defines(self) -> dict[str, object]:
        return {"CLIP_LEVELS": self.levels}

    def bind(self, program: moderngl.Program | moderngl.ComputeShader, units: Units,
             origin: np.ndarray | None = None) -> None:
        origins, wraps = np.zeros((self.levels, 3), "f4"), np.zeros((self.levels, 3), "f4")
        for k in range(self.levels):
            if self.origins[k] is not None:
                origins[k] = relative_origin(self.lattice(k).origin, origin)
                wraps[k] = (self.origins[k] % self.n) / self.n  # type: ignore[operator]
        unit = units.texture()
        self.atlas.use(unit)
        self.sampler.use(unit)
        set_uniforms(program, u_clip_atlas=unit, u_clip_origin=origins, u_clip_wrap=wraps,
                     u_clip_voxel0=float(self.voxel0),
                     u_clip_n=float(self.n), u_clip_band=float(self.band))

    def voxel_size(self) -> float:
        return float(self.voxel0)

    def trace_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        top = self.levels - 1
        if self.origins[top] is None:
            return self.scene.scene.bounds()
        lo = self.lattice(top).origin
        return lo, lo + self.level_voxel(top) * self.n

    def read_counters(self) -> np.ndarray:
        """(levels, 8) GPU counter words of this frame's work per level (see voxelize.Counters)."""
        return np.stack([c.read() for c in self.counters])

    def stats(self) -> dict[str, Any]:
        counts = self.read_counters()
        levels = []
        for k in range(self.levels):
            lat = self.lattice(k) if self.origins[k] is not None else None
            levels.append({"voxel_size": self.level_voxel(k), "extent": self.level_voxel(k) * self.n,
                           "origin": None if lat is None else [float(x) for x in lat.origin],
                           "fragments": int(counts[k, 0]), "fs_invocations": int(counts[k, 1]),
                           "voxels_resolved": int(counts[k, 4]), "voxels_injected": int(counts[k, 6]),
                           "voxels_filtered": int(self.filtered[k]), "empty": bool(self.empty[k])})
        return {"voxels": self.n, "levels": self.levels, "update": self.mode, "coverage": self.config.coverage,
                "voxel_size": self.voxel_size(), "storage": "toroidal RGBA16F texture per level + wrap-bordered atlas",
                "updated_voxels": int(counts[:, 4].sum()), "per_level": levels}

    # --- passes -------------------------------------------------------------------------------------
    def voxelize(self, frame: Frame) -> bool:
        for k in range(self.levels):
            if self.counters_dirty[k]:
                self.counters[k].reset()
                self.counters_dirty[k] = False
        first = self.origins[0] is None
        full = self.mode == "full" or first
        time = frame.time
        objects = range(len(self.local_boxes))
        now = {i: self._object_world_box(i, time) for i in objects}
        moved = [] if full else [i for i in objects if self.dynamic_state.get(i, (None,))[0] != time]
        geo_lo = np.min([self.static_box[0], *(b[0] for b in now.values())], axis=0)
        geo_hi = np.max([self.static_box[1], *(b[1] for b in now.values())], axis=0)
        self.relight_all = full or bool(frame.read("shadows_changed"))
        ran = False
        old_origins = list(self.origins)
        for k in range(self.levels):
            new = self.origin_index(frame.eye, k)
            old = old_origins[k]
            self.origins[k] = new
            lat = self.lattice(k)
            n = self.n
            if full or old is None or np.any(np.abs(new - old) >= n):
                boxes = [self._whole()]
            else:
                region_new = (tuple(new.tolist()), tuple((new + n).tolist()))
                region_old = (tuple(old.tolist()), tuple((old + n).tolist()))
                boxes = [_shift(b, new) for b in box_difference(region_new, region_old)]  # type: ignore[arg-type]
            for i in moved:  # old and new place of a moving object, re-voxelized with everything in it
                _, plo, phi = self.dynamic_state[i]
                pair = [self._world_to_lattice_box(k, plo, phi), self._world_to_lattice_box(k, *now[i])]
                pair = [b for b in pair if b is not None]
                if len(pair) == 2:
                    union = (tuple(map(min, pair[0][0], pair[1][0])), tuple(map(max, pair[0][1], pair[1][1])))
                    if box_volume(union) <= 2 * (box_volume(pair[0]) + box_volume(pair[1])):  # type: ignore[arg-type]
                        pair = [union]  # type: ignore[list-item]
                boxes += pair  # type: ignore[arg-type]
            level_lo = lat.origin
            level_hi = lat.origin + lat.voxel_size * n
            has_geometry = bool(np.all(level_lo < geo_hi) and np.all(geo_lo < level_hi))
            # A level with no geometry whose voxels are already all empty stays so: nothing to do.
            self.skip[k] = not has_geometry and self.empty[k]
            if self.skip[k]:
                boxes = []
            self.empty[k] = not has_geometry  # after this frame's update the level holds exactly this
            for box in boxes:
                self.accumulators[k].clear_lattice_box(lat, box[0], box[1])
                blo = lat.origin + np.asarray(box[0]) * lat.voxel_size
                bhi = lat.origin + np.asarray(box[1]) * lat.voxel_size
                if np.all(blo < geo_hi) and np.all(geo_lo < bhi):
                    self.voxelizer.run(lat, "accumulate", self.counters[k], accumulators=self.accumulators[k],
                                       time=time, clip_min=box[0], clip_max=box[1], exact_clip=True)
                ran = True
            self.boxes[k] = boxes
            self.counters_dirty[k] |= bool(boxes)
        # Voxels that leave a level's inner region (level k-1 moved) hold downsampled values: re-inject them.
        for k in range(self.levels):
            self.inject_boxes[k] = list(self.boxes[k])
            if k == 0 or full or self.skip[k] or old_origins[k - 1] is None or old_origins[k] is None:
                continue
            half = self.n // 2
            new_inner = (tuple((self.origins[k - 1] // 2).tolist()), tuple((self.origins[k - 1] // 2 + half).tolist()))
            old_inner = (tuple((old_origins[k - 1] // 2).tolist()), tuple((old_origins[k - 1] // 2 + half).tolist()))
            for b in box_difference(old_inner, new_inner):  # type: ignore[arg-type]
                clipped = box_intersect(_shift(b, self.origins[k]), self._whole())
                if clipped is not None:
                    self.inject_boxes[k].append(clipped)
        for i in objects:
            self.dynamic_state[i] = (time, *now[i])
        self.frames += 1
        return ran

    def resolve(self, frame: Frame) -> bool:
        ran = False
        for k in range(self.levels):
            for box in self.boxes[k]:
                self.shading[k].resolve(self.lattice(k), self.counters[k], box[0], box[1])
                ran = True
        if ran:
            for k in range(self.levels):
                if self.boxes[k]:
                    check_accumulator_overflow(self.counters[k].read(), f"clipmap level {k} ({self.n}^3) voxelization")
        return ran

    def inject(self, frame: Frame) -> bool:
        if self.relight_all:
            for k in range(self.levels):
                self.inject_boxes[k] = [] if self.skip[k] else [self._whole()]
        ran = False
        shadows = frame.read("shadow_maps")
        for k in range(self.levels):
            for box in self.inject_boxes[k]:
                self.shading[k].inject(self.lattice(k), self.counters[k], shadows, self.radiance[k], box[0], box[1],
                                       bias_voxels=self.bias_voxels)
                self.counters_dirty[k] = True
                ran = True
        return ran

    def filter(self, frame: Frame) -> bool:
        changed: list[Box] = self.inject_boxes[0]
        self.filtered = [0] * self.levels
        self.filtered_boxes = [[] for _ in range(self.levels)]
        ran = False
        prog = self.downsample
        for k in range(1, self.levels):
            inner = self.inner_box(k)
            assert inner is not None
            fine, own = self.origins[k - 1], self.origins[k]
            assert fine is not None and own is not None
            todo: list[Box] = []
            for b in changed:  # level k-1 boxes -> the level-k voxels whose children they touch
                g0, g1 = np.asarray(b[0]) + fine, np.asarray(b[1]) + fine
                mapped = (tuple((g0 // 2 - own).tolist()), tuple((-(-g1 // 2) - own).tolist()))
                todo.append(mapped)  # type: ignore[arg-type]
            todo += self.inject_boxes[k]  # injection overwrote inner voxels with directly voxelized values
            todo = [c for c in (box_intersect(b, inner) for b in todo) if c is not None]
            if sum(box_volume(b) for b in todo) >= box_volume(inner):
                todo = [inner]
            if todo:
                self.radiance[k - 1].bind_to_image(0, read=True, write=False)
                self.radiance[k].bind_to_image(1, read=False, write=True)
                for b in todo:
                    # The shader needs global indices only mod N (N a power of two: (2g + c) mod N depends on
                    # g mod N alone); the int64 index itself may be past int32 far from the world origin.
                    set_uniforms(prog, u_box_min=b[0], u_box_max=b[1],
                                 u_dst_origin=tuple(int(x) % self.n for x in own), u_n=self.n)
                    prog.run(*(-(-(hi - lo) // 4) for lo, hi in zip(b[0], b[1], strict=True)))
                    self.filtered[k] += box_volume(b)
                    self.filtered_boxes[k].append(b)
                self.gpu.ctx.memory_barrier()
                ran = True
            changed = self.inject_boxes[k] + todo
        return ran

    def borders(self, frame: Frame) -> bool:
        """Copy what changed this frame (injected or filtered boxes) into the sampling atlas, with the wrap
        borders those storage texels feed."""
        frame.write("voxels", self)
        prog = self.atlas_program
        ran = False
        for k in range(self.levels):
            boxes = self.inject_boxes[k] + self.filtered_boxes[k]
            if not boxes:
                continue
            self.radiance[k].bind_to_image(0, read=True, write=False)
            self.atlas.bind_to_image(1, read=False, write=True)
            lattice = self.lattice(k)
            for lattice_box in boxes:
                for lo, hi in lattice.storage_boxes(*lattice_box):
                    for a0, a1 in _atlas_boxes(lo, hi, self.n):
                        set_uniforms(prog, u_n=self.n, u_block_z=k * (self.n + 2), u_atlas_min=a0, u_atlas_max=a1)
                        prog.run(*(-(-(b - a) // 4) for a, b in zip(a0, a1, strict=True)))
                        ran = True
        if ran:
            self.gpu.ctx.memory_barrier()
        return ran

    # --- read-back for tests and tools ----------------------------------------------------------------
    def _unwrap(self, k: int, storage: np.ndarray) -> np.ndarray:
        """Storage-ordered [x, y, z, ...] -> lattice order (voxel v of the level's window at index v)."""
        o = self.origins[k]
        assert o is not None
        w = [int(x) % self.n for x in o]
        return np.roll(storage, shift=(-w[0], -w[1], -w[2]), axis=(0, 1, 2))

    def read_level(self, k: int, raw: bool = False) -> np.ndarray:
        """Level k radiance as (N, N, N, 4) [x, y, z] in lattice order; unscaled float32 unless ``raw`` (fp16
        as stored, scaled)."""
        n = self.n
        data = read_texture_level(self.radiance[k], 0, (n, n, n), 4, "f2").reshape(n, n, n, 4).transpose(2, 1, 0, 3)
        arr = self._unwrap(k, data)
        if raw:
            return arr.copy()
        out = arr.astype(np.float32)
        out[..., :3] /= self.radiance_scale
        return out

    def read_attribute(self, k: int, which: str = "albedo") -> np.ndarray:
        tex = self.shading[k].albedo if which == "albedo" else self.shading[k].normal
        n = self.n
        return self._unwrap(k, np.frombuffer(tex.read(), np.uint8).reshape(n, n, n, 4).transpose(2, 1, 0, 3)).copy()

    def read_accumulator(self, k: int, channel: int) -> np.ndarray:
        data = self.accumulators[k].read_channel(channel)
        return self._unwrap(k, data.transpose(2, 1, 0)).copy()


def _atlas_boxes(lo: tuple[int, int, int], hi: tuple[int, int, int], n: int
                 ) -> list[tuple[tuple[int, int, int], tuple[int, int, int]]]:
    """Atlas texels (block coordinates 0..N+1) fed by the storage box [lo, hi): atlas t holds storage
    (t - 1) mod N, so the box itself lands at +1, and storage texel 0 / N-1 also feed the borders N+1 / 0."""
    per_axis = []
    for a in range(3):
        ranges = [(lo[a] + 1, hi[a] + 1)]
        if lo[a] == 0:
            ranges.append((n + 1, n + 2))
        if hi[a] == n:
            ranges.append((0, 1))
        per_axis.append(ranges)
    return [((x[0], y[0], z[0]), (x[1], y[1], z[1])) for x in per_axis[0] for y in per_axis[1] for z in per_axis[2]]


def _static_bounds(scene: GpuScene) -> tuple[np.ndarray, np.ndarray]:
    parts = scene.scene.parts
    if not parts:
        return np.full(3, np.inf), np.full(3, -np.inf)
    return (np.min([p.bounds()[0] for p in parts], axis=0).astype(np.float64),
            np.max([p.bounds()[1] for p in parts], axis=0).astype(np.float64))
