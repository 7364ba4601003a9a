"""SVO stage ``svo_mipmap_insert`` (``svo_mipmap_insert.comp``): interior node values = 1/8 sum of their
children (the dense grid's box filter), bottom-up. The interior bricks follow (vbct/structures/svo/bricks.py)."""

from __future__ import annotations

from typing import Any

from vbct.gpu_scene import set_uniforms
from vbct.passes.base import Frame
from vbct.structures.svo.kernels import SSBO_NODE_LIST, SvoKernels
from vbct.structures.svo.pool import NodePool, PoolUpdate


class MipmapInsert:
    def __init__(self, kernels: SvoKernels) -> None:
        self.k = kernels
        self.segregation: Any = None  # static/dynamic segregation (segregation.py): the listed nodes only

    def execute(self, frame: Frame) -> bool:
        radiance: PoolUpdate = frame.read("svo_leaf_radiance")
        if radiance:
            self.insert(radiance.pool)
        frame.write("svo_node_values", PoolUpdate(radiance.pool, bool(radiance)))
        return bool(radiance)

    def insert(self, pool: NodePool) -> None:
        sel = self.segregation.selection if self.segregation is not None else None
        if not pool.leaf_total and sel is None:
            return
        prog = self.k.prog("svo_mipmap_insert.comp", **({"SVO_NODE_LIST": 1} if sel is not None else {}))
        pool.bind()
        pool.bind_values(0)
        for d in range(pool.depth - 1, -1, -1):
            cnt = int(pool.level_count[d])
            if sel is not None:
                buf, first, cnt = sel.listed(d, bricks=False)
                buf.bind_to_storage_buffer(SSBO_NODE_LIST)
                set_uniforms(prog, u_list_base=first)
            if not cnt:
                continue
            set_uniforms(prog, **pool.uniforms(), u_offset=int(pool.level_offset[d]), u_count=cnt, u_level=d)
            self.k.run(prog, cnt, 256)
            self.k.barrier()
