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

Values and the brick rule: vbct/structures/svo_reference_bricks.py.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "MAX_DEPTH",
    "NEIGHBOUR_DIRS",
    "SvoReference",
    "build_svo_reference",
    "dense_from_leaves",
    "morton_decode",
    "morton_encode",
    "pack_coords",
    "unpack_coords",
]

MAX_DEPTH = 10  # positions are packed 10 bits per axis (1024³ leaves)
NEIGHBOUR_DIRS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.int64)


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
    level_codes, level_vals = _levels(leaf_codes, leaf_vals, D)
    occ = np.array([len(x) for x in level_codes], dtype=np.int64)
    chunk_counts = np.concatenate([occ[:D], [0]]).astype(np.int64)
    P = 1 + 8 * int(chunk_counts.sum())
    level_count = np.concatenate([[1], 8 * occ[:D]]).astype(np.int64)
    level_offset = np.concatenate([[0], np.cumsum(level_count)[:-1]]).astype(np.int64)
    pool = _pool(level_codes, level_vals, chunk_counts, level_offset, level_count, P, C)
    level_coords = [morton_decode(x).astype(np.int32) for x in level_codes]
    return SvoReference(depth=D, channels=C, node_count=P, level_codes=level_codes, level_coords=level_coords,
                        occupied_counts=occ, chunk_counts=chunk_counts, level_offset=level_offset,
                        level_count=level_count, node_coord=morton_decode(pool["node_code"]).astype(np.int32),
                        neighbours=_face_neighbours(level_codes, level_coords, pool["level_nodes"], P), **pool)


def _levels(leaf_codes: np.ndarray, leaf_vals: np.ndarray, D: int) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per depth: the occupied cells' Morton codes (sorted) and their values (box average of the subtree)."""
    level_codes: list[np.ndarray] = []
    level_vals: list[np.ndarray] = []
    for d in range(D + 1):
        shift = np.uint64(3 * (D - d))
        pref = leaf_codes >> shift
        uniq, inv = np.unique(pref, return_inverse=True)
        # Box average over the whole subtree = recursive ⅛ Σ children (computed directly from the leaves here,
        # so the octree path in brick_texels_from_octree is an independent check).
        sums = np.zeros((len(uniq), leaf_vals.shape[1]))
        np.add.at(sums, inv, leaf_vals)
        level_codes.append(uniq.astype(np.uint64))
        level_vals.append(sums / float(8 ** (D - d)))
    return level_codes, level_vals


def _pool(level_codes: list[np.ndarray], level_vals: list[np.ndarray], chunk_counts: np.ndarray,
          level_offset: np.ndarray, level_count: np.ndarray, P: int, C: int) -> dict[str, Any]:
    """The node pool arrays (child, parent, depth, code, occupancy, values; pool index per occupied cell)."""
    D = len(level_codes) - 1
    chunk_base = np.concatenate([[0], np.cumsum(chunk_counts)])  # first global chunk owned by depth d
    out = {"child": np.zeros(P, np.uint32), "parent": np.zeros(P, np.uint32), "node_depth": np.zeros(P, np.int32),
           "node_code": np.zeros(P, np.uint64), "occupied": np.zeros(P, bool), "node_values": np.zeros((P, C)),
           "level_nodes": []}
    level_nodes: list[np.ndarray] = out["level_nodes"]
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
            out["parent"][all_nodes] = level_nodes[d - 1][owner_rank]
            out["node_depth"][all_nodes] = d
            out["node_code"][all_nodes] = (owner_code << np.uint64(3)) | ((all_nodes - 1) % 8).astype(np.uint64)
        out["occupied"][idx] = True
        out["node_values"][idx] = level_vals[d]
        if d < D:
            out["child"][idx] = (1 + 8 * (chunk_base[d] + np.arange(len(codes)))).astype(np.uint32)
        level_nodes.append(idx.astype(np.uint32))
    return out


def _face_neighbours(level_codes: list[np.ndarray], level_coords: list[np.ndarray], level_nodes: list[np.ndarray],
                     P: int) -> np.ndarray:
    """Face neighbours by lookup in the Morton-sorted occupied list of the same level."""
    neighbours = np.zeros((P, 6), np.uint32)
    for d in range(1, len(level_codes)):
        q = level_coords[d].astype(np.int64)
        for k, step in enumerate(NEIGHBOUR_DIRS):
            nq = q + step
            inside = ((nq >= 0) & (nq < 1 << d)).all(axis=1)
            ncode = morton_encode(np.where(inside[:, None], nq, 0))
            pos = np.clip(np.searchsorted(level_codes[d], ncode), 0, len(level_codes[d]) - 1)
            found = inside & (level_codes[d][pos] == ncode)
            neighbours[level_nodes[d][found], k] = level_nodes[d][pos[found]]
    return neighbours
