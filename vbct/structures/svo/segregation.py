"""Static/dynamic segregation (thesis sec. 4; issue 12 item 1): when objects move, the SVO updates what they
touch instead of rebuilding and relighting every node.

Design (directional voxels with dynamic objects; a static scene and the isotropic model keep the full build):

* **Static pool, built once.** The octree of the static geometry alone (its folded lists, fold.py), with its
  leaves' exact sums, in a pool with room after the static nodes for ``reserve_chunks`` dynamic chunks and after
  the static leaves for ``reserve_leaves`` dynamic leaves (pool.py); interior bricks of dynamic chunks follow the
  static ones, leaf bricks start after both (``NodePool.leaf_brick_base``). Kept copies: the static nodes' child
  words and the static leaves' sums.
* **Dynamic nodes from the reserved region, reset each frame.** When objects moved: the static child words and
  leaf sums come back from the kept copies (static nodes that gained dynamic children get their static pointers
  back, static leaves lose the dynamic fragments' sums), the dynamic region is cleared, and the dynamic
  fragments are inserted level by level into the static tree (svo_dynamic_insert.comp: mark, then one winner per
  node allocates its chunk or leaf) and added into the leaf sums. Past the reserved room the pool is rebuilt
  with twice the room needed (once, on the first frames).
* **Only the affected nodes are relit and refiltered** (affected.py): the leaves of the moved objects' old and
  new boxes and shadow volumes (dilated by one leaf), and of every dynamic object's box (a dynamic node's index
  changes with the insertion order, so its value is rewritten wherever it now sits) are re-injected; bricks are
  refiltered there dilated by one cell; interior nodes are re-mipped where a child changed, their bricks where
  that dilated by one cell. Each stage runs over its node list (SVO_NODE_LIST in svo_inject / svo_brick /
  svo_mipmap_insert): the same arithmetic on the same inputs as a full build, so every node ends where a full
  build at the new pose puts it, by position (node order differs). Everything else keeps last frame's values.
* A light change or the first frame selects every node; nothing is rebuilt.

The face neighbour pointers (svo_neighbours.comp) are not kept for a segregated pool: nothing samples them
(bricks climb parent pointers).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vbct.errors import VbctError
from vbct.gpu_scene import set_uniforms
from vbct.passes.voxelize import Lattice
from vbct.shadow_regions import ShadowInvalidation
from vbct.structures.lattice import Box, lattice_box, object_world_bounds, parts_bounds
from vbct.structures.region import Region, invalidated_voxels
from vbct.structures.svo.affected import AffectedNodes, Selection
from vbct.structures.svo.fragments import FragmentList
from vbct.structures.svo.kernels import SSBO_FRAGMENT_NODES, SSBO_FRAGMENTS, SvoKernels
from vbct.structures.svo.leaves import Leaves
from vbct.structures.svo.nodes import NodeBuilder
from vbct.structures.svo.pool import NodePool

SSBO_DYNAMIC_COUNT = 1  # svo_dynamic_insert.comp: chunks, leaves, overflow, pending fragments
SSBO_PENDING = 6  # svo_dynamic_insert.comp: the fragments whose leaf is new
SSBO_LEAF_SET = 7  # svo_dynamic_insert.comp: the hash set of new leaves' positions
SSBO_DESCENT_TABLE = 0  # svo_dynamic_insert.comp: per cell of depth TABLE_DEPTH, the static path's deepest node
# The descent table's depth: 6 (64^3 cells, 1 MiB) or the leaves' when shallower. The walk and the sums' pass
# then descend at most D - 6 levels (Sponza 128^3: 205k mover records each descended 7 levels from the root,
# two thirds of the walk's time on llvmpipe, where every node read is a scalarised gather).
TABLE_DEPTH = 6
AT_DEPTH_NODES = 1 << 27  # shaders/structures/svo.glsl SVO_AT_NODE: node | depth << 27 words hold nodes below this
SUM_STRIDES = {"albedo": 16, "faces": 52, "emission": 16}  # bytes per leaf of each sum buffer
MIN_RESERVE = 1024


class Segregation:
    def __init__(self, kernels: SvoKernels, nodes: NodeBuilder, leaves: Leaves, lattice: Lattice,
                 dynamic_objects: list[Any]) -> None:
        self.k, self.nodes, self.leaves, self.lattice = kernels, nodes, leaves, lattice
        self.depth = nodes.depth
        self.objects = dynamic_objects
        self.local_boxes = [parts_bounds(o.parts) for o in dynamic_objects]
        self.affected = AffectedNodes(kernels, self.depth)
        self.pool: NodePool | None = None
        self.static_key: tuple[str, ...] = ()
        self.reserve = (0, 0)
        self.used = (0, 0)  # dynamic chunks and leaves of the current insertion
        self.dynamic_ranges: list[tuple[int, int]] = [(0, 0)] * (self.depth + 1)  # per depth: dynamic nodes
        self.rebuilt = True  # the pool was (re)built: the next selection takes every node
        self.selection: Selection | None = None
        self.table_depth = min(TABLE_DEPTH, self.depth)
        self.table: Any = None  # the static tree's descent table (_descent_table)
        self.work: dict[str, int] = {}

    # --- topology ----------------------------------------------------------------------------------------
    def update(self, static: list[FragmentList], dynamic: list[FragmentList]) -> NodePool:
        """The static pool (built when the static lists changed) with this frame's dynamic fragments inserted."""
        key = tuple(f.name for f in static)
        if self.pool is None or key != self.static_key:
            self.static_key = key
            self._build_static(static, self._initial_reserve(dynamic))
        while True:
            need = self._insert(dynamic)
            if need is None:
                break
            self._build_static(static, (2 * need[0] + MIN_RESERVE, 2 * need[1] + MIN_RESERVE))
        assert self.pool is not None
        return self.pool

    def _initial_reserve(self, dynamic: list[FragmentList]) -> tuple[int, int]:
        """Room for the objects' surfaces: per object 6 d^2 leaves (d: its box diagonal in leaves at its largest
        keyframe scale), as many chunks; a power of two. From the objects alone, never their pose, so that every
        pose lays the pool out alike (the brick pool's layout moves the sampler's rounding)."""
        leaves = MIN_RESERVE
        for obj, (lo, hi) in zip(self.objects, self.local_boxes, strict=True):
            scale = max(abs(k.scale) for k in obj.animation.keyframes)
            d = float(np.linalg.norm(np.asarray(hi) - np.asarray(lo))) * scale / self.lattice.voxel_size
            leaves += 6 * int(np.ceil(d)) ** 2
        room = 1 << (leaves - 1).bit_length()
        return (room, room)

    def _build_static(self, static: list[FragmentList], reserve: tuple[int, int]) -> None:
        k, ctx = self.k, self.k.gpu.ctx
        pool = self.nodes.construct(static, reserve=reserve)
        self.leaves.accumulate(pool, static)
        self.static_child = k.buffer("static_child", pool.node_count * 4)
        ctx.copy_buffer(self.static_child, pool.node_child, size=pool.node_count * 4)
        self.static_sums = {}
        for name, buf in self._sums(pool).items():
            size = pool.leaf_total * SUM_STRIDES[name]
            self.static_sums[name] = k.buffer(f"static_{name}", size)
            if size:
                ctx.copy_buffer(self.static_sums[name], buf, size=size)
        self.pool, self.reserve, self.used, self.rebuilt = pool, reserve, (0, 0), True
        self._descent_table(pool)
        self.work["static_builds"] = self.work.get("static_builds", 0) + 1

    def _descent_table(self, pool: NodePool) -> None:
        """Per cell of depth K = min(TABLE_DEPTH, D) of the static tree: its path's deepest node and that node's
        depth (svo_dynamic_insert.comp phase 3); the walk starts there, and stops where a descent from the root
        would (the table is the static tree's, which the dynamic insertion only extends)."""
        if pool.node_count + pool.reserve_chunks * 8 >= AT_DEPTH_NODES:
            raise VbctError(f"SVO {self.k.n}^3: {pool.node_count:,} nodes and room for {8 * pool.reserve_chunks:,} "
                            f"dynamic ones, more than the {AT_DEPTH_NODES:,} a node-and-depth word holds; use a "
                            f"smaller --voxels")
        cells = 1 << (3 * self.table_depth)
        self.table = self.k.buffer("descent_table", cells * 4)
        prog = self.k.prog("svo_dynamic_insert.comp", SVO_INSERT_PHASE=3)
        pool.bind()
        self.table.bind_to_storage_buffer(SSBO_DESCENT_TABLE)
        set_uniforms(prog, **pool.uniforms(), u_count=cells, u_table_depth=self.table_depth)
        self.k.run(prog, cells, 256)
        self.k.barrier()

    @staticmethod
    def _sums(pool: NodePool) -> dict[str, Any]:
        sums = {"albedo": pool.leaf_albedo, "faces": pool.leaf_faces, "emission": pool.leaf_emission}
        return {k: v for k, v in sums.items() if v is not None}

    def _reset(self, pool: NodePool) -> None:
        """Back to the static pool: static child words and sums from the kept copies, the dynamic region zeroed."""
        ctx = self.k.gpu.ctx
        P, L = pool.node_count, pool.leaf_total
        ctx.copy_buffer(pool.node_child, self.static_child, size=P * 4)
        chunks, leaves = self.used
        if chunks:
            pool.node_child.clear(size=8 * chunks * 4, offset=P * 4)
        for name, buf in self._sums(pool).items():
            stride = SUM_STRIDES[name]
            if L:
                ctx.copy_buffer(buf, self.static_sums[name], size=L * stride)
            if leaves:
                buf.clear(size=leaves * stride, offset=L * stride)
        self.used = (0, 0)

    def _insert(self, dynamic: list[FragmentList]) -> tuple[int, int] | None:
        """Reset, then insert the dynamic fragments and add their sums; None, or the room needed past the
        reserve."""
        pool = self.pool
        assert pool is not None
        self._reset(pool)
        k, D, P = self.k, self.depth, pool.node_count
        lists = [f for f in dynamic if f.count]
        count = k.buffer("dynamic_count", 16, zero=True)
        pending = self._walk(pool, lists, count)
        uniforms = dict(pool.uniforms(), u_first_node=P, u_chunk_cap=pool.reserve_chunks,
                        u_leaf_base=pool.leaf_total, u_leaf_cap=pool.reserve_leaves)
        phases = [k.prog("svo_dynamic_insert.comp", SVO_INSERT_PHASE=p) for p in (0, 1)]
        # The chunk counter after each depth, copied on the GPU (one read-back at the end, not one a depth).
        snapshots = k.buffer("dynamic_snapshots", 4 * (D + 1), zero=True)
        for d in range(1, D + 1):
            for prog in phases:
                for f, base, n in pending:
                    self._bind_insert(pool, f, count)
                    set_uniforms(prog, **uniforms, u_count=n, u_pending_base=base, u_level=d)
                    k.run(prog, n, 256)
                k.barrier()
            k.gpu.ctx.copy_buffer(snapshots, count, size=4, write_offset=4 * d)
        after = np.minimum(np.frombuffer(snapshots.read(), np.uint32).astype(np.int64), pool.reserve_chunks)
        # Chunks allocated at depth e - 1 hold the nodes of depth e (the root's chunk is static).
        ranges = [(P + 8 * int(after[e - 2]), 8 * int(after[e - 1] - after[e - 2])) if e >= 2 else (0, 0)
                  for e in range(D + 1)]
        got = np.frombuffer(count.read(16), np.uint32).astype(np.int64)
        self.used = (min(int(got[0]), pool.reserve_chunks), min(int(got[1]), pool.reserve_leaves))
        if got[2]:
            return int(got[0]), int(got[1])
        self.dynamic_ranges = ranges
        self.leaves.add(pool, lists, descend=True)
        self.work.update(dynamic_chunks=int(got[0]), dynamic_leaves=int(got[1]), dynamic_fragments_pending=int(got[3]))
        return None

    def _bind_insert(self, pool: NodePool, f: FragmentList, count: Any) -> None:
        pool.bind()
        self.table.bind_to_storage_buffer(SSBO_DESCENT_TABLE)
        count.bind_to_storage_buffer(SSBO_DYNAMIC_COUNT)
        self.pending.bind_to_storage_buffer(SSBO_PENDING)
        f.buffer.bind_to_storage_buffer(SSBO_FRAGMENTS)
        assert f.nodes is not None
        f.nodes.bind_to_storage_buffer(SSBO_FRAGMENT_NODES)

    def _walk(self, pool: NodePool, lists: list[FragmentList], count: Any) -> list[tuple[FragmentList, int, int]]:
        """Every fragment down the existing tree (svo_dynamic_insert.comp, walk); per list, (list, first pending
        entry, pending fragments): one fragment per leaf that does not exist yet."""
        k = self.k
        fragments = sum(f.count for f in lists)
        slots = 1 << max(4, (2 * fragments - 1).bit_length())
        self.pending = k.buffer("pending", fragments * 4)
        self.leaf_set = k.buffer("leaf_set", slots * 4, zero=True)
        walk = k.prog("svo_dynamic_insert.comp", SVO_INSERT_PHASE=2)
        out, base = [], 0
        for i, f in enumerate(lists):
            assert f.stride == 1
            k.release(f"fragment_nodes_d{i}")
            f.nodes = k.buffer(f"fragment_nodes_d{i}", f.count * 4)
            self._bind_insert(pool, f, count)
            self.leaf_set.bind_to_storage_buffer(SSBO_LEAF_SET)
            set_uniforms(walk, **pool.uniforms(), u_count=f.count, u_pending_base=base, u_set_mask=slots - 1,
                         u_table_depth=self.table_depth)
            k.run(walk, f.count, 256)
            k.barrier()
            total = int(np.frombuffer(count.read(4, offset=12), np.uint32)[0])
            if total > base:
                out.append((f, base, total - base))
            base = total
        return out

    # --- affected nodes ----------------------------------------------------------------------------------
    def region(self, invalid: ShadowInvalidation, time: float) -> Region | None:
        """The leaves whose value changes (affected.py): old and new boxes and their shadow volumes, and every
        dynamic object's box now (its nodes were re-inserted): the dense grid's ``invalidated_voxels`` over the
        leaves (each volume over its own bounds' voxels, this frame's slab of any deferred one), dilated by one."""
        n = 1 << self.depth
        boxes = self.object_boxes(time) + [lattice_box(self.lattice, lo, hi, n) for lo, hi in invalid.boxes]
        return invalidated_voxels(self.lattice, n, invalid, tuple(boxes))

    def object_boxes(self, time: float) -> list[Box]:
        """Every dynamic object's lattice box (leaves) at ``time``."""
        n = 1 << self.depth
        return [lattice_box(self.lattice, *object_world_bounds(o, time, b), n)
                for o, b in zip(self.objects, self.local_boxes, strict=True)]

    def select(self, everything: bool, region: Region | None) -> Selection:
        """This frame's node lists: every node (``everything``), or those the region marks."""
        pool = self.pool
        assert pool is not None
        if not everything and region is not None:
            self.affected.upload(region)
        ranges = [[(int(pool.level_offset[d]), int(pool.level_count[d])), self.dynamic_ranges[d]]
                  for d in range(self.depth + 1)]
        ranges = [[r for r in rs if r[1] > 0] for rs in ranges]
        if not everything and region is None:  # nothing of what moved is inside the lattice
            ranges = [[] for _ in ranges]
        sel = self.affected.select(pool, ranges, everything)
        self.rebuilt = False
        self.selection = sel
        D = self.depth
        self.work.update(leaves_injected=int(sel.values[D]), leaf_bricks_filtered=int(sel.bricks[D]),
                         nodes_remipped=int(sel.values[:D].sum()), interior_bricks_filtered=int(sel.bricks[:D].sum()),
                         region_leaves=region.voxels if region is not None and not everything else -1)
        return sel
