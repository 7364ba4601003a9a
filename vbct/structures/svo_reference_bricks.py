"""Pure-NumPy reference of the SVO's node values and 3×3×3 bricks, over the pool layout of
vbct/structures/svo_reference.py (the contract the GPU bricks are checked against texel by texel).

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

import numpy as np

from vbct.structures.reference import mip_chain, trilinear_sample
from vbct.structures.svo_reference import SvoReference

__all__ = ["brick_texel_positions", "brick_texels", "brick_texels_from_octree", "brick_texels_six_neighbour_passes",
           "neighbours26_from_octree"]

_CHILD_OFFSETS = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=np.int64)
# The 26 neighbour directions plus (0,0,0) at index 13, ordered v = (dx+1)*9 + (dy+1)*3 + (dz+1).
_DIRS27 = np.array([[dx, dy, dz] for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)], dtype=np.int64)
_W1 = np.array([0.5, 1.0, 0.5])
_SPLAT = _W1[:, None, None] * _W1[None, :, None] * _W1[None, None, :]  # own-splat weights w(a) w(b) w(c)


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
