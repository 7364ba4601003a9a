"""Resolve and injection of directional voxels (VXGI / Panteleev 2014) over a box of a lattice.

The voxelizer's directional sums (shaders/common/voxel_accumulators.glsl, ACC_DIRECTIONAL) are read straight
by the injection (shaders/voxel_inject_faces.comp), which lights each of the six faces with its own mean normal
and shadow lookup and writes them into a face atlas (shaders/common/voxel_faces.glsl: 3 x 2 blocks of N^3).
No attribute images in between: the per-face attributes would be 6x, the sums are what must be kept anyway
(exact subtraction of moving objects). Resolve is only the overflow check and the count.
"""

from __future__ import annotations

from collections.abc import Callable

import moderngl
import numpy as np

from vbct.gl import Gpu
from vbct.gpu_scene import GpuScene, set_uniforms
from vbct.passes.voxelize import InjectFrame, Lattice, dispatch_box, emission_scale, radiance_scale
from vbct.scene.model import light_defines
from vbct.structures.lattice import Counters, VoxelAccumulators

IMAGE_UNIT_RADIANCE = 5  # voxel_inject_faces.comp (the accumulators take 0..3)
LIST_BINDING, LIT_GROUP = 4, 64  # voxel_inject_faces.comp INJECT_LIST: the list's SSBO binding, pass 2's group
FACE_BLOCKS = (3, 2, 1)  # the face atlas: face f at block (f % 3, f // 3, 0)
FACES = ("px", "nx", "py", "ny", "pz", "nz")


def face_block(face: int) -> tuple[int, int, int]:
    return (face % 3, face // 3, 0)


class FaceShading:
    """Resolve (overflow check) and directional injection of one lattice's sums into a face atlas."""

    def __init__(self, gpu: Gpu, scene: GpuScene, coverage: str, accumulators: VoxelAccumulators,
                 region_mask: bool = False, face_mean: bool = False, face_projected: bool = False,
                 compact: moderngl.Buffer | None = None) -> None:
        self.gpu = gpu
        self.accumulators = accumulators
        self.fractional = coverage == "msaa"
        defines = accumulators.defines()
        self._resolve = gpu.shaders.compute("voxel_resolve.comp", defines)
        # REGION_MASK: a lattice's per-voxel changed region (dense, clipmap levels; shaders/common/region_mask.glsl)
        # FACE_MEAN: per-face opacity for shaders/common/voxel_faces.glsl face_blend (the dense grid)
        # FACE_PROJECTED (with FACE_MEAN): the opacity is the coverage, not the light in front (voxel_inject_faces.comp)
        inject = {**defines, **({"REGION_MASK": 1} if region_mask else {}), **({"FACE_MEAN": 1} if face_mean else {}),
                  **({"FACE_PROJECTED": 1} if face_projected else {}), **light_defines(scene.scene)}
        self._inject = gpu.shaders.compute("voxel_inject_faces.comp", inject)
        # ``compact``: a list buffer of 4 (1 + voxels) bytes (the owner's: several lattices may share it): inject in
        # two passes, the voxels that hold fragments listed, then lit densely (voxel_inject_faces.comp INJECT_LIST)
        self.compact = compact
        if compact is not None:
            self._list_pass = gpu.shaders.compute("voxel_inject_faces.comp", {**inject, "INJECT_LIST": 1})
            self._lit_pass = gpu.shaders.compute("voxel_inject_faces.comp", {**inject, "INJECT_LIST": 2})
        self.radiance_scale = radiance_scale(scene)
        self.emission_scale = emission_scale(scene)

    def resolve(self, lattice: Lattice, counters: Counters, box_min: tuple[int, int, int],
                box_max: tuple[int, int, int]) -> None:
        self.accumulators.bind()
        counters.bind()
        set_uniforms(self._resolve, **lattice.uniforms(), u_box_min=tuple(box_min), u_box_max=tuple(box_max),
                     **self.accumulators.uniforms())
        dispatch_box(self._resolve, box_min, box_max)
        self.gpu.ctx.memory_barrier()

    def inject(self, lattice: Lattice, counters: Counters, shadows: object, atlas: moderngl.Texture3D,
               box_min: tuple[int, int, int], box_max: tuple[int, int, int], face_stride: int,
               out_offset: tuple[int, int, int] = (0, 0, 0), bias_voxels: float = 1.0,
               prepare: Callable[[moderngl.ComputeShader], None] | None = None,
               frame: InjectFrame | None = None) -> None:
        """Six faces of the voxels in the box into level 0 of ``atlas`` (face blocks ``face_stride`` apart);
        ``prepare`` binds what else the program needs (a region mask); ``frame``: positions in a fixed
        reference lattice (a moving one's, vbct.passes.voxelize.InjectFrame)."""
        def setup(prog: moderngl.ComputeShader, lo: tuple[int, int, int], hi: tuple[int, int, int]) -> None:
            # Lights relative to the lattice origin, with the sun map fitted to this lattice: first, since an
            # out-of-date map is drawn here, before this pass's images and buffers are bound.
            shadows.bind_injection(prog, lattice, origin=None if frame is None else frame.origin)  # type: ignore[attr-defined]
            counters.bind()
            self.accumulators.bind()
            atlas.bind_to_image(IMAGE_UNIT_RADIANCE, read=False, write=True, level=0)
            set_uniforms(prog, **lattice.uniforms(relative_to=lattice.origin), **self.accumulators.uniforms(),
                         u_box_min=tuple(lo), u_box_max=tuple(hi), u_out_offset=tuple(out_offset),
                         u_face_stride=int(face_stride), u_radiance_scale=float(self.radiance_scale),
                         u_emission_scale=tuple(self.emission_scale), u_bias_voxels=float(bias_voxels),
                         u_fractional=int(self.fractional))
            if frame is not None:
                set_uniforms(prog, **frame.uniforms())
            if prepare is not None:
                prepare(prog)

        if self.compact is None:
            setup(self._inject, box_min, box_max)
            dispatch_box(self._inject, box_min, box_max)
            self.gpu.ctx.memory_barrier()
            return
        # Slabs along z that the list holds (the list's capacity is at least a slab's N^2 voxels).
        step = max(1, (self.compact.size // 4 - 1) // max(1, (box_max[0] - box_min[0]) * (box_max[1] - box_min[1])))
        for z in range(box_min[2], box_max[2], step):
            lo, hi = (box_min[0], box_min[1], z), (box_max[0], box_max[1], min(z + step, box_max[2]))
            self.compact.write(bytes(4))  # the list's count
            setup(self._list_pass, lo, hi)
            self.compact.bind_to_storage_buffer(LIST_BINDING)
            dispatch_box(self._list_pass, lo, hi)
            self.gpu.ctx.memory_barrier()
            listed = int(np.frombuffer(self.compact.read(4), np.uint32)[0])
            if listed:
                setup(self._lit_pass, lo, hi)
                self.compact.bind_to_storage_buffer(LIST_BINDING)
                self._lit_pass.run(-(-listed // LIT_GROUP))
                self.gpu.ctx.memory_barrier()

