"""Pure-NumPy sparse voxel octree reference: node pool layout, neighbours, node values and 3×3×3 bricks.

This module is the *contract* the GPU octree must reproduce bit-for-bit in structure (indices) and to float
tolerance in values. All coordinates are in leaf-voxel units: the octree of depth ``D`` covers ``[0, 2**D)³``
leaf voxels; world = ``origin + leaf_units * leaf_voxel_size`` (origin/size are not part of the structure).

Node pool layout (breadth first, Morton order within a level)
-------------------------------------------------------------
* ``depth`` d = 0 is the root, d = D the leaves. A node at depth d covers ``s_d = 2**(D-d)`` leaf voxels per
  axis; its integer cell coordinate ``q`` (at its own depth) spans leaf voxels ``q*s_d .. (q+1)*s_d - 1``.
* A node is *occupied* iff its cell contains ≥ 1 input leaf voxel.
* Pool index 0 is the root (always present, even with no voxels). Every occupied node at depth d < D owns one
  *chunk* of 8 consecutive nodes, its children; child i = x + 2y + 4z for child offset bits (x, y, z)
  (so ``child_coord = 2*q + (x, y, z)``). Chunk c (global, 0-based) holds pool nodes ``1 + 8c .. 8 + 8c``.
* Chunks are numbered breadth first: chunk 0 belongs to the root, then the chunks of the occupied depth-1
  nodes in Morton order of those nodes, then depth 2, ... So the pool is
  ``[root][8 depth-1 nodes][8 per occupied depth-1 node, Morton order][8 per occupied depth-2 node]...`` and
  ``node_count = 1 + 8 * Σ_{d<D} occupied_counts[d]``. The chunk start of any non-root node n is
  ``n - (n - 1) % 8`` (thesis eq. 4.3) and its child index is ``(n - 1) % 8``.
* Morton code of a cell coordinate: bit b of x → code bit 3b, of y → 3b+1, of z → 3b+2 (so ``code & 7`` is
  the child index within the parent). Within a level, the occupied nodes sorted by Morton code of their cell
  coordinate are the order their chunks are allocated in.
* ``child[n]``: pool index of the first node of n's chunk, 0 = none (the root is never a child, so 0 is free
  as null). Unoccupied nodes and leaves have ``child = 0``.
* ``parent[n]``: pool index of the chunk owner; ``parent[0] = 0`` (the root has none).
* Level buffer: the nodes of depth d occupy the contiguous pool range
  ``level_offset[d] .. level_offset[d] + level_count[d]`` (all nodes, occupied or not). ``level_offset[0] = 0``,
  ``level_count[0] = 1``, ``level_count[d] = 8 * occupied_counts[d-1]``.
* ``neighbours[n, k]`` for k in order X+, X−, Y+, Y−, Z+, Z−: for an occupied node, the pool index of the
  same-depth node whose cell is ``q ± axis`` *if that cell is occupied*, else 0 (empty or outside the grid).
  Unoccupied nodes and the root have all-null neighbours.

Values and bricks
-----------------
* ``node_values[n]`` (C channels, premultiplied RGB radiance + opacity for C = 4): for an occupied leaf the mean
  of the input values at that coordinate (duplicates are averaged, like the GPU's rolling average); for an
  interior node ⅛ Σ of its 8 children (unoccupied children count 0). Hence the value of a node at depth d
  equals the dense box-filter mip level ``m = D - d`` (see :func:`vbct.structures.reference.mip_chain`) at its
  cell coordinate. Unoccupied nodes hold 0.
* Brick rule (the contract): one 3×3×3 brick per occupied node at every depth (leaves and root included),
  indexed ``brick[n, a, b, c]`` with a along x, b along y, c along z, ``a, b, c ∈ {0, 1, 2}``. Texel (a, b, c)
  of a node at depth d sits at leaf-unit point ``p = (q + (a, b, c) / 2) * s_d`` — cell corners, edge midpoints,
  face centres and the centre — and its value is the trilinear interpolation (zero outside the grid) of dense
  mip level ``m = D - d`` (voxel size ``s_d``, texel centres at ``(i + 0.5) * s_d``) at p. Per axis this means:
  texel 0 = ½(cell q-1) + ½(cell q), texel 1 = cell q, texel 2 = ½(cell q) + ½(cell q+1). So: centre = the
  node's own value, face centre = mean of the 2 cells sharing the face, edge midpoint = mean of the 4 cells
  sharing the edge, corner = ⅛ Σ of the 8 cells sharing the corner (empty cells / outside = 0). Equivalently:
  every occupied cell splats its value × ``w(a) w(b) w(c)`` with ``w = (½, 1, ½)`` into its own brick and into
  the shared border texels of each of its 26 neighbours' bricks (the texels lying on the common face, edge or
  corner), and each brick is the sum of what it receives. Two adjacent bricks therefore agree exactly on their
  shared border texels, and hardware trilinear filtering inside a brick reproduces the dense chain's trilinear
  value at level m at those 27 points.
* Impulse response: a single lit leaf voxel of value v at leaf coordinate P gives, for every node at depth d,
  texel value ``v * 8**-(D-d) * Π_axis tent(u_axis - (P_axis >> (D-d)) - 0.5)`` where ``u = p / s_d`` and
  ``tent(t) = max(0, 1 - |t|)``.

Implementations: :func:`brick_texels` evaluates the rule from the dense mip chain (the definition);
:func:`brick_texels_from_octree` computes it only from the pool (child/parent pointers, occupancy, leaf
values) the way a GPU can: bottom-up ⅛ child splats for node values, a top-down 26-neighbour pass (thesis
neighbour finding extended to diagonals), then own splat + border accumulation from the 26 neighbours.
:func:`brick_texels_six_neighbour_passes` is the classic Crassin 3-pass (X, Y, Z) border exchange over the
6 face-neighbour pointers; it is **not** exact: a diagonal neighbour's contribution is lost when the face
neighbours on the path n → n+z → n+z+y → n+z+y+x are empty (kept so the GPU author can see the difference).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from vbct.structures.reference import mip_chain, trilinear_sample

__all__ = [
    "MAX_DEPTH",
    "NEIGHBOUR_DIRS",
    "SvoReference",
    "brick_texel_positions",
    "brick_texels",
    "brick_texels_from_octree",
    "brick_texels_six_neighbour_passes",
    "build_svo_reference",
    "dense_from_leaves",
    "morton_decode",
    "morton_encode",
    "neighbours26_from_octree",
    "pack_coords",
    "unpack_coords",
]

MAX_DEPTH = 10  # positions are packed 10 bits per axis (1024³ leaves)
NEIGHBOUR_DIRS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.int64)
_CHILD_OFFSETS = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=np.int64)
# The 26 neighbour directions plus (0,0,0) at index 13, ordered v = (dx+1)*9 + (dy+1)*3 + (dz+1).
_DIRS27 = np.array([[dx, dy, dz] for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)], dtype=np.int64)
_W1 = np.array([0.5, 1.0, 0.5])
_SPLAT = _W1[:, None, None] * _W1[None, :, None] * _W1[None, None, :]  # own-splat weights w(a) w(b) w(c)


def _check_depth(depth: int) -> int:
    d = int(depth)
    if d < 0 or d > MAX_DEPTH:
        raise ValueError(
            f"octree depth {depth} unsupported: max depth is {MAX_DEPTH} (1024³ leaves, 10 bits per packed axis)"
        )
    return d


def pack_coords(coords: np.ndarray) -> np.ndarray:
    """Pack integer (..., 3) coordinates into uint32 as ``x << 20 | y << 10 | z`` (thesis ``ivec3_to_uint32``).

    Raises ValueError if any coordinate is outside [0, 1024) (the 10-bit limit, max depth 10).
    """
    c = np.asarray(coords)
    if c.shape[-1:] != (3,):
        raise ValueError(f"coords must have shape (..., 3), got {c.shape}")
    c = c.astype(np.int64)
    if c.size and (c.min() < 0 or c.max() >= 1 << MAX_DEPTH):
        raise ValueError(f"coordinates must lie in [0, {1 << MAX_DEPTH}) to pack 10 bits per axis (max depth 10)")
    return ((c[..., 0] << 20) | (c[..., 1] << 10) | c[..., 2]).astype(np.uint32)


def unpack_coords(packed: np.ndarray) -> np.ndarray:
    """Inverse of :func:`pack_coords`: uint32 (...) → int32 (..., 3)."""
    p = np.asarray(packed).astype(np.int64)
    return np.stack([(p >> 20) & 0x3FF, (p >> 10) & 0x3FF, p & 0x3FF], axis=-1).astype(np.int32)


def morton_encode(coords: np.ndarray) -> np.ndarray:
    """Morton code (uint64) of non-negative (..., 3) integer coordinates < 2**MAX_DEPTH (x in bit 0)."""
    c = np.asarray(coords).astype(np.uint64)
    code = np.zeros(c.shape[:-1], dtype=np.uint64)
    for b in range(MAX_DEPTH):
        for axis in range(3):
            code |= ((c[..., axis] >> np.uint64(b)) & np.uint64(1)) << np.uint64(3 * b + axis)
    return code


def morton_decode(code: np.ndarray) -> np.ndarray:
    """Inverse of :func:`morton_encode`: uint64 (...) → int64 (..., 3)."""
    k = np.asarray(code).astype(np.uint64)
    out = np.zeros((*k.shape, 3), dtype=np.uint64)
    for b in range(MAX_DEPTH):
        for axis in range(3):
            out[..., axis] |= ((k >> np.uint64(3 * b + axis)) & np.uint64(1)) << np.uint64(b)
    return out.astype(np.int64)


@dataclass
class SvoReference:
    """Reference octree; see the module docstring for the layout contract. P = node_count, C = channels.

    Per level d = 0..D (lists of length D+1, occupied nodes only, Morton order):
      ``level_codes[d]`` uint64 (n_d,) Morton codes of the occupied cells (= unique ``leaf >> (D-d)``);
      ``level_coords[d]`` int32 (n_d, 3) their cell coordinates; ``level_nodes[d]`` uint32 (n_d,) pool indices.
    Per level arrays (D+1,) int64: ``occupied_counts``, ``chunk_counts`` (chunks *owned* by depth-d nodes:
    n_d for d < D, 0 for d = D), ``level_offset``, ``level_count`` (pool range of all depth-d nodes).
    Per node arrays: ``child`` uint32 (P,), ``parent`` uint32 (P,), ``node_depth`` int32 (P,),
    ``node_coord`` int32 (P, 3), ``node_code`` uint64 (P,), ``occupied`` bool (P,),
    ``neighbours`` uint32 (P, 6) (X+ X− Y+ Y− Z+ Z−), ``node_values`` float64 (P, C).
    """

    depth: int
    channels: int
    node_count: int
    level_codes: list[np.ndarray]
    level_coords: list[np.ndarray]
    level_nodes: list[np.ndarray]
    occupied_counts: np.ndarray
    chunk_counts: np.ndarray
    level_offset: np.ndarray
    level_count: np.ndarray
    child: np.ndarray
    parent: np.ndarray
    node_depth: np.ndarray
    node_coord: np.ndarray
    node_code: np.ndarray
    occupied: np.ndarray
    neighbours: np.ndarray
    node_values: np.ndarray


def _check_leaves(coords: np.ndarray, values: np.ndarray, depth: int) -> tuple[np.ndarray, np.ndarray]:
    c = np.asarray(coords)
    v = np.asarray(values, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 3:
        raise ValueError(f"coords must have shape (M, 3), got {c.shape}")
    if c.size and not np.issubdtype(c.dtype, np.integer):
        raise ValueError(f"coords must be integers, got dtype {c.dtype}")
    if v.ndim != 2 or v.shape[0] != c.shape[0]:
        raise ValueError(f"values must have shape (M, C) with M = {c.shape[0]}, got {v.shape}")
    c = c.astype(np.int64)
    if c.size and (c.min() < 0 or c.max() >= 1 << depth):
        raise ValueError(f"leaf coordinates must lie in [0, {1 << depth}) for depth {depth}")
    return c, v


def _unique_leaves(coords: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Morton-sorted unique leaf codes and the mean value per code (duplicates averaged)."""
    codes = morton_encode(coords)
    uniq, inv = np.unique(codes, return_inverse=True)
    sums = np.zeros((len(uniq), values.shape[1]), dtype=np.float64)
    np.add.at(sums, inv, values)
    cnt = np.bincount(inv, minlength=len(uniq)).astype(np.float64)
    return uniq, sums / cnt[:, None]


