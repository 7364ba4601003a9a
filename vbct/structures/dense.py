"""Dense structure: one mipmapped RGBA16F N^3 texture over the scene bounds (cubic voxels) -- the naive
baseline and the oracle the clipmap and the SVO are checked against. ``--voxel-model`` (DenseSettings):
isotropic (the thesis), crassin (six directional mip chains above an isotropic level 0) or directional (the
default: six faces from level 0 up in one 3N x 2N x N atlas, vbct/passes/voxel_faces.py).

Frame work, and only what the scene needs: the static geometry is voxelized once; each dynamic object's
old contribution is subtracted exactly (integer sums) and its new one added, inside its bounding box only;
resolve covers the changed boxes, each voxel once. Injection reruns everywhere on the first frame or when a
light changed; when only objects moved, it covers the voxels of their old and new boxes and shadow volumes,
tested per voxel (vbct/structures/region.py), and the mips are re-filtered only above that region's box.
A static scene does no voxel work after its first frame. ``--bounces N`` (N >= 2) adds N - 1 bounces
cone-traced from the voxels into bounce volumes after the mips (vbct/structures/bounces.py, the ``bounce``
pass); the cones then trace the last of them.
"""

from __future__ import annotations

import math
from typing import Any

import moderngl
import numpy as np

from vbct.argtypes import more_bounces
from vbct.errors import VbctError
from vbct.gl import Gpu
from vbct.gpu_scene import GpuScene, set_uniforms
from vbct.passes.base import Frame, RenderPass
from vbct.passes.voxel_faces import FACE_BLOCKS, FaceShading, face_block
from vbct.passes.voxelize import Lattice, Voxelizer, VoxelShading, dispatch_box, scene_has_injected_emission
from vbct.structures.base import LatticeStructure, LatticeUpdate, StructurePass, relative_origin
from vbct.structures.bounces import Bounces
from vbct.structures.dense_movers import Move, MoverRecords, mover_tiles
from vbct.structures.lattice import (
    Box,
    Counters,
    VoxelAccumulators,
    box_union,
    box_volume,
    check_accumulator_overflow,
    disjoint,
    lattice_box,
    object_world_bounds,
    parts_bounds,
    read_volume,
    unscaled_radiance,
    whole,
)
from vbct.structures.region import Region, RegionMask, invalidated_voxels, mip_boxes
from vbct.units import Units


