"""The SVO structure: its stages wired into passes (names = Table 5.2 of the thesis), its sampler binding
and its statistics. Each pass takes what the one before produced this frame from the frame's resources
(``FragmentSet``, then ``PoolUpdate`` s: the pool, and whether the stage changed it) and does nothing when
that did not change; what persists between frames is the stages' GPU data (lists, pool, bricks). With dynamic
objects and directional voxels the update is segregated (segregation.py): the static octree is kept, the
dynamic fragments are re-inserted each frame, and injection, filters and mipmap run over the affected nodes only.

Tracing (shaders/structures/svo.glsl): descend to the depth of the cone diameter, quadrilinear between it and
its parent; ``table`` reads the sample's node at that depth (or depth 6 above it) from the level table
(level_table.py), ``cached`` restarts from the previous sample's node via parent pointers, ``topdown`` descends
from the root every sample (SvoSettings.traversal): the same nodes, the same images.
"""

from __future__ import annotations

import math
from typing import Any

import moderngl
import numpy as np

from vbct.errors import VbctError
from vbct.gl import Gpu
from vbct.gl_limits import driver_limits, supported_ssbo_bytes
from vbct.gpu_scene import GpuScene, set_uniforms
from vbct.passes.base import Frame, RenderPass
from vbct.passes.voxelize import (
    MAX_APPEND_LATTICE,
    Lattice,
    Voxelizer,
    emission_scale,
    radiance_scale,
    scene_has_injected_emission,
)
from vbct.scene.model import light_defines
from vbct.structures.base import LatticeStructure, StructurePass, relative_origin
from vbct.structures.lattice import Counters
from vbct.structures.svo.bricks import Bricks
from vbct.structures.svo.fold import StaticFold
from vbct.structures.svo.fragments import FragmentLists, FragmentSet
from vbct.structures.svo.kernels import MEM_PREFIX, SSBO_NODE_CHILD, SSBO_NODE_PARENT, SvoKernels
from vbct.structures.svo.leaves import Injection, Leaves
from vbct.structures.svo.level_table import LevelTable
from vbct.structures.svo.mipmap import MipmapInsert
from vbct.structures.svo.neighbours import Neighbours
from vbct.structures.svo.nodes import NodeBuilder
from vbct.structures.svo.pool import NodePool, PoolUpdate
from vbct.structures.svo.segregation import Segregation
from vbct.units import Units

# Pass name -> the thesis' Table 5.2 row.
THESIS_PASSES = {"svo_voxel_list": "Voxel list construction", "svo_octree": "Octree construction",
                 "svo_neighbours": "Neighbor finding", "svo_inject": "Radiance injection",
                 "svo_radiance_filter": "Radiance filter", "svo_mipmap_insert": "Mipmap insert",
                 "svo_mipmap_filter": "Mipmap filter"}