def dense_from_leaves(coords: np.ndarray, values: np.ndarray, depth: int) -> np.ndarray:
    """Dense ``(2**D,)*3 + (C,)`` grid from sparse leaves (duplicates averaged, like :func:`build_svo_reference`)."""
    depth = _check_depth(depth)
    c, v = _check_leaves(coords, values, depth)
    n = 1 << depth
    grid = np.zeros((n, n, n, v.shape[1]), dtype=np.float64)
    if len(c):
        codes, vals = _unique_leaves(c, v)
        q = morton_decode(codes)
        grid[q[:, 0], q[:, 1], q[:, 2]] = vals
    return grid


def build_svo_reference(coords: np.ndarray, values: np.ndarray, depth: int) -> SvoReference:
    """Build the reference octree of depth ``depth`` (≤ 10) from leaf voxels ``coords`` (M, 3) in [0, 2**D)
    and ``values`` (M, C). Layout and value rules: module docstring."""
    D = _check_depth(depth)
    c, v = _check_leaves(coords, values, D)
    C = v.shape[1]
    if len(c):
        leaf_codes, leaf_vals = _unique_leaves(c, v)
    else:
        leaf_codes, leaf_vals = np.zeros(0, np.uint64), np.zeros((0, C))

    level_codes: list[np.ndarray] = []
    level_vals: list[np.ndarray] = []
    for d in range(D + 1):
        shift = np.uint64(3 * (D - d))
        pref = leaf_codes >> shift
        uniq, inv = np.unique(pref, return_inverse=True)
        # Box average over the whole subtree = recursive ⅛ Σ children (computed directly from the leaves here,
        # so the octree path in brick_texels_from_octree is an independent check).
        sums = np.zeros((len(uniq), C))
        np.add.at(sums, inv, leaf_vals)
        level_codes.append(uniq.astype(np.uint64))
        level_vals.append(sums / float(8 ** (D - d)))
    occ = np.array([len(x) for x in level_codes], dtype=np.int64)
    chunk_counts = np.concatenate([occ[:D], [0]]).astype(np.int64)
    chunk_base = np.concatenate([[0], np.cumsum(chunk_counts)])  # first global chunk owned by depth d
    P = 1 + 8 * int(chunk_counts.sum())
    level_count = np.concatenate([[1], 8 * occ[:D]]).astype(np.int64)
    level_offset = np.concatenate([[0], np.cumsum(level_count)[:-1]]).astype(np.int64)

    child = np.zeros(P, np.uint32)
    parent = np.zeros(P, np.uint32)
    node_depth = np.zeros(P, np.int32)
    node_code = np.zeros(P, np.uint64)
    occupied = np.zeros(P, bool)
    node_values = np.zeros((P, C))
    level_nodes: list[np.ndarray] = []

    for d in range(D + 1):
        codes = level_codes[d]
        if d == 0:
            idx = np.zeros(len(codes), np.int64)  # the root (if any voxel exists)
        else:
            # pool index = first node of the parent's chunk + child index
            prank = np.searchsorted(level_codes[d - 1], codes >> np.uint64(3))
            idx = 1 + 8 * (chunk_base[d - 1] + prank) + (codes & np.uint64(7)).astype(np.int64)
            # all 8 nodes of each chunk of depth d (occupied or not)
            lo, n = level_offset[d], level_count[d]
            all_nodes = np.arange(lo, lo + n)
            owner_rank = (all_nodes - lo) // 8
            owner_code = level_codes[d - 1][owner_rank]
            parent[all_nodes] = level_nodes[d - 1][owner_rank]
            node_depth[all_nodes] = d
            node_code[all_nodes] = (owner_code << np.uint64(3)) | ((all_nodes - 1) % 8).astype(np.uint64)
        occupied[idx] = True
        node_values[idx] = level_vals[d]
        if d < D:
            child[idx] = (1 + 8 * (chunk_base[d] + np.arange(len(codes)))).astype(np.uint32)
        level_nodes.append(idx.astype(np.uint32))

    level_coords = [morton_decode(x).astype(np.int32) for x in level_codes]
    node_coord = morton_decode(node_code).astype(np.int32)

    # Face neighbours by lookup in the Morton-sorted occupied list of the same level.
    neighbours = np.zeros((P, 6), np.uint32)
    for d in range(1, D + 1):
        q = level_coords[d].astype(np.int64)
        for k, step in enumerate(NEIGHBOUR_DIRS):
            nq = q + step
            inside = ((nq >= 0) & (nq < 1 << d)).all(axis=1)
            ncode = morton_encode(np.where(inside[:, None], nq, 0))
            pos = np.clip(np.searchsorted(level_codes[d], ncode), 0, len(level_codes[d]) - 1)
            found = inside & (level_codes[d][pos] == ncode)
            neighbours[level_nodes[d][found], k] = level_nodes[d][pos[found]]

    return SvoReference(
        depth=D,
        channels=C,
        node_count=P,
        level_codes=level_codes,
        level_coords=level_coords,
        level_nodes=level_nodes,
        occupied_counts=occ,
        chunk_counts=chunk_counts,
        level_offset=level_offset,
        level_count=level_count,
        child=child,
        parent=parent,
        node_depth=node_depth,
        node_coord=node_coord,
        node_code=node_code,
        occupied=occupied,
        neighbours=neighbours,
        node_values=node_values,
    )


