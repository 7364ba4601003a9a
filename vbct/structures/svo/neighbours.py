"""SVO stage ``svo_neighbours`` (``svo_neighbours.comp``): 6 face neighbours per node, level by level
top-down (sibling, or child of the parent's neighbour); null where that cell is empty."""

from __future__ import annotations

from vbct.gpu_scene import set_uniforms
from vbct.passes.base import Frame
from vbct.structures.svo.kernels import SSBO_NEIGHBOURS, SvoKernels
from vbct.structures.svo.pool import NodePool, PoolUpdate


class Neighbours:
    def __init__(self, kernels: SvoKernels) -> None:
        self.k = kernels

    def execute(self, frame: Frame) -> bool:
        nodes: PoolUpdate = frame.read("svo_nodes")
        run = bool(nodes) and bool(nodes.pool.neighbours)  # a segregated pool keeps none (segregation.py)
        if run:
            self.find(nodes.pool)
        frame.write("svo_neighbours", PoolUpdate(nodes.pool, bool(nodes)))
        return run

    def find(self, pool: NodePool) -> None:
        prog = self.k.prog("svo_neighbours.comp")
        pool.bind()
        for k, buf in enumerate(pool.neighbours):
            buf.bind_to_storage_buffer(SSBO_NEIGHBOURS[k])
        for d in range(1, pool.depth + 1):
            cnt = int(pool.level_count[d])
            if not cnt:
                break
            set_uniforms(prog, **pool.uniforms(), u_offset=int(pool.level_offset[d]), u_count=cnt)
            self.k.run(prog, cnt, 256)
            self.k.barrier()
