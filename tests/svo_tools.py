"""Hand-built SVO inputs and read-backs of its GPU arrays (tests only): leaves or fragments given directly,
bypassing the voxelizer (and, for leaves, the injection); one cone's samples in order; the node pool, node
values, bricks and leaf sums as NumPy arrays in the layout of vbct/structures/svo/pool.py."""

from __future__ import annotations

import moderngl
import numpy as np

from vbct.errors import VbctError
from vbct.gl import Gpu
from vbct.gpu_scene import set_uniforms
from vbct.structures.svo import SvoStructure
from vbct.structures.svo.fragments import FragmentList
from vbct.structures.svo.kernels import (
    FRAGMENT_BYTES,
    MEM_PREFIX,
    SSBO_FRAGMENT_NODES,
    SSBO_FRAGMENT_VALUES,
    SSBO_FRAGMENTS,
    SSBO_LEAF_POSITION,
    SSBO_NODE_VALUES,
    SSBO_PROBE_IN,
    SSBO_PROBE_OUT,
)
from vbct.structures.svo.pool import NodePool
from vbct.structures.svo_reference import pack_coords
from vbct.units import Units


def upload_fragments(s: SvoStructure, fragments: np.ndarray) -> list[FragmentList]:
    """Use ``fragments`` (M, 4) uint32 in the fragment-list format as the structure's one list."""
    f = np.ascontiguousarray(fragments, dtype=np.uint32).reshape(-1, 4)
    limit = s.kernels.max_binding_bytes
    if len(f) * FRAGMENT_BYTES > limit:
        raise VbctError(f"{len(f):,} fragments do not fit one {limit >> 20} MiB storage binding")
    pos = f[:, 0]
    if len(f) and max(int((pos >> 20).max()), int(((pos >> 10) & 0x3FF).max()), int((pos & 0x3FF).max())) >= s.n:
        raise VbctError(f"fragment positions must lie in [0, {s.n}) per axis")
    s.fragments.release()
    buf = s.kernels.buffer("fragments_u0", len(f) * FRAGMENT_BYTES)
    if len(f):
        buf.write(f.tobytes())
    s.fragments.static_lists = [FragmentList(buf, None, len(f), ((0, 0, 0), (s.n,) * 3), MEM_PREFIX + "fragments_u0")]
    s.fragments.built_time = 0.0
    return s.fragments.lists


def build_octree(s: SvoStructure, time: float = 0.0) -> NodePool:
    """The voxelizer's fragment lists at ``time``, the node build and the leaves' exact sums (no light)."""
    lists = s.fragments.build(time)
    pool = s.nodes.construct(lists)
    s.leaves.accumulate(pool, lists)
    return pool


def build_from_fragments(s: SvoStructure, fragments: np.ndarray) -> NodePool:
    """Octree + exact leaf sums + resolve from a hand-built fragment list."""
    lists = upload_fragments(s, fragments)
    pool = s.nodes.construct(lists)
    s.leaves.accumulate(pool, lists)
    return pool


def build_from_leaves(s: SvoStructure, coords: np.ndarray, values: np.ndarray) -> NodePool:
    """Leaves at integer ``coords`` (M, 3) in [0, N) with node values ``values`` (M, 4) (premultiplied radiance
    * radiance_scale, opacity); coordinates must be unique. Builds the whole structure (octree, neighbours,
    bricks) ready to sample."""
    c = np.asarray(coords, dtype=np.int64).reshape(-1, 3)
    v = np.ascontiguousarray(values, dtype=np.float32).reshape(-1, 4)
    if len(c) != len(v):
        raise VbctError("build_from_leaves: coords and values differ in length")
    if len(np.unique(c, axis=0)) != len(c):
        raise VbctError("build_from_leaves: leaf coordinates must be unique (one value per leaf)")
    frags = np.zeros((len(c), 4), np.uint32)
    if len(c):
        if c.min() < 0 or c.max() >= s.n:
            raise VbctError(f"build_from_leaves: coordinates must lie in [0, {s.n})")
        frags[:, 0] = pack_coords(c)
    lists = upload_fragments(s, frags)
    pool = s.nodes.construct(lists)
    if pool.leaf_total:
        _set_leaf_values(s, pool, lists[0], v)
    s.neighbours.find(pool)
    s.bricks.filter_level(pool, pool.depth)
    s.mipmap.insert(pool)
    for d in range(pool.depth - 1, -1, -1):
        s.bricks.filter_level(pool, d)
    return pool