def brick_texel_positions(svo: SvoReference) -> np.ndarray:
    """Leaf-unit positions ``(P, 3, 3, 3, 3)`` of every node's brick texels: ``(q + (a, b, c) / 2) * s_d``."""
    abc = np.stack(np.meshgrid(*(np.arange(3),) * 3, indexing="ij"), axis=-1) / 2.0  # (3,3,3,3)
    s = (2.0 ** (svo.depth - svo.node_depth.astype(np.float64)))[:, None, None, None, None]
    return (svo.node_coord[:, None, None, None, :] + abc[None]) * s


def brick_texels(svo: SvoReference, dense_chain: Sequence[np.ndarray] | None = None) -> np.ndarray:
    """Bricks ``(P, 3, 3, 3, C)`` by the definition: trilinear sample (zero border) of dense mip level
    ``D - d`` at each texel point. ``dense_chain`` is ``mip_chain`` of the dense leaf grid (built from the
    octree's leaves when omitted). Unoccupied nodes get zero bricks."""
    if dense_chain is None:
        chain = mip_chain(_dense_from_svo(svo))
    else:
        chain = list(dense_chain)
    if len(chain) != svo.depth + 1:
        raise ValueError(f"dense chain has {len(chain)} levels, octree depth {svo.depth} needs {svo.depth + 1}")
    out = np.zeros((svo.node_count, 3, 3, 3, svo.channels))
    pos = brick_texel_positions(svo)
    for d in range(svo.depth + 1):
        nodes = svo.level_nodes[d].astype(np.int64)
        if len(nodes) == 0:
            continue
        m = svo.depth - d
        out[nodes] = trilinear_sample(chain[m], float(2**m), (0.0, 0.0, 0.0), pos[nodes])
    return out


