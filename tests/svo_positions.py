"""The SVO's nodes by position (tests only): after a segregated update the node order differs from a full
build's, so node values, face bricks and leaf sums are compared per cell, found by walking the child words
from the root (either layout: vbct/structures/svo/pool.py, segregation.py)."""

from __future__ import annotations

import numpy as np

from vbct.structures.lattice import read_volume
from vbct.structures.svo.pool import NodePool

OFFSETS = np.stack([np.arange(8) & 1, (np.arange(8) >> 1) & 1, np.arange(8) >> 2], axis=1)


def _u32(buf, count: int) -> np.ndarray:
    return np.frombuffer(buf.read(count * 4), np.uint32).copy() if count else np.zeros(0, np.uint32)


def walk(pool: NodePool) -> list[dict[str, np.ndarray]]:
    """Per depth, the occupied nodes sorted by cell: ``key`` (packed cell), ``node``, ``brick``, ``leaf`` (the
    leaf index at depth D, else -1)."""
    words = _u32(pool.node_child, pool.node_capacity)
    nodes, cells = np.zeros(1, np.int64), np.zeros((1, 3), np.int64)
    out = []
    for d in range(pool.depth + 1):
        w = words[nodes].astype(np.int64)
        occ = (w & 0x80000000) != 0
        nodes, cells, ptr = nodes[occ], cells[occ], w[occ] & 0x7FFFFFFF
        leaf = d == pool.depth
        brick = ptr + pool.leaf_brick_base if leaf else (ptr - 1) // 8
        key = (cells[:, 0] << 20) | (cells[:, 1] << 10) | cells[:, 2]
        order = np.argsort(key)
        out.append({"key": key[order], "node": nodes[order], "brick": brick[order],
                    "leaf": (ptr if leaf else np.full_like(ptr, -1))[order]})
        if not leaf:
            nodes = (ptr[:, None] + np.arange(8)[None, :]).reshape(-1)
            cells = (2 * cells[:, None, :] + OFFSETS[None]).reshape(-1, 3)
    return out


def face_values(pool: NodePool, bricks: np.ndarray) -> np.ndarray:
    """(len(bricks), 6, 4) float32: the node-face image's texels of ``bricks``."""
    data = read_volume(pool.node_faces, pool.node_faces.size, 4, "f2").astype(np.float32)
    cx, cy, _ = pool.brick_cols
    b = np.asarray(bricks, np.int64)
    return np.stack([data[b % cx + f * cx, (b // cx) % cy, b // (cx * cy)] for f in range(6)], axis=1)


def face_bricks(pool: NodePool, bricks: np.ndarray) -> np.ndarray:
    """(len(bricks), 6, 2, 2, 2, 4) float32: the brick pool's texels of ``bricks`` per face."""
    data = read_volume(pool.bricks, pool.bricks.size, 4, "f2").astype(np.float32)
    cx, cy, _ = pool.brick_cols
    b = np.asarray(bricks, np.int64)
    r = np.arange(2)
    out = []
    for f in range(6):
        ox, oy, oz = 2 * (b % cx) + 2 * cx * (f % 3), 2 * ((b // cx) % cy) + 2 * cy * (f // 3), 2 * (b // (cx * cy))
        out.append(data[ox[:, None, None, None] + r[None, :, None, None],
                        oy[:, None, None, None] + r[None, None, :, None],
                        oz[:, None, None, None] + r[None, None, None, :]])
    return np.stack(out, axis=1)


def leaf_sums(pool: NodePool, leaves: np.ndarray) -> np.ndarray:
    """(len(leaves), K) uint32: every integer sum of the leaves (albedo 4, faces 13, emission 4 if any)."""
    L = pool.leaf_capacity
    parts = [_u32(pool.leaf_albedo, 4 * L).reshape(L, 4), _u32(pool.leaf_faces, 13 * L).reshape(L, 13)]
    if pool.leaf_emission is not None:
        parts.append(_u32(pool.leaf_emission, 4 * L).reshape(L, 4))
    return np.concatenate(parts, axis=1)[np.asarray(leaves, np.int64)]
