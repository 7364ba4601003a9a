"""The node pool: the octree's layout per level, its node arrays and the per-brick and per-leaf arrays, and
``PoolUpdate``, what an SVO stage publishes in the frame (the pool, and whether the stage changed it).

Node layout (structure of arrays, one SSBO each so that every binding stays under 128 MiB):
``node_child`` (bit 31 occupied, bits 0..30 child chunk's first node -- or, for a leaf, its leaf index),
``node_parent``, six ``node_neighbour_*`` arrays (X+ X- Y+ Y- Z+ Z-), ``levels`` (per depth: offset,
count, occupied, first chunk). Node values (premultiplied radiance * radiance_scale, opacity; float32) and
bricks are per occupied node, indexed by brick index = owned chunk index (interior) or chunk count + leaf
index (leaves). Brick pool: RGBA16F 3D texture of 3x3x3 bricks, texel (a,b,c) of a node at the cell point
q + (a,b,c)/2, so hardware trilinear filtering reproduces the dense mip chain's trilinear field inside
occupied cells. Directional voxels (``faces``): six values per brick in an rgba16f image (``node_faces``),
the leaves' face sums instead of normal sums and attributes, and 2x2x2 texels per face in six face blocks of
the brick pool (shaders/structures/svo.glsl SVO_FACES).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import moderngl
import numpy as np

from vbct.structures.svo.kernels import SSBO_NODE_CHILD, SSBO_NODE_PARENT, SSBO_NODE_VALUES, SvoKernels


@dataclass
class NodePool:
    depth: int
    node_child: moderngl.Buffer
    occupied_counts: np.ndarray  # per depth: occupied nodes
    level_offset: np.ndarray  # per depth: first node
    level_count: np.ndarray  # per depth: nodes
    node_parent: moderngl.Buffer | None = None
    neighbours: list[moderngl.Buffer] = field(default_factory=list)
    node_values: moderngl.Buffer | None = None
    leaf_albedo: moderngl.Buffer | None = None
    leaf_normal: moderngl.Buffer | None = None
    leaf_emission: moderngl.Buffer | None = None
    leaf_position: moderngl.Buffer | None = None
    leaf_attributes: moderngl.Buffer | None = None
    bricks: moderngl.Texture3D | None = None
    brick_cols: tuple[int, int, int] = (1, 1, 1)
    leaf_faces: moderngl.Buffer | None = None  # directional voxels: the leaves' face sums (13 per leaf)
    node_faces: moderngl.Texture3D | None = None  # directional voxels: the node values, six texels per brick
    faces: bool = False  # directional voxels: six face values per brick, face blocks in the brick pool
    # Static/dynamic segregation (vbct/structures/svo/segregation.py): room after the static nodes for dynamic
    # chunks (8 nodes each, interior bricks after the static ones) and after the static leaves for dynamic leaves.
    reserve_chunks: int = 0
    reserve_leaves: int = 0

    @classmethod
    def empty(cls, kernels: SvoKernels, depth: int) -> NodePool:
        """The root alone, unoccupied."""
        count = np.zeros(depth + 1, np.int64)
        count[0] = 1
        offset = np.zeros(depth + 1, np.int64)
        offset[1:] = 1
        return cls(depth, kernels.buffer("node_child", 4, zero=True), np.zeros(depth + 1, np.int64), offset, count)

    @property
    def chunk_total(self) -> int:
        return int(self.occupied_counts[:self.depth].sum())

    @property
    def leaf_total(self) -> int:
        return int(self.occupied_counts[self.depth])

    @property
    def node_count(self) -> int:
        return int(self.level_offset[self.depth] + self.level_count[self.depth])

    @property
    def brick_total(self) -> int:
        return self.chunk_total + self.leaf_total

    @property
    def node_capacity(self) -> int:
        """Nodes the arrays hold: the static ones and the reserved dynamic chunks."""
        return self.node_count + 8 * self.reserve_chunks

    @property
    def leaf_capacity(self) -> int:
        return self.leaf_total + self.reserve_leaves

    @property
    def brick_capacity(self) -> int:
        return self.brick_total + self.reserve_chunks + self.reserve_leaves

    @property
    def leaf_brick_base(self) -> int:
        """Brick index of leaf 0: after the static and the reserved dynamic interior bricks."""
        return self.chunk_total + self.reserve_chunks

    def uniforms(self) -> dict[str, object]:
        return {"u_svo_depth": self.depth, "u_svo_leaf_brick_base": self.leaf_brick_base,
                "u_svo_brick_cols": (int(self.brick_cols[0]), int(self.brick_cols[1]))}

    def bind_values(self, image_unit: int, read: bool = True, write: bool = True) -> None:
        """The node values: the SSBO at SSBO_NODE_VALUES, or directional voxels' node-face image at
        ``image_unit`` (shaders/structures/svo.glsl svo_node_face_texel)."""
        if self.node_faces is not None:
            self.node_faces.bind_to_image(image_unit, read=read, write=write)
            return
        assert self.node_values is not None
        self.node_values.bind_to_storage_buffer(SSBO_NODE_VALUES)

    def bind(self) -> None:
        self.node_child.bind_to_storage_buffer(SSBO_NODE_CHILD)
        if self.node_parent is not None:
            self.node_parent.bind_to_storage_buffer(SSBO_NODE_PARENT)


@dataclass(frozen=True)
class PoolUpdate:
    """A stage's output in the frame: the pool it worked on, and whether it changed it this frame (false: the
    stage had nothing to do, and what it keeps in the pool is last frame's)."""

    pool: NodePool
    changed: bool = False

    def __bool__(self) -> bool:
        return self.changed