def _dense_from_svo(svo: SvoReference) -> np.ndarray:
    n = 1 << svo.depth
    grid = np.zeros((n, n, n, svo.channels))
    leaves = svo.level_nodes[svo.depth].astype(np.int64)
    q = svo.node_coord[leaves]
    grid[q[:, 0], q[:, 1], q[:, 2]] = svo.node_values[leaves]
    return grid


def _values_from_children(svo: SvoReference) -> np.ndarray:
    """Node values recomputed bottom-up from leaf values via child pointers (⅛ Σ of the 8 chunk nodes)."""
    vals = np.zeros_like(svo.node_values)
    leaf = (svo.node_depth == svo.depth) & svo.occupied
    vals[leaf] = svo.node_values[leaf]
    for d in range(svo.depth - 1, -1, -1):
        nodes = np.arange(svo.level_offset[d], svo.level_offset[d] + svo.level_count[d])
        nodes = nodes[svo.child[nodes] != 0]
        kids = svo.child[nodes].astype(np.int64)[:, None] + np.arange(8)[None, :]
        vals[nodes] = vals[kids].sum(axis=1) / 8.0
    return vals


def neighbours26_from_octree(svo: SvoReference) -> np.ndarray:
    """All 26 same-depth occupied neighbours ``(P, 27)`` (index 13 = the node itself) found top-down from the
    pool only: a child's neighbour in direction v is a sibling, or a child of the parent's neighbour in
    direction ⌊(o + v) / 2⌋ (o = child octant) — the thesis' neighbour finding extended to diagonals.
    0 = null (empty, outside, or the node is unoccupied)."""
    nb = np.zeros((svo.node_count, 27), np.int64)
    if svo.occupied[0]:
        nb[0, 13] = 0  # the root's only "neighbour" is itself; index 0 doubles as null, handled by occupied[]
    for d in range(1, svo.depth + 1):
        parents = np.arange(svo.level_offset[d - 1], svo.level_offset[d - 1] + svo.level_count[d - 1])
        parents = parents[svo.child[parents] != 0]
        for i in range(8):
            kid = svo.child[parents].astype(np.int64) + i
            for vi, v in enumerate(_DIRS27):
                t = _CHILD_OFFSETS[i] + v  # in {-1, 0, 1, 2}³
                pv = np.floor_divide(t, 2)  # direction of the parent-level block holding the target
                o = t - 2 * pv  # octant of the target inside that block
                if (pv == 0).all():
                    tparent = parents
                else:
                    pvi = (pv[0] + 1) * 9 + (pv[1] + 1) * 3 + (pv[2] + 1)
                    tparent = nb[parents, pvi]
                ok = (tparent != 0) | ((pv == 0).all())
                tgt = np.where(ok, svo.child[tparent].astype(np.int64) + (o[0] + 2 * o[1] + 4 * o[2]), 0)
                tgt = np.where(ok & svo.occupied[tgt], tgt, 0)
                nb[kid, vi] = np.where(svo.occupied[kid], tgt, 0)
    return nb