def _set_leaf_values(s: SvoStructure, pool: NodePool, f: FragmentList, v: np.ndarray) -> None:
    """svo_leaf_values.comp: each fragment's value into its leaf's node value."""
    k = s.kernels
    vals = s.gpu.memory.buffer(s.name, MEM_PREFIX + "fragment_values", data=v.tobytes())
    prog = k.prog("svo_leaf_values.comp")
    pool.bind()
    assert pool.leaf_position is not None and pool.node_values is not None and f.nodes is not None
    pool.leaf_position.bind_to_storage_buffer(SSBO_LEAF_POSITION)
    pool.node_values.bind_to_storage_buffer(SSBO_NODE_VALUES)
    f.buffer.bind_to_storage_buffer(SSBO_FRAGMENTS)
    f.nodes.bind_to_storage_buffer(SSBO_FRAGMENT_NODES)
    vals.bind_to_storage_buffer(SSBO_FRAGMENT_VALUES)
    set_uniforms(prog, **pool.uniforms(), u_count=len(v))
    k.run(prog, len(v), 256)
    k.barrier()
    k.release("fragment_values")


# --- read-backs ---------------------------------------------------------------------------------------
def _u32(buf: moderngl.Buffer | None, count: int) -> np.ndarray:
    assert buf is not None
    return np.frombuffer(buf.read(count * 4), np.uint32).copy() if count else np.zeros(0, np.uint32)


