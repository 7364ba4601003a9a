"""SVO leaves: exact integer sums per leaf from the fragments (the dense grid's scheme,
``svo_leaf_accumulate.comp``), their resolve to albedo / normal / emission (``svo_leaf_resolve.comp``), and
``svo_inject``: light into the leaves (``svo_inject.comp``: the shared injection's formulas at each leaf
centre, shadow maps), rerun alone when the lights change -- the octree stays.
"""

from __future__ import annotations

from typing import Any

import moderngl

from vbct.gpu_scene import set_uniforms
from vbct.passes.base import Frame
from vbct.passes.voxelize import Lattice
from vbct.structures.lattice import Counters, check_accumulator_overflow
from vbct.structures.svo.fragments import FragmentList
from vbct.structures.svo.kernels import (
    SSBO_INJECT_FACES,
    SSBO_LEAF_ALBEDO,
    SSBO_LEAF_ATTRIBUTES,
    SSBO_LEAF_EMISSION,
    SSBO_LEAF_FACES,
    SSBO_LEAF_NORMAL,
    SSBO_LEAF_POSITION,
    SSBO_NODE_LIST,
    SvoKernels,
)
from vbct.structures.svo.pool import NodePool, PoolUpdate


class Leaves:
    def __init__(self, kernels: SvoKernels, counters: Counters, emission: bool, fractional: bool) -> None:
        self.k, self.counters, self.emission, self.fractional = kernels, counters, emission, fractional
        self.work: dict[str, int] = {}

    def accumulate(self, pool: NodePool, lists: list[FragmentList] | tuple[FragmentList, ...]) -> None:
        """Exact integer sums per leaf from the fragments, then the resolve to attributes."""
        L = pool.leaf_total
        if not L:
            return
        self.add(pool, lists)
        defines = {"HAS_EMISSION": 1} if self.emission else {}
        res = self.k.prog("svo_leaf_resolve.comp", **defines)
        self.counters.reset()
        self._bind_sums(pool)
        self.counters.bind()  # binding 1, where the accumulation had the leaf positions
        if pool.leaf_attributes is not None:  # directional voxels keep no attributes (their sums are injected)
            pool.leaf_attributes.bind_to_storage_buffer(SSBO_LEAF_ATTRIBUTES)
        set_uniforms(res, **pool.uniforms(), u_count=L, u_fractional=int(self.fractional))
        self.k.run(res, L, 256)
        self.k.barrier()
        c = self.counters.read()
        check_accumulator_overflow(c, f"SVO {self.k.n}^3 leaves")
        self.work["leaves_resolved"] = int(c[4])

    def add(self, pool: NodePool, lists: list[FragmentList] | tuple[FragmentList, ...], descend: bool = False) -> None:
        """The fragments' payloads added into their leaves' integer sums (and the leaves' positions); ``descend``:
        each fragment finds its leaf from the root (SVO_DESCEND), not from the node build's fragment nodes."""
        assert pool.leaf_position is not None
        defines: dict[str, object] = {"HAS_EMISSION": 1} if self.emission else {}
        acc = self.k.prog("svo_leaf_accumulate.comp", **defines, **({"SVO_DESCEND": 1} if descend else {}))
        pool.bind()
        self._bind_sums(pool)
        pool.leaf_position.bind_to_storage_buffer(SSBO_LEAF_POSITION)
        self.k.run_per_fragment(acc, lists, **pool.uniforms())
        self.k.barrier()

    @staticmethod
    def _bind_sums(pool: NodePool) -> None:
        assert pool.leaf_albedo is not None
        pool.leaf_albedo.bind_to_storage_buffer(SSBO_LEAF_ALBEDO)
        if pool.leaf_faces is not None:
            pool.leaf_faces.bind_to_storage_buffer(SSBO_LEAF_FACES)
        else:
            assert pool.leaf_normal is not None
            pool.leaf_normal.bind_to_storage_buffer(SSBO_LEAF_NORMAL)
        if pool.leaf_emission is not None:
            pool.leaf_emission.bind_to_storage_buffer(SSBO_LEAF_EMISSION)


class Injection:
    """``svo_inject``: leaf radiance from the lights, when the octree was rebuilt or the shadow maps changed."""

    def __init__(self, kernels: SvoKernels, lattice: Lattice, radiance_scale: float,
                 emission_scale: tuple[float, float, float], bias_voxels: float, fractional: bool = False) -> None:
        self.k, self.lattice, self.fractional = kernels, lattice, fractional
        self.radiance_scale, self.emission_scale, self.bias_voxels = radiance_scale, emission_scale, bias_voxels

    def execute(self, frame: Frame) -> bool:
        nodes: PoolUpdate = frame.read("svo_nodes")
        run = bool(nodes) or bool(frame.read("shadows_changed"))
        if run:
            self.inject(nodes.pool, frame.read("shadow_maps"))
        frame.write("svo_leaf_radiance", PoolUpdate(nodes.pool, run))
        return run

    def inject(self, pool: NodePool, shadows: Any, listed: tuple[moderngl.Buffer, int, int] | None = None) -> None:
        """Every leaf, or (``listed``: node list, first entry, count) the listed leaf nodes only
        (vbct/structures/svo/segregation.py)."""
        L = pool.leaf_total if listed is None else listed[2]
        if not L:
            return
        assert pool.leaf_position is not None
        emission = pool.faces and pool.leaf_emission is not None  # isotropic leaves: emission in the attributes
        defines: dict[str, object] = {"HAS_EMISSION": 1} if emission else {}
        prog = self.k.prog("svo_inject.comp", **defines, **({"SVO_NODE_LIST": 1} if listed else {}))
        # First: an out-of-date injection map is drawn here, before the pool's buffers are bound.
        shadows.bind_injection(prog, self.lattice)  # leaf positions relative to the lattice origin
        pool.bind()
        pool.leaf_position.bind_to_storage_buffer(SSBO_LEAF_POSITION)
        if pool.faces:  # directional voxels: straight from the sums (svo_inject.comp SVO_FACES)
            assert pool.leaf_albedo is not None and pool.leaf_faces is not None
            pool.leaf_albedo.bind_to_storage_buffer(SSBO_LEAF_ATTRIBUTES)
            pool.leaf_faces.bind_to_storage_buffer(SSBO_INJECT_FACES)
            if pool.leaf_emission is not None:
                pool.leaf_emission.bind_to_storage_buffer(SSBO_LEAF_EMISSION)
            set_uniforms(prog, u_fractional=int(self.fractional))
        else:
            assert pool.leaf_attributes is not None
            pool.leaf_attributes.bind_to_storage_buffer(SSBO_LEAF_ATTRIBUTES)
        pool.bind_values(0, read=False)
        if listed is not None:
            listed[0].bind_to_storage_buffer(SSBO_NODE_LIST)
            set_uniforms(prog, u_list_base=listed[1])
        set_uniforms(prog, **pool.uniforms(), u_count=L, u_lattice_origin=(0.0, 0.0, 0.0),
                     u_voxel_size=float(self.lattice.voxel_size), u_radiance_scale=float(self.radiance_scale),
                     u_emission_scale=tuple(float(x) for x in self.emission_scale), u_bias_voxels=self.bias_voxels)
        self.k.run(prog, L, 64)
        self.k.barrier()