def brick_texels_from_octree(svo: SvoReference) -> np.ndarray:
    """Bricks ``(P, 3, 3, 3, C)`` computed the GPU way, from the pool only (no dense grid):

    1. node values bottom-up: leaf values, then ⅛ Σ of the 8 chunk children (empty = 0);
    2. 26 neighbours per occupied node top-down (:func:`neighbours26_from_octree`);
    3. each brick = own value × w(a)w(b)w(c) (w = ½, 1, ½) plus, for every occupied neighbour in direction v,
       that neighbour's value × the same weights on the texels of the shared face/edge/corner (a = 0 where
       v_x = -1, a = 2 where v_x = +1, any a where v_x = 0; likewise b, c). Missing neighbours add 0.
    """
    vals = _values_from_children(svo)
    nb = neighbours26_from_octree(svo)
    out = np.zeros((svo.node_count, 3, 3, 3, svo.channels))
    occ = np.flatnonzero(svo.occupied)
    for vi, v in enumerate(_DIRS27):
        src = occ if vi == 13 else nb[occ, vi]
        has = (src != 0) | (vi == 13)
        if not has.any():
            continue
        mask = np.ones((3, 3, 3))
        for axis in range(3):
            sel = np.ones(3)
            if v[axis] == -1:
                sel = np.array([1.0, 0.0, 0.0])
            elif v[axis] == 1:
                sel = np.array([0.0, 0.0, 1.0])
            shape = [1, 1, 1]
            shape[axis] = 3
            mask = mask * sel.reshape(shape)
        w = (_SPLAT * mask)[None, ..., None]
        out[occ[has]] += w * vals[src[has]][:, None, None, None, :]
    return out


