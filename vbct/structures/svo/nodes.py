"""SVO stage 2 (first half of ``svo_octree``): the node build, level by level, top-down (Cozzi & Riccio's
flag / allocate / initialise), into an exactly sized pool; then the per-node arrays and parent pointers.

flag (``svo_flag.comp``: each fragment ORs the occupied bit into its cell's node, one step below the node it
found one level up) -> allocate (``svo_scan.comp``: an exclusive prefix sum over the level's occupied flags;
the total sizes the next level, the rank is the chunk index) -> initialise (same pass: child pointer, the 8
new children zeroed). No spin locks and no per-node mutexes anywhere: flags are idempotent atomicOr, the
allocation is a scan with work-group barriers, so nothing waits on another invocation's progress and
llvmpipe (work-group lanes run as SIMD lanes of one thread, where a spinning lane starves the lane holding the
lock) cannot deadlock; neither can SIMT GPUs. Pool order within a level is Morton order by construction
(a child's code is its parent's code << 3 | child index), so the scan ranks reproduce
``svo_reference.py``'s Morton-ordered chunk allocation exactly and arrays compare index by index.
The pool grows in a scratch buffer while levels are counted and is then copied into the exactly sized
``node_child`` (``svo_parent.comp`` then writes the parent pointers).
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from vbct.errors import VbctError
from vbct.gl_limits import supported_3d_texture_size
from vbct.gpu_scene import set_uniforms
from vbct.structures.svo.fragments import FragmentList
from vbct.structures.svo.kernels import (
    FACE_BRICK_TEXELS,
    LEAF_FACE_SUMS,
    NEIGHBOUR_NAMES,
    SCAN_BLOCK,
    SSBO_BLOCK_SUMS,
    SSBO_LEVEL_OCCUPIED,
    SSBO_NODE_CHILD,
    SvoKernels,
)
from vbct.structures.svo.pool import NodePool

# Everything a build replaces (the fragment lists and their per-fragment nodes are the fragment stage's).
POOL_BUFFERS = ("node_child", "node_parent", "levels", "bricks", "node_values", "node_faces", "block_sums",
                "level_occupied",
                *(f"node_neighbour_{k}" for k in NEIGHBOUR_NAMES),
                *(f"leaf_{k}" for k in ("albedo", "normal", "emission", "position", "attributes", "faces")))
SCRATCH = ("scratch_nodes_a", "scratch_nodes_b")


class _Levels:
    """Per-depth occupied / offset / count while the levels are built."""

    def __init__(self, depth: int) -> None:
        self.occ = np.zeros(depth + 1, np.int64)
        self.offset = np.zeros(depth + 1, np.int64)
        self.count = np.zeros(depth + 1, np.int64)
        self.occ[0], self.count[0] = 1, 1
        self.offset[1], self.count[1] = 1, 8


class _Scratch:
    """The growing node pool of a build: doubling within one binding, keeping what is built."""

    def __init__(self, k: SvoKernels) -> None:
        self.k, self.which, self.capacity = k, 0, 1 << 12
        self.buffer = k.buffer(SCRATCH[0], self.capacity * 4)
        root = np.zeros(9, np.uint32)
        root[0] = 0x80000000 | 1
        self.buffer.write(root.tobytes())

    def grow(self, need: int, keep: int) -> bool:
        if need <= self.capacity:
            return False
        self.capacity = max(need, min(2 * self.capacity, self.k.max_binding_bytes // 4))
        self.which = 1 - self.which
        bigger = self.k.buffer(SCRATCH[self.which], self.capacity * 4)
        self.k.gpu.ctx.copy_buffer(bigger, self.buffer, size=keep * 4)
        self.k.release(SCRATCH[1 - self.which])
        self.buffer = bigger
        return True


class NodeBuilder:
    def __init__(self, kernels: SvoKernels, depth: int, emission: bool) -> None:
        self.k, self.depth, self.emission = kernels, depth, emission
        self.pool = NodePool.empty(kernels, depth)  # the current pool (the root alone until the first build)

    def construct(self, lists: list[FragmentList] | tuple[FragmentList, ...],
                  reserve: tuple[int, int] = (0, 0)) -> NodePool:
        """Flag / allocate / initialise, level by level, into an exactly sized node pool; ``reserve``: room for
        that many dynamic chunks and leaves after the static ones (vbct/structures/svo/segregation.py)."""
        for name in POOL_BUFFERS:
            self.k.release(name)
        if sum(f.count for f in lists) == 0 and not any(reserve):
            return self._finish(NodePool.empty(self.k, self.depth))
        D = self.depth
        levels = _Levels(D)
        scratch = _Scratch(self.k)
        for i, f in enumerate(lists):
            self.k.release(f"fragment_nodes{i}")
            f.nodes = self.k.buffer(f"fragment_nodes{i}", f.count * 4)
        result = self.k.buffer("level_occupied", 4 * 16, zero=True)
        block_sums = self.k.buffer("block_sums", 4 * 1024)
        for d in range(1, D + 1):
            self._flag(scratch.buffer, lists, d)
            block_sums = self._scan(levels, d, block_sums, result, scratch)
        node_count = int(levels.offset[D] + levels.count[D])
        node_child = self.k.buffer("node_child", (node_count + 8 * reserve[0]) * 4, zero=any(reserve))
        self.k.gpu.ctx.copy_buffer(node_child, scratch.buffer, size=node_count * 4)
        for name in SCRATCH:
            self.k.release(name)
        self.k.release("block_sums")
        return self._finish(NodePool(D, node_child, levels.occ, levels.offset, levels.count,
                                     reserve_chunks=int(reserve[0]), reserve_leaves=int(reserve[1])))

    def _flag(self, scratch: moderngl.Buffer, lists: list[FragmentList] | tuple[FragmentList, ...], d: int) -> None:
        """Each fragment marks its cell's node at depth d occupied."""
        flag = self.k.prog("svo_flag.comp")
        scratch.bind_to_storage_buffer(SSBO_NODE_CHILD)
        self.k.run_per_fragment(flag, lists, **_build_uniforms(self.depth), u_level=d)
        self.k.barrier()

    def _scan(self, lv: _Levels, d: int, block_sums: moderngl.Buffer, result: moderngl.Buffer,
              scratch: _Scratch) -> moderngl.Buffer:
        """Allocate depth d's children (a prefix sum over its occupied flags) and initialise them."""
        D, ctx = self.depth, self.k.gpu.ctx
        scans = [self.k.prog("svo_scan.comp", SCAN_PHASE=p) for p in range(3)]
        blocks = -(-int(lv.count[d]) // SCAN_BLOCK)
        if blocks * 4 > block_sums.size:
            block_sums = self.k.buffer("block_sums", blocks * 4)
        block_sums.bind_to_storage_buffer(SSBO_BLOCK_SUMS)
        result.bind_to_storage_buffer(SSBO_LEVEL_OCCUPIED)
        uniforms = dict(_build_uniforms(D), u_offset=int(lv.offset[d]), u_count=int(lv.count[d]), u_blocks=blocks,
                        u_chunk_base=int(lv.occ[:d].sum()), u_is_leaf=int(d == D), u_result=d)
        for p in (0, 1):
            set_uniforms(scans[p], **uniforms)
            scans[p].run(blocks if p == 0 else 1)
            ctx.memory_barrier()
        lv.occ[d] = int(np.frombuffer(result.read(4, offset=4 * d), np.uint32)[0])
        if d < D:
            lv.offset[d + 1] = lv.offset[d] + lv.count[d]
            lv.count[d + 1] = 8 * lv.occ[d]
            if scratch.grow(int(lv.offset[d + 1] + lv.count[d + 1]), keep=int(lv.offset[d + 1])):
                scratch.buffer.bind_to_storage_buffer(SSBO_NODE_CHILD)
                block_sums.bind_to_storage_buffer(SSBO_BLOCK_SUMS)
        set_uniforms(scans[2], **uniforms)
        scans[2].run(blocks)
        ctx.memory_barrier()
        return block_sums

    def _finish(self, pool: NodePool) -> NodePool:
        """Allocate the exactly sized per-node and per-brick arrays; parent pointers."""
        k, P, B, L = self.k, pool.node_capacity, pool.brick_capacity, pool.leaf_capacity
        levels = np.stack([pool.level_offset, pool.level_count, pool.occupied_counts,
                           np.concatenate([[0], np.cumsum(pool.occupied_counts)[:-1]])], axis=1).astype(np.uint32)
        k.gpu.memory.buffer(k.group, "svo_levels", data=levels.tobytes(), replace=True)
        pool.node_parent = k.buffer("node_parent", P * 4, zero=True)
        if not (pool.reserve_chunks or pool.reserve_leaves):  # segregated: none kept (bricks climb parents)
            pool.neighbours = [k.buffer(f"node_neighbour_{n}", P * 4, zero=True) for n in NEIGHBOUR_NAMES]
        pool.leaf_albedo = k.buffer("leaf_albedo", L * 16, zero=True)
        pool.leaf_emission = k.buffer("leaf_emission", L * 16, zero=True) if self.emission else None
        pool.leaf_position = k.buffer("leaf_position", L * 4, zero=True)
        pool.faces = k.faces
        if k.faces:  # the leaves' face sums replace normals and attributes; node values: an image (below)
            pool.leaf_faces = k.buffer("leaf_faces", L * LEAF_FACE_SUMS * 4, zero=True)
        else:
            pool.node_values = k.buffer("node_values", B * 16, zero=True)
            pool.leaf_normal = k.buffer("leaf_normal", L * 16, zero=True)
            pool.leaf_attributes = k.buffer("leaf_attributes", L * 16, zero=True)
        texels, blocks = (FACE_BRICK_TEXELS, (3, 2, 1)) if k.faces else (3, (1, 1, 1))
        max_3d = supported_3d_texture_size(k.gpu.caps.max_3d_texture_size)
        pool.brick_cols = brick_columns(B, max_3d, k.n, texels, blocks)
        size = tuple(texels * c * b for c, b in zip(pool.brick_cols, blocks, strict=True))
        pool.bricks = k.gpu.memory.texture3d(k.group, "svo_bricks", size, 4, "f2", replace=True)
        pool.bricks.filter = (moderngl.LINEAR, moderngl.LINEAR)
        if k.faces:  # every occupied node's six faces are written (injection, insert) before they are read
            cx, cy, cz = pool.brick_cols
            pool.node_faces = k.gpu.memory.texture3d(k.group, "svo_node_faces", (6 * cx, cy, cz), 4, "f2",
                                                     replace=True)
        interior = int(pool.level_offset[self.depth]) if self.depth else 0
        if pool.node_count > 1 and interior:
            prog = k.prog("svo_parent.comp")
            pool.bind()
            set_uniforms(prog, **pool.uniforms(), u_count=interior)
            k.run(prog, interior, 256)
            k.barrier()
        self.pool = pool
        return pool


def _build_uniforms(depth: int) -> dict[str, object]:
    """Pool uniforms while the levels are built (no bricks yet)."""
    return {"u_svo_depth": depth, "u_svo_leaf_brick_base": 0, "u_svo_brick_cols": (1, 1)}


def brick_columns(bricks: int, max_3d: int, n: int, texels: int = 3,
                  blocks: tuple[int, int, int] = (1, 1, 1)) -> tuple[int, int, int]:
    """Bricks per axis of the brick pool (texels^3 each, in blocks[a] face blocks along axis a): as near a cube
    as the 3D texture limit allows."""
    per_axis = [max(1, max_3d // (texels * b)) for b in blocks]
    cx = max(1, min(per_axis[0], math.ceil(bricks ** (1 / 3))))
    cy = max(1, min(per_axis[1], math.ceil(math.sqrt(bricks / cx))))
    cz = max(1, math.ceil(bricks / (cx * cy)))
    if cz > per_axis[2]:
        raise VbctError(f"SVO {n}^3: {bricks:,} bricks do not fit a {max_3d}^3 brick pool texture; use a smaller "
                        f"--voxels")
    return (cx, cy, cz)
