"""What every SVO stage shares: storage-buffer bindings, compute programs, dispatch and sized buffers.

Storage-buffer bindings (shaders/structures/svo.glsl lists them): all below the 8 binding points every GL
driver has (vbct/gl_limits.py), so numbers are reused by passes that never run together.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import moderngl

from vbct.errors import VbctError
from vbct.gl import Gpu
from vbct.gpu_scene import set_uniforms

if TYPE_CHECKING:
    from vbct.structures.svo.fragments import FragmentList

FRAGMENT_BYTES = 16
NEIGHBOUR_NAMES = ("xp", "xm", "yp", "ym", "zp", "zm")
SCAN_BLOCK = 1024  # nodes per work group in svo_scan.comp
MEM_PREFIX = "svo_"  # GpuMemory names are global across groups: keep ours apart from other structures'
SSBO_LEAF_EMISSION, SSBO_LEAF_POSITION, SSBO_FRAGMENTS, SSBO_NODE_CHILD, SSBO_NODE_PARENT, SSBO_FRAGMENT_NODES = \
    0, 1, 2, 3, 4, 5
SSBO_LEAF_ATTRIBUTES, SSBO_LEAF_ALBEDO, SSBO_LEAF_NORMAL, SSBO_NODE_VALUES, SSBO_FRAGMENT_VALUES = 2, 6, 7, 6, 7
SSBO_BLOCK_SUMS, SSBO_LEVEL_OCCUPIED, SSBO_PROBE_IN, SSBO_PROBE_OUT = 6, 7, 6, 7
SSBO_NEIGHBOURS = (0, 1, 2, 5, 6, 7)  # X+ X- Y+ Y- Z+ Z-
SSBO_NODE_LIST = 7  # SVO_NODE_LIST: the nodes svo_inject / svo_brick / svo_mipmap_insert work on (segregation.py)
# Directional voxels (SVO_FACES): the leaf face sums take the normal sums' binding in the accumulation and
# resolve, and the attributes' neighbour in the injection (which reads the albedo sums where the attributes were).
SSBO_LEAF_FACES, SSBO_INJECT_FACES = 7, 5
LEAF_FACE_SUMS = 13  # per leaf: W and packed T of the six faces, the albedo weight (svo_leaf_accumulate.comp)
FACE_BRICK_TEXELS = 2  # 2x2x2 texels per face and node (shaders/structures/svo.glsl SVO_FACES)
# The stages whose shaders differ for directional voxels: compiled with SVO_FACES when the SVO has faces.
FACE_SHADERS = ("svo_leaf_accumulate.comp", "svo_leaf_resolve.comp", "svo_inject.comp", "svo_mipmap_insert.comp",
                "svo_brick.comp")
LIGHT_SHADERS = ("svo_inject.comp",)  # the SVO's programs that include shaders/common/lights.glsl


class SvoKernels:
    """Compute programs (compiled once per define set), 1D dispatches over a 2D grid, and storage buffers
    named in the structure's memory group and checked against the binding limit."""

    def __init__(self, gpu: Gpu, group: str, n: int, max_binding_bytes: int, faces: bool = False,
                 light_defines: dict[str, object] | None = None) -> None:
        self.gpu, self.group, self.n, self.max_binding_bytes = gpu, group, n, max_binding_bytes
        self.faces = faces  # directional voxels: six faces per node (FACE_SHADERS get SVO_FACES)
        self.light_defines = dict(light_defines or {})  # for LIGHT_SHADERS (vbct/scene/model.py light_defines)
        self._programs: dict[tuple[str, tuple], moderngl.ComputeShader] = {}

    def prog(self, name: str, **defines: object) -> moderngl.ComputeShader:
        if self.faces and name in FACE_SHADERS:
            defines["SVO_FACES"] = 1
        if name in LIGHT_SHADERS:
            defines.update(self.light_defines)
        key = (name, tuple(sorted(defines.items())))
        if key not in self._programs:
            self._programs[key] = self.gpu.shaders.compute(name, dict(defines))
        return self._programs[key]

    @staticmethod
    def run(prog: moderngl.ComputeShader, count: int, local: int) -> None:
        groups = -(-int(count) // local)
        if groups <= 0:
            return
        gx = min(groups, 32768)  # GL guarantees 65535 groups per dimension; svo_thread_index linearises
        prog.run(gx, -(-groups // gx), 1)

    def run_per_fragment(self, prog: moderngl.ComputeShader, lists: Iterable[FragmentList], **uniforms: Any) -> None:
        """``prog`` over every fragment of each non-empty list (one thread each), with the list and its fragments'
        node indices bound and ``u_count`` set per list."""
        for f in lists:
            if not f.count:
                continue
            f.buffer.bind_to_storage_buffer(SSBO_FRAGMENTS)
            assert f.nodes is not None
            f.nodes.bind_to_storage_buffer(SSBO_FRAGMENT_NODES)
            set_uniforms(prog, **uniforms, u_count=f.count, u_stride=f.stride)
            self.run(prog, f.count, 256)

    def buffer(self, name: str, nbytes: int, zero: bool = False) -> moderngl.Buffer:
        nbytes = max(int(nbytes), 16)
        if nbytes > self.max_binding_bytes:
            raise VbctError(f"SVO {self.n}^3: '{name}' needs {nbytes / 2**20:.0f} MiB in one shader storage "
                            f"binding, over this GL's limit of {self.max_binding_bytes / 2**20:.0f} MiB; "
                            f"use a smaller --voxels" + (" or --voxel-model isotropic" if self.faces else ""))
        buf = self.gpu.memory.buffer(self.group, MEM_PREFIX + name, reserve=nbytes, replace=True)  # rebuilds resize
        if zero:
            buf.clear()
        return buf

    def release(self, name: str) -> None:
        self.gpu.memory.release(MEM_PREFIX + name)

    def names(self) -> list[str]:
        """Our buffers' names (without the prefix)."""
        return [k[len(MEM_PREFIX):] for k in self.gpu.memory.by_name(self.group) if k.startswith(MEM_PREFIX)]

    def barrier(self) -> None:
        self.gpu.ctx.memory_barrier()