def brick_texels_six_neighbour_passes(svo: SvoReference) -> np.ndarray:
    """Classic border exchange (Crassin): own splat, then for axis X, Y, Z in turn set the shared face texels
    of each occupied node and its + neighbour to their sum (a missing neighbour adds 0). Not exact for
    diagonal-only adjacency — see the module docstring."""
    vals = _values_from_children(svo)
    out = np.zeros((svo.node_count, 3, 3, 3, svo.channels))
    occ = np.flatnonzero(svo.occupied)
    out[occ] = _SPLAT[None, ..., None] * vals[occ][:, None, None, None, :]
    for axis in range(3):
        plus = svo.neighbours[occ, 2 * axis].astype(np.int64)
        minus = svo.neighbours[occ, 2 * axis + 1].astype(np.int64)
        hi = [slice(None)] * 4
        lo = [slice(None)] * 4
        hi[axis], lo[axis] = 2, 0
        hi_t, lo_t = (slice(None), *hi), (slice(None), *lo)
        face_hi = out[hi_t].copy()
        face_lo = out[lo_t].copy()
        new_hi = face_hi[occ] + np.where((plus != 0)[:, None, None, None], face_lo[plus], 0.0)
        new_lo = face_lo[occ] + np.where((minus != 0)[:, None, None, None], face_hi[minus], 0.0)
        hi_idx = (occ, *hi)
        lo_idx = (occ, *lo)
        out[hi_idx] = new_hi
        out[lo_idx] = new_lo
    return out
