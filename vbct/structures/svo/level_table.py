"""The SVO level table: per depth d = 0 .. K (K = min(TABLE_DEPTH, D)) and cell of that depth, the index of the
occupied node there (shaders/svo_level_table.comp); the cone tracer's ``table`` traversal (shaders/structures/
svo.glsl SVO_TABLE) reads a sample's node at min(depth, K) with one load.

Built whole after a full octree build; after a segregated update (vbct/structures/svo/segregation.py) only over
the cells of the dynamic objects' lattice boxes, this frame's and last frame's: a static node keeps its index
and its cell, so an entry changes only where a dynamic node was added or removed, and dynamic nodes lie where
the dynamic fragments' leaves are (their objects' boxes, grown by BOX_MARGIN leaves: a face record lands one
leaf past the voxel it covers). tests/test_svo_dynamic.py compares it with a whole rebuild.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vbct.gpu_scene import set_uniforms
from vbct.structures.lattice import Box
from vbct.structures.svo.kernels import SvoKernels
from vbct.structures.svo.pool import NodePool

TABLE_DEPTH = 6  # 299,593 entries (1.1 MiB); Sponza 128^3: a sample descends at most one level below it
SSBO_LEVEL_NODES = 5  # svo_level_table.comp and the tracer (structures/svo.glsl)
BOX_MARGIN = 2
TABLE_BOXES = 8  # boxes per dispatch (svo_level_table.comp SVO_TABLE_BOXES)


def table_entries(depth: int) -> int:
    """Entries of depths 0 .. depth: (8^(depth + 1) - 1) / 7."""
    return ((1 << (3 * (depth + 1))) - 1) // 7


class LevelTable:
    def __init__(self, kernels: SvoKernels, depth: int) -> None:
        self.k, self.depth = kernels, depth
        self.table_depth = min(TABLE_DEPTH, depth)
        self.buffer: Any = None
        self.pool: NodePool | None = None  # the pool the table was last built for
        self.boxes: list[Box] = []  # the dynamic boxes it was last updated over
        self.work: dict[str, int] = {}

    def build(self, pool: NodePool, boxes: list[Box] | None = None, whole: bool = True) -> None:
        """The table of ``pool``: whole, or (``whole`` False, and the table is ``pool``'s) over ``boxes`` (leaf-depth
        lattice boxes of the dynamic objects now) and the boxes of the build before, which are kept either way."""
        K, D = self.table_depth, self.depth
        whole = whole or self.pool is not pool or self.buffer is None
        if self.buffer is None or self.pool is not pool:
            self.buffer = self.k.buffer("level_table", table_entries(K) * 4)
        leaf_boxes: list[Box] = [((0, 0, 0), (1 << D,) * 3)] if whole else [*self.boxes, *(boxes or [])]
        prog = self.k.prog("svo_level_table.comp")
        pool.bind()
        self.buffer.bind_to_storage_buffer(SSBO_LEVEL_NODES)
        margin = 0 if whole else BOX_MARGIN
        lo = np.clip(np.array([b[0] for b in leaf_boxes]) - margin, 0, 1 << D)
        hi = np.clip(np.array([b[1] for b in leaf_boxes]) + margin, 0, 1 << D)
        set_uniforms(prog, **pool.uniforms())
        cells = 0
        for d in range(K + 1):  # per depth one dispatch over up to TABLE_BOXES boxes (a few dispatches, not 40)
            a = lo >> (D - d)
            size = np.maximum(-(-hi // (1 << (D - d))) - a, 0)
            for first in range(0, len(a), TABLE_BOXES):
                part = slice(first, first + TABLE_BOXES)
                ends = np.cumsum(np.prod(size[part], axis=1))
                n = int(ends[-1])
                if not n:
                    continue
                pad = TABLE_BOXES - len(ends)
                arrays = {"u_box_min": np.pad(a[part], ((0, pad), (0, 0))).astype("i4"),
                          "u_box_size": np.pad(size[part], ((0, pad), (0, 0))).astype("i4"),
                          "u_box_end": np.pad(ends, (0, pad)).astype("u4")}
                for name, value in arrays.items():  # integer arrays: set_uniforms writes float arrays
                    if name in prog:
                        prog[name].write(value.tobytes())  # type: ignore[union-attr]
                set_uniforms(prog, u_level=d, u_boxes=len(ends), u_count=n)
                self.k.run(prog, n, 256)
                cells += n
            self.k.barrier()  # depth d + 1 reads depth d's entries
        self.pool, self.boxes = pool, list(boxes or [])
        self.work["level_table_cells"] = cells

    def bind(self, units: Any) -> dict[str, object]:
        """Bind the table for the tracer (SSBO_LEVEL_NODES, claimed from ``units``); its uniforms."""
        units.ssbo(SSBO_LEVEL_NODES)
        self.buffer.bind_to_storage_buffer(SSBO_LEVEL_NODES)
        return {"u_svo_table_depth": self.table_depth}
