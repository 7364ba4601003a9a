"""SVO bricks (``svo_brick.comp``): a node's 3x3x3 brick from the node values around it. Bricks gather 26
neighbours (found exactly: from the level table when the tracer keeps one, level_table.py, else by climbing to the
lowest common ancestor and descending), so they follow
svo_reference's brick rule exactly also for sparse shapes where the classic 3-pass face exchange loses
diagonal contributions. ``svo_radiance_filter`` makes the leaf bricks, ``svo_mipmap_filter`` the interior
ones (after ``svo_mipmap_insert``, vbct/structures/svo/mipmap.py)."""

from __future__ import annotations

from typing import Any

import moderngl

from vbct.gpu_scene import set_uniforms
from vbct.passes.base import Frame
from vbct.structures.svo.kernels import SSBO_NODE_LIST, SvoKernels
from vbct.structures.svo.level_table import SSBO_LEVEL_NODES
from vbct.structures.svo.pool import NodePool, PoolUpdate


class Bricks:
    def __init__(self, kernels: SvoKernels, structure: Any) -> None:
        self.k, self.structure = kernels, structure
        # Static/dynamic segregation (segregation.py): when set, only the listed nodes of each depth.
        self.segregation: Any = None

    def _listed(self, d: int) -> tuple[moderngl.Buffer, int, int] | None:
        sel = self.segregation.selection if self.segregation is not None else None
        return sel.listed(d, bricks=True) if sel is not None else None

    def leaf_pass(self, frame: Frame) -> bool:
        """``svo_radiance_filter``: the leaf bricks, where the leaves were injected this frame."""
        radiance: PoolUpdate = frame.read("svo_leaf_radiance")
        frame.read("svo_neighbours")  # the bricks' gather walks the neighbour pointers found there
        if radiance:
            self.filter_level(radiance.pool, radiance.pool.depth, self._listed(radiance.pool.depth))
        frame.write("svo_leaf_bricks", PoolUpdate(radiance.pool, bool(radiance)))
        return bool(radiance)

    def interior_pass(self, frame: Frame) -> bool:
        """``svo_mipmap_filter``: the interior bricks, bottom-up, where the node values changed; the SVO is
        then complete and published as ``voxels``."""
        values: PoolUpdate = frame.read("svo_node_values")
        frame.read("svo_leaf_bricks")
        if values:
            for d in range(values.pool.depth - 1, -1, -1):
                self.filter_level(values.pool, d, self._listed(d))
        frame.write("voxels", self.structure)
        return bool(values)

    def filter_level(self, pool: NodePool, d: int, listed: tuple[moderngl.Buffer, int, int] | None = None) -> None:
        """Bricks of depth d from the node values (radiance filter at d = D, mipmap filter above); ``listed``
        (node list, first entry, count): those nodes only."""
        cnt = int(pool.level_count[d]) if listed is None else listed[2]
        if not cnt or pool.bricks is None or (listed is None and not pool.leaf_total):
            return
        table = self.structure.level_table if self.structure.traversal == "table" else None
        if table is not None and table.pool is not pool:
            table = None  # not this pool's (a static fold's throwaway pool)
        prog = self.k.prog("svo_brick.comp", **({"SVO_NODE_LIST": 1} if listed else {}),
                           **({"SVO_BRICK_TABLE": 1} if table is not None else {}))
        pool.bind()
        if table is not None:  # the neighbours' nodes from the tracer's level table (level_table.py)
            table.buffer.bind_to_storage_buffer(SSBO_LEVEL_NODES)
            set_uniforms(prog, u_table_depth=table.table_depth)
        if listed is not None:
            listed[0].bind_to_storage_buffer(SSBO_NODE_LIST)
            set_uniforms(prog, u_list_base=listed[1])
        pool.bind_values(1, write=False)
        pool.bricks.bind_to_image(0, read=False, write=True)
        set_uniforms(prog, **pool.uniforms(), u_offset=int(pool.level_offset[d]), u_count=cnt, u_level=d)
        self.k.run(prog, cnt, 64)
        self.k.barrier()