def read_pool(pool: NodePool) -> dict[str, np.ndarray]:
    """Node pool arrays: raw ``child_word``, ``occupied``, ``child`` (reference convention: 0 for leaves),
    ``leaf_index`` (-1 if none), ``parent``, ``neighbours`` (P, 6), ``node_depth``, ``brick`` (-1 for
    unoccupied nodes)."""
    P = pool.node_count
    word = _u32(pool.node_child, P)
    depth = np.zeros(P, np.int32)
    for d in range(pool.depth + 1):
        depth[pool.level_offset[d]: pool.level_offset[d] + pool.level_count[d]] = d
    occ = (word & 0x80000000) != 0
    ptr = (word & 0x7FFFFFFF).astype(np.int64)
    leaf = depth == pool.depth
    child = np.where(leaf, 0, ptr).astype(np.uint32)
    brick = np.where(occ, np.where(leaf, pool.chunk_total + ptr, (ptr - 1) // 8), -1)
    return {"child_word": word, "occupied": occ, "child": child,
            "leaf_index": np.where(leaf & occ, ptr, -1), "parent": _u32(pool.node_parent, P),
            "neighbours": np.stack([_u32(b, P) for b in pool.neighbours], axis=1),
            "node_depth": depth, "brick": brick}


def read_node_values(pool: NodePool) -> np.ndarray:
    """(bricks, 4) float32 node values by brick index (radiance still times radiance_scale); directional voxels:
    (bricks * 6, 4), the six faces of each brick in turn (read_face_values)."""
    if pool.faces:
        return read_face_values(pool).reshape(-1, 4)
    B = pool.brick_total
    assert pool.node_values is not None
    return np.frombuffer(pool.node_values.read(B * 16), np.float32).reshape(B, 4).copy() if B else \
        np.zeros((0, 4), np.float32)


def read_bricks(pool: NodePool) -> np.ndarray:
    """(bricks, 3, 3, 3, 4) float32 brick texels indexed [brick, a (x), b (y), c (z)]."""
    from vbct.structures.lattice import read_volume

    assert pool.bricks is not None
    data = read_volume(pool.bricks, pool.bricks.size, 4, "f2").astype(np.float32)  # [x, y, z]
    cx, cy, _ = pool.brick_cols
    b = np.arange(pool.brick_total)
    ox, oy, oz = 3 * (b % cx), 3 * ((b // cx) % cy), 3 * (b // (cx * cy))
    r = np.arange(3)
    ix = ox[:, None, None, None] + r[None, :, None, None]
    iy = oy[:, None, None, None] + r[None, None, :, None]
    iz = oz[:, None, None, None] + r[None, None, None, :]
    return data[ix, iy, iz]


def read_leaf_sums(pool: NodePool) -> dict[str, np.ndarray]:
    """Per leaf: ``albedo`` (L, 4) uint32 sums (r, g, b, weight), ``normal`` (L, 4), ``position`` (L,)
    packed, ``attributes`` (L, 4) packed words."""
    L = pool.leaf_total
    return {"albedo": _u32(pool.leaf_albedo, 4 * L).reshape(L, 4),
            "normal": _u32(pool.leaf_normal, 4 * L).reshape(L, 4),
            "position": _u32(pool.leaf_position, L),
            "attributes": _u32(pool.leaf_attributes, 4 * L).reshape(L, 4)}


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


# --- directional voxels (--voxel-model directional, shaders/structures/svo.glsl SVO_FACES) ------------------
def read_face_values(pool: NodePool) -> np.ndarray:
    """(bricks, 6, 4) float32 face values by brick index, face f = +x -x +y -y +z -z (radiance still times
    radiance_scale): the node-face image, face f of brick b at texel (b % cx + f cx, b // cx % cy, b // (cx cy))."""
    from vbct.structures.lattice import read_volume

    assert pool.faces and pool.node_faces is not None
    data = read_volume(pool.node_faces, pool.node_faces.size, 4, "f2").astype(np.float32)  # [x, y, z]
    cx, cy, _ = pool.brick_cols
    b = np.arange(pool.brick_total)
    return np.stack([data[b % cx + f * cx, (b // cx) % cy, b // (cx * cy)] for f in range(6)], axis=1)


def read_face_bricks(pool: NodePool) -> np.ndarray:
    """(bricks, 6, 2, 2, 2, 4) float32 brick texels per face, indexed [brick, face, a (x), b (y), c (z)]: face f's
    block at face_block(f) = (f % 3, f // 3) blocks of 2 * brick_cols texels."""
    from vbct.structures.lattice import read_volume

    assert pool.faces and pool.bricks is not None
    data = read_volume(pool.bricks, pool.bricks.size, 4, "f2").astype(np.float32)  # [x, y, z]
    cx, cy, _ = pool.brick_cols
    b = np.arange(pool.brick_total)
    r = np.arange(2)
    out = []
    for f in range(6):
        ox, oy, oz = 2 * (b % cx) + 2 * cx * (f % 3), 2 * ((b // cx) % cy) + 2 * cy * (f // 3), 2 * (b // (cx * cy))
        ix = ox[:, None, None, None] + r[None, :, None, None]
        iy = oy[:, None, None, None] + r[None, None, :, None]
        iz = oz[:, None, None, None] + r[None, None, None, :]
        out.append(data[ix, iy, iz])
    return np.stack(out, axis=1)


def node_cells(pool: NodePool, arrays: dict[str, np.ndarray]) -> np.ndarray:
    """(P, 3) int64: each node's cell at its depth, from the parent pointers (node n of a chunk is child
    (n - 1) % 8 of its parent: offset (o & 1, o >> 1 & 1, o >> 2))."""
    P = pool.node_count
    cells = np.zeros((P, 3), np.int64)
    parent = arrays["parent"].astype(np.int64)
    for d in range(1, pool.depth + 1):
        lo, count = int(pool.level_offset[d]), int(pool.level_count[d])
        n = np.arange(lo, lo + count)
        o = (n - 1) & 7
        cells[n] = 2 * cells[parent[n]] + np.stack([o & 1, (o >> 1) & 1, o >> 2], axis=1)
    return cells
