"""Directional voxels: the static geometry's fragment lists folded into one record per static leaf.

Conservative coverage and per-face records give ~18 records a leaf (Sponza 128^3: 3.46M for 189k leaves); the
static lists are kept because every move of a dynamic object rebuilds the octree from all lists. Folded once
into their leaves' exact integer sums (``svo_aggregate.comp``: 24 uints a leaf), a rebuild reads one record a
static leaf and the static lists are freed; the sums, being integers, come out bit-identical to a build from
the fragments (svo_leaf_accumulate.comp adds a folded record's sums where nonzero, svo_flag.comp reads its
position with the record stride).
"""

from __future__ import annotations

from vbct.gpu_scene import set_uniforms
from vbct.structures.lattice import whole
from vbct.structures.svo.fragments import FragmentList
from vbct.structures.svo.kernels import (
    MEM_PREFIX,
    SSBO_FRAGMENTS,
    SSBO_LEAF_ALBEDO,
    SSBO_LEAF_EMISSION,
    SSBO_LEAF_FACES,
    SSBO_LEAF_POSITION,
    SvoKernels,
)
from vbct.structures.svo.leaves import Leaves
from vbct.structures.svo.nodes import NodeBuilder

FOLDED_UINTS = 24  # shaders/structures/svo.glsl SVO_AGGREGATE_UINTS
FOLDED_STRIDE = FOLDED_UINTS // 4  # uvec4 per folded record


class StaticFold:
    """``FragmentLists.fold`` for directional voxels: static lists -> folded lists (each within one binding)."""

    def __init__(self, kernels: SvoKernels, nodes: NodeBuilder, leaves: Leaves, max_list_bytes: int) -> None:
        self.k, self.nodes, self.leaves, self.max_list_bytes = kernels, nodes, leaves, max_list_bytes

    def __call__(self, lists: list[FragmentList]) -> list[FragmentList]:
        pool = self.nodes.construct(lists)  # the static leaves alone (the next build replaces this pool)
        self.leaves.accumulate(pool, lists)
        L = pool.leaf_total
        mem = self.k.gpu.memory
        for f in lists:
            mem.release(f.name)
        per_list = max(1, self.max_list_bytes // (FOLDED_UINTS * 4))
        folded: list[FragmentList] = []
        assert pool.leaf_albedo is not None and pool.leaf_faces is not None and pool.leaf_position is not None
        prog = self.k.prog("svo_aggregate.comp", **({"HAS_EMISSION": 1} if pool.leaf_emission is not None else {}))
        for i, first in enumerate(range(0, L, per_list)):
            count = min(per_list, L - first)
            name = f"fragments_f{i}"
            buf = self.k.buffer(name, count * FOLDED_UINTS * 4)
            pool.bind()
            pool.leaf_position.bind_to_storage_buffer(SSBO_LEAF_POSITION)
            pool.leaf_albedo.bind_to_storage_buffer(SSBO_LEAF_ALBEDO)
            pool.leaf_faces.bind_to_storage_buffer(SSBO_LEAF_FACES)
            if pool.leaf_emission is not None:
                pool.leaf_emission.bind_to_storage_buffer(SSBO_LEAF_EMISSION)
            buf.bind_to_storage_buffer(SSBO_FRAGMENTS)
            set_uniforms(prog, **pool.uniforms(), u_first=first, u_count=count)
            self.k.run(prog, count, 256)
            self.k.barrier()
            folded.append(FragmentList(buf, None, count, whole(self.k.n), MEM_PREFIX + name, FOLDED_STRIDE))
        return folded