class SvoStructure(LatticeStructure):
    name = "svo"
    sampler_glsl = "structures/svo.glsl"

    def __init__(self, gpu: Gpu, scene: GpuScene, settings: Any) -> None:
        super().__init__(gpu, scene, settings)
        # SvoSettings: a power of two from 8 to 1024 leaves per axis (positions pack 10 bits per axis)
        n = int(self.config.voxels)
        assert n <= MAX_APPEND_LATTICE
        self.model = self.config.model()
        if self.model not in ("isotropic", "directional"):
            raise VbctError(f"svo: --voxel-model {self.model} is not supported (isotropic or directional; "
                            f"crassin is dense only)")
        self.faces = self.model == "directional"  # six faces per node (shaders/structures/svo.glsl SVO_FACES)
        self.coverage = self.config.coverage_used()
        self.traversal = str(self.config.traversal)
        self.n, self.depth = n, int(math.log2(n))
        lo, hi = scene.scene.bounds()
        lattice = Lattice.cube_around(lo, hi, n)
        self.lattice = Lattice(origin=lattice.origin + self.config.lattice_shift(lattice.voxel_size),
                               voxel_size=lattice.voxel_size, dims=lattice.dims)
        self.radiance_scale = radiance_scale(scene)
        block = driver_limits(["MAX_SHADER_STORAGE_BLOCK_SIZE"])["MAX_SHADER_STORAGE_BLOCK_SIZE"]
        limit = supported_ssbo_bytes(block)  # 128 MiB everywhere
        # One fragment list's cap (the binding limit; tests force a small one to exercise the x slabs).
        cap = self.config.max_list_bytes
        max_list_bytes = min(int(cap if cap is not None else limit), limit)
        self.kernels = SvoKernels(gpu, self.name, n, limit, faces=self.faces, light_defines=light_defines(scene.scene))
        counters = Counters(gpu, self.name, "svo_counters")
        emission = scene_has_injected_emission(scene)
        self.sampler = gpu.memory.sampler(self.name, filter=(moderngl.LINEAR, moderngl.LINEAR), repeat_x=False,
                                          repeat_y=False, repeat_z=False)
        voxelizer = Voxelizer(gpu, scene, self.coverage, directional=self.faces)
        self.fragments = FragmentLists(self.kernels, voxelizer, self.lattice, counters, max_list_bytes,
                                       bool(scene.scene.dynamic_objects))
        self.nodes = NodeBuilder(self.kernels, self.depth, emission)
        fractional = self.coverage == "msaa"
        self.leaves = Leaves(self.kernels, counters, emission, fractional)
        self.neighbours = Neighbours(self.kernels)
        self.injection = Injection(self.kernels, self.lattice, self.radiance_scale, emission_scale(scene),
                                   float(self.config.inject_bias_voxels), fractional)
        if self.faces:  # fold the static lists into their leaves once built (vbct/structures/svo/fold.py)
            self.fragments.fold = StaticFold(self.kernels, self.nodes, self.leaves, max_list_bytes)
        self.mipmap = MipmapInsert(self.kernels)
        self.level_table = LevelTable(self.kernels, self.depth)  # the ``table`` traversal's
        self.bricks = Bricks(self.kernels, self)
        # Directional voxels with dynamic objects: the static/dynamic segregation (segregation.py). Tests set it
        # to None before the first frame for the full rebuild of every frame.
        self.segregation: Segregation | None = None
        if self.faces and scene.scene.dynamic_objects:
            self.segregation = Segregation(self.kernels, self.nodes, self.leaves, self.lattice,
                                           list(scene.scene.dynamic_objects))

    @property
    def pool(self) -> NodePool:
        """The current node pool (the last build's)."""
        return self.nodes.pool

    # --- interface ------------------------------------------------------------------------------------
    def passes(self) -> list[RenderPass]:
        return [StructurePass(self, "svo_voxel_list", self.fragments.execute, reads=("scene_motion",),
                              writes=("svo_fragments",)),
                StructurePass(self, "svo_octree", self.octree_pass, reads=("svo_fragments",), writes=("svo_nodes",)),
                StructurePass(self, "svo_neighbours", self.neighbours.execute, reads=("svo_nodes",),
                              writes=("svo_neighbours",)),
                StructurePass(self, "svo_inject", self.inject_pass,
                              reads=("svo_nodes", "shadow_maps", "shadows_changed", "shadow_invalidation"),
                              writes=("svo_leaf_radiance",)),
                StructurePass(self, "svo_radiance_filter", self.bricks.leaf_pass,
                              reads=("svo_leaf_radiance", "svo_neighbours"), writes=("svo_leaf_bricks",)),
                StructurePass(self, "svo_mipmap_insert", self.mipmap.execute, reads=("svo_leaf_radiance",),
                              writes=("svo_node_values",)),
                StructurePass(self, "svo_mipmap_filter", self.bricks.interior_pass,
                              reads=("svo_node_values", "svo_leaf_bricks"), writes=("voxels",))]

    def octree_pass(self, frame: Frame) -> bool:
        """``svo_octree``: the node build and the leaves' sums, when the fragment lists were rebuilt (segregated:
        the kept static pool with the dynamic fragments inserted)."""
        fragments: FragmentSet = frame.read("svo_fragments")
        seg = self.segregation
        if fragments and seg is not None:
            self._segregate()
        elif fragments:
            pool = self.nodes.construct(fragments.lists)
            self.leaves.accumulate(pool, fragments.lists)
        if fragments:
            self.fragments.release_nodes()  # each fragment's node serves the build only (4 bytes a fragment)
            if self.traversal == "table":  # whole after a build, else where the dynamic nodes were and are
                boxes = seg.object_boxes(frame.time) if seg is not None else None
                self.level_table.build(self.pool, boxes, whole=seg is None or seg.rebuilt)
        frame.write("svo_nodes", PoolUpdate(self.pool, bool(fragments)))
        return bool(fragments)

    def _segregate(self) -> None:
        """The segregated update's topology; from then on the stages work on its node lists."""
        assert self.segregation is not None
        self.segregation.update(self.fragments.static_lists, self.fragments.dynamic_lists)
        self.bricks.segregation = self.mipmap.segregation = self.segregation

    def inject_pass(self, frame: Frame) -> bool:
        """``svo_inject``: every leaf (full build), or the segregated update's affected leaves."""
        seg = self.segregation
        if seg is None or seg.pool is None:
            return self.injection.execute(frame)
        nodes: PoolUpdate = frame.read("svo_nodes")
        run = bool(nodes) or bool(frame.read("shadows_changed"))
        if run:
            invalid = frame.read("shadow_invalidation")
            everything = seg.rebuilt or invalid.everything
            sel = seg.select(everything, None if everything else seg.region(invalid, frame.time))
            self.injection.inject(nodes.pool, frame.read("shadow_maps"), sel.listed(self.depth, bricks=False))
        frame.write("svo_leaf_radiance", PoolUpdate(nodes.pool, run))
        return run

    def glsl_defines(self) -> dict[str, object]:
        defines: dict[str, object] = {"cached": {}, "topdown": {"SVO_TOPDOWN": 1},
                                      "table": {"SVO_TABLE": 1}}[self.traversal]
        return {**defines, "SVO_FACES": 1} if self.faces else defines

    def bind(self, program: moderngl.Program | moderngl.ComputeShader, units: Units,
             origin: np.ndarray | None = None) -> None:
        pool = self.pool
        if pool.bricks is None or pool.node_parent is None:
            raise VbctError("the SVO is sampled before it was built (run its passes first)")
        unit = units.texture()
        pool.bricks.use(unit)
        self.sampler.use(unit)
        units.ssbo(SSBO_NODE_CHILD), units.ssbo(SSBO_NODE_PARENT)  # shaders/structures/svo.glsl
        pool.bind()
        if self.traversal == "table" and self.level_table.pool is not pool:  # built with another traversal
            self.level_table.build(pool)
        table = self.level_table.bind(units) if self.traversal == "table" else {}
        set_uniforms(program, **table, u_svo_bricks=unit, u_svo_origin=relative_origin(self.lattice.origin, origin),
                     u_svo_voxel=float(self.lattice.voxel_size),
                     u_svo_pool_size=tuple(float(x) for x in pool.bricks.size), **pool.uniforms())

    def stats(self) -> dict[str, Any]:
        mem = {k[len(MEM_PREFIX):]: v for k, v in self.gpu.memory.by_name(self.name).items()}
        node_pool = sum(v for k, v in mem.items() if k.startswith(("node_child", "node_parent", "node_neighbour",
                                                                    "levels")))
        node_values = mem.get("node_values", 0) + mem.get("node_faces", 0)  # radiance (x 6 with faces)
        fragments = sum(v for k, v in mem.items() if k.startswith(("fragments", "fragment_nodes")))
        bricks = mem.get("bricks", 0)
        pool, lists = self.pool, self.fragments.lists
        return {"voxels": self.n, "depth": self.depth, "voxel_size": self.voxel_size(),
                "coverage": self.coverage, "voxel_model": self.model, "traversal": self.traversal,
                "occupied_per_level": [int(x) for x in pool.occupied_counts],
                "nodes_per_level": [int(x) for x in pool.level_count], "node_count": pool.node_count,
                "chunks": pool.chunk_total, "leaves": pool.leaf_total, "bricks": pool.brick_total,
                "fragments": int(sum(f.count for f in lists)), "fragment_lists": len(lists),
                "memory_bytes": {"node_pool": node_pool, "brick_pool": bricks, "fragment_list": fragments,
                                 "node_values": node_values,
                                 "other": sum(mem.values()) - node_pool - bricks - fragments - node_values},
                "thesis_passes": dict(THESIS_PASSES),
                "work": {**self.fragments.work, **self.leaves.work,
                         **(self.segregation.work if self.segregation is not None else {}), **self.level_table.work}}

    def release(self) -> None:
        self.fragments.static_lists, self.fragments.dynamic_lists = [], []
        super().release()
