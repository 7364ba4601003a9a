"""SVO stage ``svo_mipmap_insert`` (``svo_mipmap_insert.comp``): interior node values = 1/8 sum of their
children (the dense grid's box filter), bottom-up. The interior bricks follow (vbct/structures/svo/bricks.py)."""

from __future__ import annotations

from vbct.gpu_scene import set_uniforms
from vbct.passes.base import Frame
from vbct.structures.svo.kernels import SvoKernels
from vbct.structures.svo.pool import NodePool, PoolUpdate


class MipmapInsert:
    def __init__(self, kernels: SvoKernels) -> None:
        self.k = kernels

    def execute(self, frame: Frame) -> bool:
        radiance: PoolUpdate = frame.read("svo_leaf_radiance")
        if radiance:
            self.insert(radiance.pool)
        frame.write("svo_node_values", PoolUpdate(radiance.pool, bool(radiance)))
        return bool(radiance)

    def insert(self, pool: NodePool) -> None:
        if not pool.leaf_total:
            return
        prog = self.k.prog("svo_mipmap_insert.comp")
        pool.bind()
        pool.bind_values(0)
        for d in range(pool.depth - 1, -1, -1):
            cnt = int(pool.level_count[d])
            if not cnt:
                continue
            set_uniforms(prog, **pool.uniforms(), u_offset=int(pool.level_offset[d]), u_count=cnt, u_level=d)
            self.k.run(prog, cnt, 256)
            self.k.barrier()