class DenseStructure(LatticeStructure):
    name = "dense"
    sampler_glsl = "structures/dense.glsl"
    supports_bounces = True

    def __init__(self, gpu: Gpu, scene: GpuScene, settings: Any) -> None:
        super().__init__(gpu, scene, settings)
        n = int(self.config.voxels)  # DenseSettings: a power of two from 8 to 512
        lo, hi = scene.scene.bounds()
        lattice = Lattice.cube_around(lo, hi, n)
        self.lattice = Lattice(origin=lattice.origin + self.config.lattice_shift(lattice.voxel_size),
                               voxel_size=lattice.voxel_size, dims=lattice.dims)
        self.local_boxes = [parts_bounds(o.parts) for o in scene.scene.dynamic_objects]  # object space, once
        self.n = n
        self.levels = int(math.log2(n)) + 1
        size = (n, n, n)
        self.model = self.config.model()
        self.coverage = self.config.coverage_used()
        faces = self.model == "directional"
        self.face_mean = self.config.face_mean()
        self.voxelizer = Voxelizer(gpu, scene, self.coverage, directional=faces, face_mean=self.face_mean,
                                   face_projected=self.config.face_projected())
        self.counters = Counters(gpu, self.name, "counters")
        self.accumulators = VoxelAccumulators(gpu, self.name, size, scene_has_injected_emission(scene),
                                              directional=faces)
        self.faces = faces
        # Movers are subtracted by replaying what they added (vbct/structures/dense_movers.py); None: by
        # re-rasterizing the old pose (the former path, kept as the oracle tests/test_dense_movers.py uses).
        self.movers: MoverRecords | None = MoverRecords(gpu, self.name, self.voxelizer, self.accumulators)
        self.mover_tiles = mover_tiles([sum(p.triangle_count for p in o.parts) for o in scene.scene.dynamic_objects])
        self._radiance_storage(size)
        self.mipmap_program = gpu.shaders.compute("dense_mipmap.comp", {"FACES": 1} if faces else None)
        # Crassin's 6-direction mips (levels >= 1 per travel direction), see dense_mipmap.comp.
        self.anisotropic = self.model == "crassin"
        self.directional: list[moderngl.Texture3D] = []
        if self.anisotropic and n >= 2:
            half = (n // 2, n // 2, n // 2)
            self.directional = [gpu.memory.texture3d(self.name, f"radiance_{d}", half, 4, "f2",
                                                     mipmap_levels=self.levels - 1)
                                for d in ("px", "nx", "py", "ny", "pz", "nz")]
            for t in self.directional:
                t.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
            self.aniso_program = gpu.shaders.compute("dense_mipmap.comp", {"ANISOTROPIC": 1})
        self.sampled = self.radiance  # what bind() hands the cone tracer: the direct volume, or the last bounce's
        self.bounces: Bounces | None = None
        if more_bounces(settings.bounces):
            if self.anisotropic:  # its six mip chains are one set, built from one volume
                raise VbctError(f"--bounces {settings.bounces}: not with --voxel-model crassin (use isotropic "
                                f"or directional)")
            self.bounces = Bounces(self, settings)
            self.sampled = self.bounces.final
        self.radiance_scale = self.shading.radiance_scale
        # State shared by the passes of one frame.
        self.static_done = False
        self.dynamic_state: dict[int, tuple[float, Box]] = {}  # object -> (time voxelized at, clip box)
        self.last_counters = np.zeros(8, np.uint32)
        self.work: dict[str, int] = {}

    def _radiance_storage(self, size: tuple[int, int, int]) -> None:
        """Shading (resolve + injection), the radiance texture and its samplers for the voxel model."""
        gpu, mem, n = self.gpu, self.gpu.memory, self.n
        self.shading: VoxelShading | FaceShading
        if self.faces:  # six faces in one atlas from level 0 up (vbct/passes/voxel_faces.py)
            self.shading = FaceShading(gpu, self.scene, self.coverage, self.accumulators, region_mask=True,
                                       face_mean=self.face_mean, face_projected=self.config.face_projected())
            atlas = (n * FACE_BLOCKS[0], n * FACE_BLOCKS[1], n * FACE_BLOCKS[2])
            self.radiance = mem.texture3d(self.name, "radiance_faces", atlas, 4, "f2", mipmap_levels=self.levels)
        else:
            self.shading = VoxelShading(gpu, self.scene, self.name, size, self.coverage, self.accumulators,
                                        region_mask=True)
            self.radiance = mem.texture3d(self.name, "radiance", size, 4, "f2", mipmap_levels=self.levels)
        self.radiance.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        self.region_mask = RegionMask(gpu, self.name, n)
        # Faces clamp to the edge (and half a texel inside each face block, shaders/structures/dense.glsl).
        self.sampler = mem.sampler(self.name, filter=(moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR),
                                   repeat_x=False, repeat_y=False, repeat_z=False,
                                   **({} if self.faces else {"border_color": (0.0, 0.0, 0.0, 0.0)}))
        # Directional mips clamp to the edge: a wall on the scene bounds fills the outermost coarse texels, and
        # interpolating those with a zero border let cones leak through it (AO 0.10 -> see test_conetrace).
        self.edge_sampler = mem.sampler(self.name, filter=(moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR),
                                        repeat_x=False, repeat_y=False, repeat_z=False)

    # --- interface ----------------------------------------------------------------------------------
    def passes(self) -> list[RenderPass]:
        mips = "voxel_direct" if self.bounces else "voxels"  # with bounces, the direct volume's mips feed them
        passes = [StructurePass(self, "voxelize", self.voxelize, reads=("scene_motion",), writes=("voxel_sums",)),
                  StructurePass(self, "resolve", self.resolve, reads=("voxel_sums",), writes=("voxel_attributes",)),
                  StructurePass(self, "inject", self.inject, reads=("voxel_attributes", "shadow_maps",
                                                                    "shadows_changed", "shadow_invalidation"),
                                writes=("voxel_radiance",)),
                  StructurePass(self, "mipmap", self.mipmap, reads=("voxel_radiance",), writes=(mips,))]
        if self.bounces:
            passes.append(StructurePass(self, "bounce", self.bounce, reads=("voxel_direct",), writes=("voxels",)))
        return passes

    def glsl_defines(self) -> dict[str, object]:
        if self.faces:
            return {"DENSE_FACES": 1, **self.config.face_defines()}
        return {"DENSE_ANISOTROPIC": 1} if self.directional else {}

    def bind(self, program: moderngl.Program | moderngl.ComputeShader, units: Units,
             origin: np.ndarray | None = None) -> None:
        radiance_unit = units.texture()
        self.sampled.use(radiance_unit)
        self.sampler.use(radiance_unit)
        if self.directional and "u_dense_dir" in program:
            numbers = np.array([units.texture() for _ in self.directional], dtype="i4")
            for unit, tex in zip(numbers, self.directional, strict=True):
                tex.use(int(unit))
                self.edge_sampler.use(int(unit))
            member = program["u_dense_dir"]  # the compiler may shorten the array to the indices it uses
            member.write(numbers[: member.array_length].tobytes())  # type: ignore[union-attr]
        extent = self.lattice.voxel_size * self.n
        set_uniforms(program, u_dense_radiance=radiance_unit,
                     u_dense_origin=relative_origin(self.lattice.origin, origin),
                     u_dense_extent=float(extent), u_dense_voxel=float(self.lattice.voxel_size),
                     u_dense_max_lod=float(self.levels - 1))

    def stats(self) -> dict[str, Any]:
        return {"voxels": self.n, "levels": self.levels, "voxel_size": self.voxel_size(),
                "anisotropic": bool(self.directional), "voxel_model": self.model, "face_model": self.config.face_model,
                "coverage": self.coverage, "work": {**self.work, **(self.bounces.work if self.bounces else {})}}

    # --- passes -------------------------------------------------------------------------------------
    def _object_box(self, index: int, time: float) -> Box:
        """Lattice box of a dynamic object at ``time`` (its transformed bounding box, 1 voxel margin)."""
        lo, hi = object_world_bounds(self.scene.scene.dynamic_objects[index], time, self.local_boxes[index])
        return lattice_box(self.lattice, lo, hi, self.n)

    def voxelize(self, frame: Frame) -> bool:
        """Static geometry once; each moved dynamic object subtracted at its old pose and added at its new one,
        inside its box. Publishes the changed boxes as ``voxel_sums``."""
        motion = frame.read("scene_motion")
        self.counters.reset()
        dirty: list[Box] = []
        if not self.static_done:
            self.voxelizer.run(self.lattice, "accumulate", self.counters, accumulators=self.accumulators,
                               time=frame.time, static=True, dynamic=False)
            self.static_done = True
            dirty.append(whole(self.n))
        replayed = self.movers.replayed_voxels if self.movers else 0
        moves: list[Move] = []
        for i in range(len(self.scene.scene.dynamic_objects)):
            previous = self.dynamic_state.get(i)
            if previous is not None and i not in motion.moved:
                continue  # did not move
            box = self._object_box(i, frame.time)
            if previous is not None:
                dirty.append(previous[1])
            moves.append(self._move(i, box, frame.time))
            if self.movers is None:
                self._rerasterize(moves[-1], previous)
            self.dynamic_state[i] = (frame.time, box)
            dirty.append(box)
        if self.movers is not None and moves:
            self.movers.update(moves, self.counters)
        self.work["replayed_voxels"] = (self.movers.replayed_voxels - replayed) if self.movers else 0
        self.work["fragments"] = int(self.counters.read()[0]) if dirty else 0
        frame.write("voxel_sums", LatticeUpdate(tuple(dirty)))
        return bool(dirty)

    def _move(self, i: int, box: Box, time: float) -> Move:
        """Object ``i``'s update at ``time`` into ``box``, in its raster tile (dense_movers.mover_tiles)."""
        lo, hi = self.local_boxes[i]
        scale = np.linalg.norm(self.scene.scene.dynamic_objects[i].animation.matrix(time)[:3, :3], 2)
        diagonal = float(np.linalg.norm(hi - lo)) * float(scale) / self.lattice.voxel_size
        return Move(i, self.lattice, box, time, diagonal, self.mover_tiles[i])

    def _rerasterize(self, m: Move, previous: tuple[float, Box] | None) -> None:
        """The former path (``movers`` None): the old contribution (``previous``: time and clip box) subtracted
        by rasterizing the old pose again, the new one added; in the object's tile, as the records are."""
        if previous is not None:  # remove the old contribution exactly, with the same clip box
            self.voxelizer.run(self.lattice, "accumulate", self.counters, accumulators=self.accumulators,
                               time=previous[0], only_dynamic=m.index, clip_min=previous[1][0],
                               clip_max=previous[1][1], subtract=True, tile=m.tile)
        self.voxelizer.run(self.lattice, "accumulate", self.counters, accumulators=self.accumulators,
                           time=m.time, only_dynamic=m.index, clip_min=m.box[0], clip_max=m.box[1], tile=m.tile)

    def resolve(self, frame: Frame) -> bool:
        sums: LatticeUpdate = frame.read("voxel_sums")
        frame.write("voxel_attributes", sums)
        if not sums:
            return False
        for box in disjoint(sums.boxes):  # an old and a new box overlap: resolve each voxel once
            self.shading.resolve(self.lattice, self.counters, box[0], box[1])
        self.last_counters = self.counters.read()
        check_accumulator_overflow(self.last_counters, f"dense {self.n}^3 voxelization")
        self.work["voxels_resolved"] = int(self.last_counters[4])
        return True

    def inject(self, frame: Frame) -> bool:
        """Radiance everywhere on the first frame or when a light changed; when only objects moved, the voxels
        of their old and new boxes and shadow volumes (vbct/structures/region.py), tested per voxel."""
        attributes: LatticeUpdate = frame.read("voxel_attributes")
        full = whole(self.n)
        if not (attributes or frame.read("shadows_changed")):
            frame.write("voxel_radiance", LatticeUpdate())
            return False
        shadows = frame.read("shadow_maps")
        invalid = frame.read("shadow_invalidation")
        if invalid.everything or full in attributes.boxes:
            self._inject_box(shadows, full, None)
            self.work["voxels_injected"] = self.n ** 3
            frame.write("voxel_radiance", LatticeUpdate((full,)))
            return True
        region = invalidated_voxels(self.lattice, self.n, invalid, attributes.boxes)
        self.work["voxels_injected"] = region.voxels if region else 0
        if region is None:  # what moved lies outside the grid, and so does its shadow
            frame.write("voxel_radiance", LatticeUpdate())
            return False
        self.region_mask.upload(region)
        self._inject_box(shadows, region.box, region)
        frame.write("voxel_radiance", LatticeUpdate((region.box,)))
        return True

    def _inject_box(self, shadows: object, box: Box, region: Region | None) -> None:
        """Inject the voxels of ``box`` (only those in ``region``'s mask, when given)."""
        bias = float(self.config.inject_bias_voxels)

        def prepare(prog: moderngl.ComputeShader) -> None:
            self.region_mask.bind(prog, region is not None)

        if isinstance(self.shading, FaceShading):
            self.shading.inject(self.lattice, self.counters, shadows, self.radiance, box[0], box[1],
                                face_stride=self.n, bias_voxels=bias, prepare=prepare)
        else:
            self.shading.inject(self.lattice, self.counters, shadows, self.radiance, box[0], box[1],
                                bias_voxels=bias, prepare=prepare)

    def mipmap(self, frame: Frame) -> bool:
        """Re-filter only the texels above the changed level-0 box, level by level (a texel depends on its 8
        children alone, so the rest of each level is already what a full pass would write)."""
        radiance: LatticeUpdate = frame.read("voxel_radiance")
        output = "voxel_direct" if self.bounces else "voxels"  # the bounce pass publishes the voxels then
        frame.write(output, radiance if self.bounces else self)
        if not radiance:
            return False
        box = radiance.boxes[0]
        for b in radiance.boxes[1:]:
            box = box_union(box, b)
        boxes = self.refilter(self.radiance, box)
        self.work["mip_texels"] = sum(box_volume(b) for b in boxes) * (6 if self.faces else 1)
        self._mip_directional(boxes)
        return True

    def refilter(self, volume: moderngl.Texture3D, box: Box) -> list[Box]:
        """The mips of ``volume`` above level-0 ``box``; returns the boxes filtered per level (1 up)."""
        boxes = mip_boxes(box, self.levels)
        prog = self.mipmap_program
        for level, (lo, hi) in enumerate(boxes, start=1):
            size = self.n >> level
            volume.bind_to_image(0, read=True, write=False, level=level - 1)
            volume.bind_to_image(1, read=False, write=True, level=level)
            # Faces: the same box in each of the six face blocks of the atlas.
            offsets = [tuple(size * c for c in face_block(f)) for f in range(6)] if self.faces else [(0, 0, 0)]
            for off in offsets:
                set_uniforms(prog, u_box_min=tuple(a + o for a, o in zip(lo, off, strict=True)),
                             u_box_max=tuple(a + o for a, o in zip(hi, off, strict=True)), u_face_size=size)
                dispatch_box(prog, lo, hi)
            self.gpu.ctx.memory_barrier()
        return boxes

    def bounce(self, frame: Frame) -> bool:
        """The bounce stages after the direct light changed over the boxes of ``voxel_direct``
        (vbct/structures/bounces.py); publishes the voxels, traced from the last stage's volume."""
        direct: LatticeUpdate = frame.read("voxel_direct")
        frame.write("voxels", self)
        return self.bounces.run(direct.boxes) if self.bounces else False

    # --- bounce hooks (vbct/structures/bounces.py BounceHost) ----------------------------------------------
    def bounce_volume(self, index: int) -> moderngl.Texture3D:
        tex = self.gpu.memory.texture3d(self.name, f"radiance_bounce{index}", self.radiance.size, 4, "f2",
                                        mipmap_levels=self.levels)
        tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        return tex

    def bounce_defines(self) -> dict[str, object]:
        if self.faces:  # the accumulators' sums hold each face's albedo and normal (no emission needed)
            projected = {"FACE_PROJECTED": 1} if self.config.face_projected() else {}  # the light's weight: `lit`
            return {**self.glsl_defines(), **self.accumulators.defines(), "BOUNCE_FACES": 1, **projected}
        return self.glsl_defines()

    def level0_boxes(self, box: Box) -> list[Box]:
        if not self.faces:
            return [box]
        offsets = [tuple(self.n * c for c in face_block(f)) for f in range(6)]
        return [(tuple(a + o for a, o in zip(box[0], off, strict=True)),
                 tuple(b + o for b, o in zip(box[1], off, strict=True))) for off in offsets]

    def bind_bounce_inputs(self, program: moderngl.ComputeShader) -> dict[str, object]:
        if isinstance(self.shading, FaceShading):
            self.accumulators.bind()
            return {**self.accumulators.uniforms(), "u_face_stride": self.n,
                    "u_fractional": int(self.shading.fractional), "u_out_offset": (0, 0, 0)}
        self.shading.albedo.bind_to_image(2, read=True, write=False)
        self.shading.normal.bind_to_image(3, read=True, write=False)
        return {"u_out_offset": (0, 0, 0)}

    def _mip_directional(self, boxes: list[Box]) -> None:
        """Crassin's six direction chains over the same boxes (directional level k holds global level k + 1)."""
        for index, tex in enumerate(self.directional):
            axis, positive = index // 2, int(index % 2 == 0)
            for level, (lo, hi) in enumerate(boxes):
                src = self.radiance if level == 0 else tex
                src.bind_to_image(0, read=True, write=False, level=0 if level == 0 else level - 1)
                tex.bind_to_image(1, read=False, write=True, level=level)
                set_uniforms(self.aniso_program, u_box_min=lo, u_box_max=hi, u_axis=axis, u_positive=positive)
                dispatch_box(self.aniso_program, lo, hi)
                self.gpu.ctx.memory_barrier()

    # --- read-back for tests and tools ------------------------------------------------------------------
    def read_level(self, level: int, volume: moderngl.Texture3D | None = None) -> np.ndarray:
        """Radiance mip level as (N, N, N, 4) float32 indexed [x, y, z] (unscaled premultiplied rgb, opacity);
        directional voxels: the mean of the six faces (read_faces has each). ``volume``: default the direct
        volume (``self.sampled``: what the cones trace, the last bounce's with --bounces)."""
        if self.faces:
            return self.read_faces(level, volume).mean(axis=0)
        n = self.n >> level
        return unscaled_radiance(read_volume(volume or self.radiance, (n, n, n), 4, "f2", level),
                                 self.radiance_scale)

    def read_faces(self, level: int, volume: moderngl.Texture3D | None = None) -> np.ndarray:
        """Directional voxels: mip level as (6, N, N, N, 4) float32, face f = +x -x +y -y +z -z."""
        n = self.n >> level
        atlas = unscaled_radiance(read_volume(volume or self.radiance, (3 * n, 2 * n, n), 4, "f2", level),
                                  self.radiance_scale)
        return np.stack([atlas[bx * n:(bx + 1) * n, by * n:(by + 1) * n] for bx, by, _ in map(face_block, range(6))])

    def read_accumulator(self, channel: int) -> np.ndarray:
        return self.accumulators.read_lattice_channel(channel)

