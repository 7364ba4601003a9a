"""Sparse voxel octree (thesis ch. 3-4, Crassin-style) built entirely on the GPU, traced by the shared cone tracer.

Static passes (names = Table 5.2 of the thesis):

* ``svo_voxel_list``: the shared voxelizer's ``count`` mode sizes the fragment list exactly, then ``append``
  fills it (uvec4 per fragment, positions packed 10 bits per axis: at most 1024^3 leaves). llvmpipe caps one
  SSBO binding at 128 MiB (8 Mi fragments): past that the lattice is cut into x slabs (counted, bisected until
  each fits) and each slab gets its own list; every later pass loops over the lists.
* ``svo_octree``: level by level, top-down (Cozzi & Riccio's flag / allocate / initialise):
  flag (``svo_flag.comp``: each fragment ORs the occupied bit into its cell's node, one step below the node it
  found one level up) -> allocate (``svo_scan.comp``: an exclusive prefix sum over the level's occupied flags;
  the total sizes the next level, the rank is the chunk index) -> initialise (same pass: child pointer, the 8
  new children zeroed). No spin locks and no per-node mutexes anywhere: flags are idempotent atomicOr, the
  allocation is a scan with work-group barriers, so nothing waits on another invocation's progress and
  llvmpipe (work-group lanes run as SIMD lanes of one thread, where a spinning lane starves the lane holding the
  lock) cannot deadlock; neither can SIMT GPUs. Pool order within a level is Morton order by construction
  (a child's code is its parent's code << 3 | child index), so the scan ranks reproduce
  ``svo_reference.py``'s Morton-ordered chunk allocation exactly and arrays compare index by index.
  The pool grows in a scratch buffer while levels are counted and is then copied into an exactly sized node
  pool. Then parent pointers, and the leaves: exact integer sums per leaf (the dense grid's scheme) and the
  resolve to albedo / normal / emission.
* ``svo_neighbours``: 6 face neighbours per node, level by level top-down (sibling, or child of the parent's
  neighbour); null where that cell is empty.
* ``svo_inject``: light into the leaves (the shared injection's formulas at each leaf centre, shadow maps).
  Reruns alone when the lights change; the structure stays.
* ``svo_radiance_filter``: leaf bricks; ``svo_mipmap_insert``: interior node values = 1/8 sum of children
  (dense box filter); ``svo_mipmap_filter``: interior bricks. Bricks gather 26 neighbours (found exactly by
  climbing to the lowest common ancestor and descending), so they follow svo_reference's brick rule exactly
  also for sparse shapes where the classic 3-pass face exchange loses diagonal contributions.

Node layout (structure of arrays, one SSBO each so that every binding stays under 128 MiB):
``node_child`` (bit 31 occupied, bits 0..30 child chunk's first node -- or, for a leaf, its leaf index),
``node_parent``, six ``node_neighbour_*`` arrays (X+ X- Y+ Y- Z+ Z-), ``levels`` (per depth: offset,
count, occupied, first chunk). Node values (premultiplied radiance * radiance_scale, opacity; float32) and
bricks are per occupied node, indexed by brick index = owned chunk index (interior) or chunk count + leaf
index (leaves). Brick pool: RGBA16F 3D texture of 3x3x3 bricks, texel (a,b,c) of a node at the cell point
q + (a,b,c)/2, so hardware trilinear filtering reproduces the dense mip chain's trilinear field inside
occupied cells.

Tracing (shaders/structures/svo.glsl): descend to the depth of the cone diameter, quadrilinear between it and
its parent; ``cached`` restarts from the previous sample's node via parent pointers, ``topdown`` descends
from the root every sample (RenderSettings.svo_traversal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import moderngl
import numpy as np

from vbct.errors import VbctError
from vbct.gl import Gpu, _gl_get_integer, read_texture_level
from vbct.gl_limits import supported_3d_texture_size, supported_ssbo_bytes
from vbct.gpu_scene import GpuScene, set_uniforms
from vbct.passes.base import Frame, RenderPass
from vbct.passes.voxelize import (
    MAX_APPEND_LATTICE,
    Counters,
    Lattice,
    Voxelizer,
    check_accumulator_overflow,
    emission_scale,
    radiance_scale,
    scene_has_injected_emission,
)
from vbct.structures.base import LatticeStructure, StructurePass, relative_origin
from vbct.units import Units

GL_MAX_SHADER_STORAGE_BLOCK_SIZE = 0x90DE
FRAGMENT_BYTES = 16
NEIGHBOUR_NAMES = ("xp", "xm", "yp", "ym", "zp", "zm")
# Pass name -> the thesis' Table 5.2 row.
THESIS_PASSES = {"svo_voxel_list": "Voxel list construction", "svo_octree": "Octree construction",
                 "svo_neighbours": "Neighbor finding", "svo_inject": "Radiance injection",
                 "svo_radiance_filter": "Radiance filter", "svo_mipmap_insert": "Mipmap insert",
                 "svo_mipmap_filter": "Mipmap filter"}
TRAVERSALS = ("cached", "topdown")
SCAN_BLOCK = 1024  # nodes per work group in svo_scan.comp
MEM_PREFIX = "svo_"  # GpuMemory names are global across groups: keep ours apart from other structures'
# Storage-buffer bindings (shaders/structures/svo.glsl lists them): all below the 8 binding points every GL
# driver has (vbct/gl_limits.py), so numbers are reused by passes that never run together.
SSBO_LEAF_EMISSION, SSBO_LEAF_POSITION, SSBO_FRAGMENTS, SSBO_NODE_CHILD, SSBO_NODE_PARENT, SSBO_FRAGMENT_NODES = \
    0, 1, 2, 3, 4, 5
SSBO_LEAF_ATTRIBUTES, SSBO_LEAF_ALBEDO, SSBO_LEAF_NORMAL, SSBO_NODE_VALUES, SSBO_FRAGMENT_VALUES = 2, 6, 7, 6, 7
SSBO_BLOCK_SUMS, SSBO_LEVEL_OCCUPIED, SSBO_PROBE_IN, SSBO_PROBE_OUT = 6, 7, 6, 7
SSBO_NEIGHBOURS = (0, 1, 2, 5, 6, 7)  # X+ X- Y+ Y- Z+ Z-


@dataclass
class FragmentList:
    buffer: moderngl.Buffer
    nodes: moderngl.Buffer | None  # per fragment: its node at the last level flagged
    count: int
    box: tuple[tuple[int, int, int], tuple[int, int, int]]
    name: str = ""  # its GpuMemory name


class SvoStructure(LatticeStructure):
    name = "svo"
    sampler_glsl = "structures/svo.glsl"

    def __init__(self, gpu: Gpu, scene: GpuScene, settings: Any) -> None:
        super().__init__(gpu, scene, settings)
        # SvoSettings: a power of two from 8 to 1024 leaves per axis (positions pack 10 bits per axis)
        n = int(self.config.voxels)
        assert n <= MAX_APPEND_LATTICE
        self.traversal = str(self.config.traversal)
        self.n = n
        self.depth = int(math.log2(n))
        lo, hi = scene.scene.bounds()
        self.lattice = Lattice.cube_around(lo, hi, n)
        self.voxelizer = Voxelizer(gpu, scene, self.config.coverage)
        self.counters = Counters(gpu, self.name, "svo_counters")
        self.emission = scene_has_injected_emission(scene)
        self.radiance_scale = radiance_scale(scene)
        self.emission_scale = emission_scale(scene)
        limit = supported_ssbo_bytes(_gl_get_integer(GL_MAX_SHADER_STORAGE_BLOCK_SIZE))  # 128 MiB everywhere
        self.max_binding_bytes = int(limit)
        # One fragment list's cap (the binding limit; tests force a small one to exercise the x slabs).
        cap = self.config.max_list_bytes
        self.max_list_bytes = min(int(cap if cap is not None else limit), self.max_binding_bytes)
        self.bias_voxels = float(self.config.inject_bias_voxels)
        self.sampler = gpu.memory.sampler(self.name, filter=(moderngl.LINEAR, moderngl.LINEAR), repeat_x=False,
                                          repeat_y=False, repeat_z=False)
        self._programs: dict[tuple[str, tuple], moderngl.ComputeShader] = {}
        self.lists: list[FragmentList] = []
        self.static_lists: list[FragmentList] = []  # voxelized once
        self.dynamic_lists: list[FragmentList] = []  # voxelized again whenever the dynamic objects moved
        self.built_time: float | None = None
        self.fresh_lists = False
        self.fresh_octree = False
        self.needs_filter = False
        self.layout_ready = False
        self.work: dict[str, Any] = {}
        self._empty_layout()

    # --- helpers --------------------------------------------------------------------------------------
    def _prog(self, name: str, **defines: object) -> moderngl.ComputeShader:
        key = (name, tuple(sorted(defines.items())))
        if key not in self._programs:
            self._programs[key] = self.gpu.shaders.compute(name, dict(defines))
        return self._programs[key]

    @staticmethod
    def _run(prog: moderngl.ComputeShader, count: int, local: int) -> None:
        groups = -(-int(count) // local)
        if groups <= 0:
            return
        gx = min(groups, 32768)  # GL guarantees 65535 groups per dimension; svo_thread_index linearises
        prog.run(gx, -(-groups // gx), 1)

    def _buffer(self, name: str, nbytes: int, zero: bool = False) -> moderngl.Buffer:
        nbytes = max(int(nbytes), 16)
        if nbytes > self.max_binding_bytes:
            raise VbctError(f"SVO {self.n}^3: '{name}' needs {nbytes / 2**20:.0f} MiB in one shader storage "
                            f"binding, over this GL's limit of {self.max_binding_bytes / 2**20:.0f} MiB; "
                            f"use a smaller --voxels")
        buf = self.gpu.memory.buffer(self.name, MEM_PREFIX + name, reserve=nbytes, replace=True)  # rebuilds resize
        if zero:
            buf.clear()
        return buf

    def _pool_uniforms(self) -> dict[str, object]:
        return {"u_svo_depth": self.depth, "u_svo_leaf_brick_base": int(self.chunk_total),
                "u_svo_brick_cols": (int(self.brick_cols[0]), int(self.brick_cols[1]))}

    def _bind_pool(self, child: moderngl.Buffer | None = None) -> None:
        (child or self.node_child).bind_to_storage_buffer(SSBO_NODE_CHILD)
        if self.node_parent is not None:
            self.node_parent.bind_to_storage_buffer(SSBO_NODE_PARENT)

    def _empty_layout(self) -> None:
        D = self.depth
        self.occupied_counts = np.zeros(D + 1, np.int64)
        self.level_offset = np.zeros(D + 1, np.int64)
        self.level_count = np.zeros(D + 1, np.int64)
        self.level_count[0] = 1
        self.level_offset[1:] = 1
        self.chunk_total = 0
        self.leaf_total = 0
        self.node_count = 1
        self.brick_cols = (1, 1, 1)
        self.node_child: moderngl.Buffer = self._buffer("node_child", 4, zero=True)
        self.node_parent: moderngl.Buffer | None = None
        self.bricks: moderngl.Texture3D | None = None

    # --- interface ------------------------------------------------------------------------------------
    def passes(self) -> list[RenderPass]:
        return [StructurePass(self, "svo_voxel_list", self.voxel_list_pass, reads=("scene_motion",),
                              writes=("svo_fragments",)),
                StructurePass(self, "svo_octree", self.octree_pass, reads=("svo_fragments",), writes=("svo_nodes",)),
                StructurePass(self, "svo_neighbours", self.neighbours_pass, reads=("svo_nodes",),
                              writes=("svo_neighbours",)),
                StructurePass(self, "svo_inject", self.inject_pass,
                              reads=("svo_nodes", "shadow_maps", "shadows_changed"),
                              writes=("svo_leaf_radiance",)),
                StructurePass(self, "svo_radiance_filter", self.radiance_filter_pass,
                              reads=("svo_leaf_radiance", "svo_neighbours"), writes=("svo_leaf_bricks",)),
                StructurePass(self, "svo_mipmap_insert", self.mipmap_insert_pass, reads=("svo_leaf_radiance",),
                              writes=("svo_node_values",)),
                StructurePass(self, "svo_mipmap_filter", self.mipmap_filter_pass,
                              reads=("svo_node_values", "svo_leaf_bricks"), writes=("voxels",))]

    def glsl_defines(self) -> dict[str, object]:
        return {"SVO_TOPDOWN": 1} if self.traversal == "topdown" else {}

    def bind(self, program: moderngl.Program | moderngl.ComputeShader, units: Units,
             origin: np.ndarray | None = None) -> None:
        if self.bricks is None or self.node_parent is None:
            raise VbctError("the SVO is sampled before it was built (run its passes first)")
        unit = units.texture()
        self.bricks.use(unit)
        self.sampler.use(unit)
        units.ssbo(3), units.ssbo(4)  # shaders/structures/svo.glsl: node_child, node_parent
        self._bind_pool()
        set_uniforms(program, u_svo_bricks=unit, u_svo_origin=relative_origin(self.lattice.origin, origin),
                     u_svo_voxel=float(self.lattice.voxel_size), u_svo_pool_size=tuple(float(x) for x in
                                                                                         self.bricks.size),
                     **self._pool_uniforms())

    def stats(self) -> dict[str, Any]:
        mem = {k[len(MEM_PREFIX):]: v for k, v in self.gpu.memory.by_name(self.name).items()}
        node_pool = sum(v for k, v in mem.items() if k.startswith(("node_child", "node_parent", "node_neighbour",
                                                                    "levels")))
        fragments = sum(v for k, v in mem.items() if k.startswith(("fragments", "fragment_nodes")))
        bricks = mem.get("bricks", 0)
        return {"voxels": self.n, "depth": self.depth, "voxel_size": self.voxel_size(),
                "coverage": self.config.coverage, "traversal": self.traversal,
                "occupied_per_level": [int(x) for x in self.occupied_counts],
                "nodes_per_level": [int(x) for x in self.level_count], "node_count": int(self.node_count),
                "chunks": int(self.chunk_total), "leaves": int(self.leaf_total),
                "bricks": int(self.chunk_total + self.leaf_total),
                "fragments": int(sum(f.count for f in self.lists)), "fragment_lists": len(self.lists),
                "memory_bytes": {"node_pool": node_pool, "brick_pool": bricks, "fragment_list": fragments,
                                 "other": sum(mem.values()) - node_pool - bricks - fragments},
                "thesis_passes": dict(THESIS_PASSES), "work": dict(self.work)}

    # --- passes ---------------------------------------------------------------------------------------
    def voxel_list_pass(self, frame: Frame) -> bool:
        moved = bool(frame.read("scene_motion").moved)
        if self.built_time is not None and not moved:
            return False
        self.build_voxel_lists(frame.time)
        self.built_time = frame.time
        return True

    def octree_pass(self, frame: Frame) -> bool:
        if not self.fresh_lists:
            return False
        self.construct()
        self.accumulate_leaves()
        self.fresh_lists = False
        self.fresh_octree = True
        return True

    def neighbours_pass(self, frame: Frame) -> bool:
        if not self.fresh_octree:
            return False
        self.find_neighbours()
        return True

    def inject_pass(self, frame: Frame) -> bool:
        if not (self.fresh_octree or frame.read("shadows_changed")):
            return False
        self.inject(frame.read("shadow_maps"))
        self.fresh_octree = False
        self.needs_filter = True
        return True

    def radiance_filter_pass(self, frame: Frame) -> bool:
        if not self.needs_filter:
            return False
        self.filter_level(self.depth)
        return True

    def mipmap_insert_pass(self, frame: Frame) -> bool:
        if not self.needs_filter:
            return False
        self.mipmap_insert()
        return True

    def mipmap_filter_pass(self, frame: Frame) -> bool:
        frame.write("voxels", self)
        if not self.needs_filter:
            return False
        for d in range(self.depth - 1, -1, -1):
            self.filter_level(d)
        self.needs_filter = False
        return True

    # --- voxel fragment list ----------------------------------------------------------------------------
    def _release_lists(self, lists: list[FragmentList] | None = None) -> None:
        """Free fragment lists (all by default) and every per-fragment node buffer (rebuilt by construct)."""
        for f in self.lists if lists is None else lists:
            self.gpu.memory.release(f.name)
        for name in [n for n in self.gpu.memory.by_name(self.name) if n.startswith(f"{MEM_PREFIX}fragment_nodes")]:
            self.gpu.memory.release(name)
        if lists is None:
            self.lists, self.static_lists, self.dynamic_lists = [], [], []

    def _count(self, time: float, box: tuple[tuple[int, int, int], tuple[int, int, int]], static: bool,
               dynamic: bool) -> int:
        self.counters.reset()
        self.voxelizer.run(self.lattice, "count", self.counters, time=time, clip_min=box[0], clip_max=box[1],
                           static=static, dynamic=dynamic)
        return int(self.counters.read()[0])

    def build_voxel_lists(self, time: float) -> None:
        """The static geometry's lists are built once; the dynamic objects' lists again whenever they moved --
        what did not move is not re-voxelized. The octree is then constructed from all lists."""
        if self.built_time is None or not self.static_lists:
            self._release_lists()
            self.static_lists = self._build_lists(time, static=True, dynamic=False, tag="s")
        if self.scene.scene.dynamic_objects:
            self._release_lists(self.dynamic_lists)
            self.dynamic_lists = self._build_lists(time, static=False, dynamic=True, tag="d")
        self.lists = self.static_lists + self.dynamic_lists
        self.work["fragments"] = sum(f.count for f in self.lists)
        self.work["fragment_lists"] = len(self.lists)
        self.fresh_lists = True

    def _build_lists(self, time: float, static: bool, dynamic: bool, tag: str) -> list[FragmentList]:
        """Count, then append into exactly sized lists (x slabs when one list would pass the binding cap)."""
        cap = self.max_list_bytes // FRAGMENT_BYTES
        n = self.n
        full = ((0, 0, 0), (n, n, n))
        pending = [(full, self._count(time, full, static, dynamic))]
        boxes: list[tuple[tuple[tuple[int, int, int], tuple[int, int, int]], int]] = []
        while pending:
            box, count = pending.pop()
            if count <= cap:
                boxes.append((box, count))
                continue
            x0, x1 = box[0][0], box[1][0]
            if x1 - x0 <= 1:
                raise VbctError(f"SVO {n}^3: one slab of the lattice holds {count:,} voxel fragments, more than the "
                                f"{cap:,} that fit one {self.max_list_bytes / 2**20:g} MiB storage binding; "
                                f"use a smaller --voxels or --coverage binary")
            xm = (x0 + x1) // 2
            for a, b in ((x0, xm), (xm, x1)):
                sub = ((a, 0, 0), (b, n, n))
                pending.append((sub, self._count(time, sub, static, dynamic)))
        boxes.sort(key=lambda bc: bc[0][0][0])
        lists = []
        for i, (box, count) in enumerate(boxes):
            name = f"fragments_{tag}{i}"
            buf = self._buffer(name, count * FRAGMENT_BYTES)
            if count:
                self.counters.reset()
                self.voxelizer.run(self.lattice, "append", self.counters, time=time, fragment_list=buf,
                                   capacity=count, clip_min=box[0], clip_max=box[1], static=static, dynamic=dynamic)
                c = self.counters.read()
                if c[2] or int(c[3]) != count:
                    raise VbctError(f"SVO voxel list: the append pass produced {int(c[3]):,} fragments where the "
                                    f"count pass found {count:,} (non-deterministic rasterization?)")
            lists.append(FragmentList(buf, None, count, box, MEM_PREFIX + name))
        return lists

    def upload_fragments(self, fragments: np.ndarray) -> None:
        """Bypass the voxelizer: use ``fragments`` (M, 4) uint32 in the fragment-list format as the one list."""
        f = np.ascontiguousarray(fragments, dtype=np.uint32).reshape(-1, 4)
        if len(f) * FRAGMENT_BYTES > self.max_binding_bytes:
            raise VbctError(f"{len(f):,} fragments do not fit one {self.max_binding_bytes >> 20} MiB storage binding")
        pos = f[:, 0]
        if len(f) and max(int((pos >> 20).max()), int(((pos >> 10) & 0x3FF).max()), int((pos & 0x3FF).max())) >= self.n:
            raise VbctError(f"fragment positions must lie in [0, {self.n}) per axis")
        self._release_lists()
        buf = self._buffer("fragments_u0", len(f) * FRAGMENT_BYTES)
        if len(f):
            buf.write(f.tobytes())
        self.lists = self.static_lists = [FragmentList(buf, None, len(f), ((0, 0, 0), (self.n,) * 3),
                                                       MEM_PREFIX + "fragments_u0")]
        self.fresh_lists = True

    # --- octree construction ------------------------------------------------------------------------------
    def construct(self) -> None:
        """Flag / allocate / initialise, level by level, into an exactly sized node pool."""
        mem = self.gpu.memory
        for name in ["node_child", "node_parent", "levels", "bricks", "node_values", "block_sums", "level_occupied",
                     *(f"node_neighbour_{k}" for k in NEIGHBOUR_NAMES),
                     *(f"leaf_{k}" for k in ("albedo", "normal", "emission", "position", "attributes"))]:
            mem.release(MEM_PREFIX + name)
        self.layout_ready = False
        D = self.depth
        total = sum(f.count for f in self.lists)
        if total == 0:
            self._empty_layout()
            self._finish_layout()
            return
        occ = np.zeros(D + 1, np.int64)
        offset = np.zeros(D + 1, np.int64)
        count = np.zeros(D + 1, np.int64)
        occ[0], count[0] = 1, 1
        offset[1], count[1] = 1, 8
        capacity = 1 << 12
        scratch_names = ["scratch_nodes_a", "scratch_nodes_b"]
        which = 0
        scratch = self._buffer(scratch_names[0], capacity * 4)
        root = np.zeros(9, np.uint32)
        root[0] = 0x80000000 | 1
        scratch.write(root.tobytes())
        for i, f in enumerate(self.lists):
            self.gpu.memory.release(f"{MEM_PREFIX}fragment_nodes{i}")
            f.nodes = self._buffer(f"fragment_nodes{i}", f.count * 4)
        result = self._buffer("level_occupied", 4 * 16, zero=True)
        block_sums = self._buffer("block_sums", 4 * 1024)
        flag = self._prog("svo_flag.comp")
        scans = [self._prog("svo_scan.comp", SCAN_PHASE=p) for p in range(3)]
        pool_u = {"u_svo_depth": D, "u_svo_leaf_brick_base": 0, "u_svo_brick_cols": (1, 1)}
        ctx = self.gpu.ctx
        for d in range(1, D + 1):
            scratch.bind_to_storage_buffer(SSBO_NODE_CHILD)
            for f in self.lists:
                if not f.count:
                    continue
                f.buffer.bind_to_storage_buffer(SSBO_FRAGMENTS)
                assert f.nodes is not None
                f.nodes.bind_to_storage_buffer(SSBO_FRAGMENT_NODES)
                set_uniforms(flag, **pool_u, u_count=f.count, u_level=d)
                self._run(flag, f.count, 256)
            ctx.memory_barrier()
            blocks = -(-int(count[d]) // SCAN_BLOCK)
            if blocks * 4 > block_sums.size:
                block_sums = self._buffer("block_sums", blocks * 4)
            block_sums.bind_to_storage_buffer(SSBO_BLOCK_SUMS)
            result.bind_to_storage_buffer(SSBO_LEVEL_OCCUPIED)
            chunk_base = int(occ[:d].sum())
            uniforms = dict(pool_u, u_offset=int(offset[d]), u_count=int(count[d]), u_blocks=blocks,
                            u_chunk_base=chunk_base, u_is_leaf=int(d == D), u_result=d)
            for p in (0, 1):
                set_uniforms(scans[p], **uniforms)
                scans[p].run(blocks if p == 0 else 1)
                ctx.memory_barrier()
            occ[d] = int(np.frombuffer(result.read(4, offset=4 * d), np.uint32)[0])
            if d < D:
                offset[d + 1] = offset[d] + count[d]
                count[d + 1] = 8 * occ[d]
                need = int(offset[d + 1] + count[d + 1])
                if need > capacity:  # grow the scratch pool (doubling, within one binding), keeping what is built
                    capacity = max(need, min(2 * capacity, self.max_binding_bytes // 4))
                    which = 1 - which
                    bigger = self._buffer(scratch_names[which], capacity * 4)
                    ctx.copy_buffer(bigger, scratch, size=int(offset[d + 1]) * 4)
                    mem.release(MEM_PREFIX + scratch_names[1 - which])
                    scratch = bigger
                    scratch.bind_to_storage_buffer(SSBO_NODE_CHILD)
                    block_sums.bind_to_storage_buffer(SSBO_BLOCK_SUMS)
            set_uniforms(scans[2], **uniforms)
            scans[2].run(blocks)
            ctx.memory_barrier()
        self.occupied_counts, self.level_offset, self.level_count = occ, offset, count
        self.node_count = int(offset[D] + count[D])
        self.chunk_total = int(occ[:D].sum())
        self.leaf_total = int(occ[D])
        self.node_child = self._buffer("node_child", self.node_count * 4)
        ctx.copy_buffer(self.node_child, scratch, size=self.node_count * 4)
        for name in scratch_names:
            mem.release(MEM_PREFIX + name)
        mem.release(MEM_PREFIX + "block_sums")
        self._finish_layout()

    def _finish_layout(self) -> None:
        """Allocate the exactly sized per-node and per-brick arrays; parent pointers."""
        P = self.node_count
        B = self.chunk_total + self.leaf_total
        L = self.leaf_total
        levels = np.stack([self.level_offset, self.level_count, self.occupied_counts,
                           np.concatenate([[0], np.cumsum(self.occupied_counts)[:-1]])], axis=1).astype(np.uint32)
        self.gpu.memory.buffer(self.name, MEM_PREFIX + "levels", data=levels.tobytes(), replace=True)
        self.node_parent = self._buffer("node_parent", P * 4, zero=True)
        self.neighbours = [self._buffer(f"node_neighbour_{k}", P * 4, zero=True) for k in NEIGHBOUR_NAMES]
        self.node_values = self._buffer("node_values", B * 16, zero=True)
        self.leaf_albedo = self._buffer("leaf_albedo", L * 16, zero=True)
        self.leaf_normal = self._buffer("leaf_normal", L * 16, zero=True)
        self.leaf_emission = self._buffer("leaf_emission", L * 16, zero=True) if self.emission else None
        self.leaf_position = self._buffer("leaf_position", L * 4, zero=True)
        self.leaf_attributes = self._buffer("leaf_attributes", L * 16, zero=True)
        # Brick pool: 3x3x3 texels per brick, as near a cube of bricks as the 3D texture limit allows.
        max_3d = supported_3d_texture_size(self.gpu.caps.max_3d_texture_size)
        per_axis = max(1, max_3d // 3)
        cx = max(1, min(per_axis, math.ceil(B ** (1 / 3))))
        cy = max(1, min(per_axis, math.ceil(math.sqrt(B / cx))))
        cz = max(1, math.ceil(B / (cx * cy)))
        if cz > per_axis:
            raise VbctError(f"SVO {self.n}^3: {B:,} bricks do not fit a {max_3d}^3 "
                            f"brick pool texture; use a smaller --voxels")
        self.brick_cols = (cx, cy, cz)
        self.bricks = self.gpu.memory.texture3d(self.name, MEM_PREFIX + "bricks", (3 * cx, 3 * cy, 3 * cz), 4, "f2",
                                                replace=True)
        self.bricks.filter = (moderngl.LINEAR, moderngl.LINEAR)
        interior = int(self.level_offset[self.depth]) if self.depth else 0
        if P > 1 and interior:
            prog = self._prog("svo_parent.comp")
            self._bind_pool()
            set_uniforms(prog, **self._pool_uniforms(), u_count=interior)
            self._run(prog, interior, 256)
            self.gpu.ctx.memory_barrier()
        self.layout_ready = True

    def accumulate_leaves(self) -> None:
        """Exact integer sums per leaf from the fragments, then the resolve to attributes."""
        L = self.leaf_total
        if not L:
            return
        defines = {"HAS_EMISSION": 1} if self.emission else {}
        acc = self._prog("svo_leaf_accumulate.comp", **defines)
        self._bind_pool()
        self._bind_leaf_sums()
        self.leaf_position.bind_to_storage_buffer(SSBO_LEAF_POSITION)
        for f in self.lists:
            if not f.count:
                continue
            f.buffer.bind_to_storage_buffer(SSBO_FRAGMENTS)
            assert f.nodes is not None
            f.nodes.bind_to_storage_buffer(SSBO_FRAGMENT_NODES)
            set_uniforms(acc, **self._pool_uniforms(), u_count=f.count)
            self._run(acc, f.count, 256)
        self.gpu.ctx.memory_barrier()
        res = self._prog("svo_leaf_resolve.comp", **defines)
        self.counters.reset()
        self._bind_leaf_sums()
        self.counters.bind()  # binding 1, where the accumulation had the leaf positions
        self.leaf_attributes.bind_to_storage_buffer(SSBO_LEAF_ATTRIBUTES)
        set_uniforms(res, **self._pool_uniforms(), u_count=L, u_fractional=int(self.config.coverage == "msaa"))
        self._run(res, L, 256)
        self.gpu.ctx.memory_barrier()
        c = self.counters.read()
        check_accumulator_overflow(c, f"SVO {self.n}^3 leaves")
        self.work["leaves_resolved"] = int(c[4])

    def _bind_leaf_sums(self) -> None:
        self.leaf_albedo.bind_to_storage_buffer(SSBO_LEAF_ALBEDO)
        self.leaf_normal.bind_to_storage_buffer(SSBO_LEAF_NORMAL)
        if self.leaf_emission is not None:
            self.leaf_emission.bind_to_storage_buffer(SSBO_LEAF_EMISSION)

    def find_neighbours(self) -> None:
        prog = self._prog("svo_neighbours.comp")
        self._bind_pool()
        for k, buf in enumerate(self.neighbours):
            buf.bind_to_storage_buffer(SSBO_NEIGHBOURS[k])
        for d in range(1, self.depth + 1):
            cnt = int(self.level_count[d])
            if not cnt:
                break
            set_uniforms(prog, **self._pool_uniforms(), u_offset=int(self.level_offset[d]), u_count=cnt)
            self._run(prog, cnt, 256)
            self.gpu.ctx.memory_barrier()

    def inject(self, shadows: Any) -> None:
        L = self.leaf_total
        if not L:
            return
        prog = self._prog("svo_inject.comp")
        self._bind_pool()
        self.leaf_position.bind_to_storage_buffer(SSBO_LEAF_POSITION)
        self.leaf_attributes.bind_to_storage_buffer(SSBO_LEAF_ATTRIBUTES)
        self.node_values.bind_to_storage_buffer(SSBO_NODE_VALUES)
        shadows.bind_lights(prog, origin=self.lattice.origin)  # leaf positions relative to the lattice origin
        set_uniforms(prog, **self._pool_uniforms(), u_count=L, u_lattice_origin=(0.0, 0.0, 0.0),
                     u_voxel_size=float(self.lattice.voxel_size), u_radiance_scale=float(self.radiance_scale),
                     u_emission_scale=tuple(float(x) for x in self.emission_scale), u_bias_voxels=self.bias_voxels)
        self._run(prog, L, 64)
        self.gpu.ctx.memory_barrier()

    def mipmap_insert(self) -> None:
        prog = self._prog("svo_mipmap_insert.comp")
        self._bind_pool()
        self.node_values.bind_to_storage_buffer(SSBO_NODE_VALUES)
        for d in range(self.depth - 1, -1, -1):
            cnt = int(self.level_count[d])
            if not cnt or not self.leaf_total:
                continue
            set_uniforms(prog, **self._pool_uniforms(), u_offset=int(self.level_offset[d]), u_count=cnt, u_level=d)
            self._run(prog, cnt, 256)
            self.gpu.ctx.memory_barrier()

    def filter_level(self, d: int) -> None:
        """Bricks of depth d from the node values (radiance filter at d = D, mipmap filter above)."""
        cnt = int(self.level_count[d])
        if not cnt or not self.leaf_total or self.bricks is None:
            return
        prog = self._prog("svo_brick.comp")
        self._bind_pool()
        self.node_values.bind_to_storage_buffer(SSBO_NODE_VALUES)
        self.bricks.bind_to_image(0, read=False, write=True)
        set_uniforms(prog, **self._pool_uniforms(), u_offset=int(self.level_offset[d]), u_count=cnt, u_level=d)
        self._run(prog, cnt, 64)
        self.gpu.ctx.memory_barrier()

    # --- hand-built inputs ----------------------------------------------------------------------------
    def build_from_leaves(self, coords: np.ndarray, values: np.ndarray) -> None:
        """Bypass voxelizer and injection: leaves at integer ``coords`` (M, 3) in [0, N) with node values
        ``values`` (M, 4) (premultiplied radiance * radiance_scale, opacity); coordinates must be unique.
        Builds the whole structure (octree, neighbours, bricks) ready to sample."""
        from vbct.structures.svo_reference import pack_coords

        c = np.asarray(coords, dtype=np.int64).reshape(-1, 3)
        v = np.ascontiguousarray(values, dtype=np.float32).reshape(-1, 4)
        if len(c) != len(v):
            raise VbctError("build_from_leaves: coords and values differ in length")
        if len(np.unique(c, axis=0)) != len(c):
            raise VbctError("build_from_leaves: leaf coordinates must be unique (one value per leaf)")
        frags = np.zeros((len(c), 4), np.uint32)
        if len(c):
            if c.min() < 0 or c.max() >= self.n:
                raise VbctError(f"build_from_leaves: coordinates must lie in [0, {self.n})")
            frags[:, 0] = pack_coords(c)
        self.upload_fragments(frags)
        self.construct()
        self.fresh_lists = False
        if self.leaf_total:
            vals = self.gpu.memory.buffer(self.name, MEM_PREFIX + "fragment_values", data=v.tobytes())
            prog = self._prog("svo_leaf_values.comp")
            self._bind_pool()
            self.leaf_position.bind_to_storage_buffer(SSBO_LEAF_POSITION)
            self.node_values.bind_to_storage_buffer(SSBO_NODE_VALUES)
            self.lists[0].buffer.bind_to_storage_buffer(SSBO_FRAGMENTS)
            assert self.lists[0].nodes is not None
            self.lists[0].nodes.bind_to_storage_buffer(SSBO_FRAGMENT_NODES)
            vals.bind_to_storage_buffer(SSBO_FRAGMENT_VALUES)
            set_uniforms(prog, **self._pool_uniforms(), u_count=len(c))
            self._run(prog, len(c), 256)
            self.gpu.ctx.memory_barrier()
            self.gpu.memory.release(MEM_PREFIX + "fragment_values")
        self.find_neighbours()
        self.filter_level(self.depth)
        self.mipmap_insert()
        for d in range(self.depth - 1, -1, -1):
            self.filter_level(d)
        self.built_time = 0.0

    def build_from_fragments(self, fragments: np.ndarray) -> None:
        """Bypass the voxelizer: octree + exact leaf sums + resolve from a hand-built fragment list."""
        self.upload_fragments(fragments)
        self.construct()
        self.accumulate_leaves()
        self.fresh_lists = False
        self.built_time = 0.0

    # --- read-back for tests and tools ---------------------------------------------------------------------
    def _read_u32(self, buf: moderngl.Buffer, count: int) -> np.ndarray:
        return np.frombuffer(buf.read(count * 4), np.uint32).copy() if count else np.zeros(0, np.uint32)

    def read_pool(self) -> dict[str, np.ndarray]:
        """Node pool arrays (see the module docstring): raw ``child_word``, ``occupied``, ``child`` (reference
        convention: 0 for leaves), ``leaf_index`` (-1 if none), ``parent``, ``neighbours`` (P, 6),
        ``node_depth``, ``brick`` (-1 for unoccupied nodes)."""
        P = self.node_count
        word = self._read_u32(self.node_child, P)
        depth = np.zeros(P, np.int32)
        for d in range(self.depth + 1):
            depth[self.level_offset[d]: self.level_offset[d] + self.level_count[d]] = d
        occ = (word & 0x80000000) != 0
        ptr = (word & 0x7FFFFFFF).astype(np.int64)
        leaf = depth == self.depth
        child = np.where(leaf, 0, ptr).astype(np.uint32)
        brick = np.where(occ, np.where(leaf, self.chunk_total + ptr, (ptr - 1) // 8), -1)
        assert self.node_parent is not None
        return {"child_word": word, "occupied": occ, "child": child,
                "leaf_index": np.where(leaf & occ, ptr, -1), "parent": self._read_u32(self.node_parent, P),
                "neighbours": np.stack([self._read_u32(b, P) for b in self.neighbours], axis=1),
                "node_depth": depth, "brick": brick}

    def read_node_values(self) -> np.ndarray:
        """(bricks, 4) float32 node values by brick index (radiance still times radiance_scale)."""
        B = self.chunk_total + self.leaf_total
        return np.frombuffer(self.node_values.read(B * 16), np.float32).reshape(B, 4).copy() if B else \
            np.zeros((0, 4), np.float32)

    def read_bricks(self) -> np.ndarray:
        """(bricks, 3, 3, 3, 4) float32 brick texels indexed [brick, a (x), b (y), c (z)]."""
        assert self.bricks is not None
        B = self.chunk_total + self.leaf_total
        sx, sy, sz = self.bricks.size
        data = read_texture_level(self.bricks, 0, (sx, sy, sz), 4, "f2").astype(np.float32)
        pool = data.reshape(sz, sy, sx, 4).transpose(2, 1, 0, 3)  # [x, y, z]
        cx, cy, _ = self.brick_cols
        b = np.arange(B)
        ox, oy, oz = 3 * (b % cx), 3 * ((b // cx) % cy), 3 * (b // (cx * cy))
        r = np.arange(3)
        ix = ox[:, None, None, None] + r[None, :, None, None]
        iy = oy[:, None, None, None] + r[None, None, :, None]
        iz = oz[:, None, None, None] + r[None, None, None, :]
        return pool[ix, iy, iz]

    def read_leaf_sums(self) -> dict[str, np.ndarray]:
        """Per leaf: ``albedo`` (L, 4) uint32 sums (r, g, b, weight), ``normal`` (L, 4), ``position`` (L,)
        packed, ``attributes`` (L, 4) packed words."""
        L = self.leaf_total
        return {"albedo": self._read_u32(self.leaf_albedo, 4 * L).reshape(L, 4),
                "normal": self._read_u32(self.leaf_normal, 4 * L).reshape(L, 4),
                "position": self._read_u32(self.leaf_position, L),
                "attributes": self._read_u32(self.leaf_attributes, 4 * L).reshape(L, 4)}

    def release(self) -> None:
        self.lists, self.static_lists, self.dynamic_lists = [], [], []
        super().release()


def probe_sequence(gpu: Gpu, structure: SvoStructure, positions: np.ndarray, diameters: np.ndarray) -> np.ndarray:
    """(M, 4) float32: sampleVoxels at the points in order with ONE TraceState (like one cone), so the cached
    traversal's state carries from sample to sample (shaders/svo_probe.comp)."""
    pos = np.asarray(positions, dtype=np.float32).reshape(-1, 3)
    dia = np.broadcast_to(np.asarray(diameters, dtype=np.float32), (len(pos),))
    if len(pos) == 0:
        return np.zeros((0, 4), np.float32)
    data = np.concatenate([pos, dia[:, None]], axis=1).astype(np.float32)
    prog = gpu.shaders.compute("svo_probe.comp", dict(structure.glsl_defines()),
                               aliases={"structure.glsl": structure.sampler_glsl})
    src = gpu.memory.buffer("svo_probe", "svo_probe_in", data.tobytes())
    dst = gpu.memory.buffer("svo_probe", "svo_probe_out", reserve=data.nbytes)
    try:
        structure.bind(prog, Units.for_program("svo_probe"))
        src.bind_to_storage_buffer(SSBO_PROBE_IN)
        dst.bind_to_storage_buffer(SSBO_PROBE_OUT)
        set_uniforms(prog, u_count=len(pos), u_sequential=1)
        prog.run(1)
        gpu.ctx.memory_barrier()
        return np.frombuffer(dst.read(), dtype=np.float32).reshape(-1, 4).copy()
    finally:
        gpu.memory.release_group("svo_probe")
