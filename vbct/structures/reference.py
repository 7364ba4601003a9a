"""Pure-NumPy reference implementations ("oracles") that the GPU passes are tested against.

Nothing here touches OpenGL; everything is float64 and written for clarity first, speed second (but vectorised
enough for ~20k triangles at 64³ in a few seconds on one core).

Conventions shared by every function in this module:

* Grid index order is x, y, z: ``grid[i, j, k]`` is the voxel covering the closed box
  ``origin + [i, j, k] * voxel_size .. origin + [i + 1, j + 1, k + 1] * voxel_size``.
* Voxel (texel) centres of a level with voxel size ``s`` sit at ``origin + (i + 0.5) * s`` (OpenGL texel centres).
* Values are premultiplied (RGB radiance * opacity, opacity); empty space is 0 in every channel.

The sparse voxel octree reference lives in :mod:`vbct.structures.svo_reference` (it builds on this module).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import ndimage

__all__ = [
    "dilate",
    "mip_chain",
    "quadrilinear",
    "trilinear_sample",
    "voxelize_triangles_sat",
]

# Candidate (triangle, voxel) pairs processed per vectorised batch: ~1 KiB of temporaries each, so ~250 MiB peak.
_SAT_BATCH = 1 << 18


def _as_dims(dims: Sequence[int]) -> tuple[int, int, int]:
    d = tuple(int(x) for x in dims)
    if len(d) != 3 or min(d) <= 0:
        raise ValueError(f"dims must be three positive integers, got {dims!r}")
    return d  # type: ignore[return-value]


def voxelize_triangles_sat(
    tris: np.ndarray, origin: Sequence[float] | np.ndarray, voxel_size: float, dims: Sequence[int]
) -> np.ndarray:
    """Exact (conservative) triangle/box overlap voxelization with the separating-axis test.

    ``tris`` is ``(T, 3, 3)`` (triangle, vertex, xyz) in world units. Returns a ``bool`` array of shape ``dims``
    where ``grid[i, j, k]`` is True iff triangle ∩ voxel box ≠ ∅ for some triangle (Akenine-Möller 2001: the 3
    box axes, the triangle normal and the 9 edge × box-axis cross products). The test is *closed*: a triangle
    that only touches a voxel's face, edge or corner marks that voxel (boundaries inclusive, up to float
    rounding — geometry lying exactly on voxel planes is inherently ambiguous on the GPU, so tests should avoid
    it). Degenerate (zero-area) triangles are treated as the segment/point they are. Parts of triangles outside
    the grid are ignored.

    Work is done in grid units (voxel = unit cube) so that integer voxel planes are exact.
    """
    nx, ny, nz = _as_dims(dims)
    tris = np.asarray(tris, dtype=np.float64)
    if tris.ndim != 3 or tris.shape[1:] != (3, 3):
        raise ValueError(f"tris must have shape (T, 3, 3), got {tris.shape}")
    if voxel_size <= 0:
        raise ValueError(f"voxel_size must be > 0, got {voxel_size}")
    grid = np.zeros((nx, ny, nz), dtype=bool)
    if len(tris) == 0:
        return grid
    g = (tris - np.asarray(origin, dtype=np.float64).reshape(1, 1, 3)) / float(voxel_size)
    g, lo, ext = _candidate_boxes(g[np.isfinite(g).all(axis=(1, 2))], np.array([nx, ny, nz]) - 1)
    if len(g) == 0:
        return grid
    starts = np.concatenate([[0], np.cumsum(ext.prod(axis=1))])
    total = int(starts[-1])
    tri_axes = _sat_axes(g)
    flat = grid.reshape(-1)
    for s in range(0, total, _SAT_BATCH):
        idx = np.arange(s, min(total, s + _SAT_BATCH), dtype=np.int64)
        t = np.searchsorted(starts, idx, side="right") - 1
        local = idx - starts[t]
        ey_n, ez_n = ext[t, 1], ext[t, 2]
        i = lo[t, 0] + local // (ey_n * ez_n)
        j = lo[t, 1] + (local // ez_n) % ey_n
        k = lo[t, 2] + local % ez_n
        hit = _sat_overlaps(g, t, np.stack([i, j, k], axis=-1) + 0.5, *tri_axes)
        flat[((i[hit] * ny + j[hit]) * nz + k[hit])] = True
    return grid


def _candidate_boxes(g: np.ndarray, n_max: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Triangles (grid units) with voxels in their bounding box, that box's first voxel and its extent."""
    # Voxel i spans [i, i+1]; it can touch the triangle iff i+1 >= min and i <= max (closed test).
    lo = np.clip(np.ceil(g.min(axis=1)) - 1, 0, n_max).astype(np.int64)
    hi = np.clip(np.floor(g.max(axis=1)), -1, n_max).astype(np.int64)
    ext = np.maximum(hi - lo + 1, 0)
    ext[(g.max(axis=1) < 0).any(axis=1) | (g.min(axis=1) > n_max + 1).any(axis=1)] = 0
    keep = ext.prod(axis=1) > 0
    return g[keep], lo[keep], ext[keep]


def _sat_axes(g: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per triangle: normal, the unit box's projection radius on it, the 9 axes e_i x u_j and their radii."""
    e = np.stack([g[:, 1] - g[:, 0], g[:, 2] - g[:, 1], g[:, 0] - g[:, 2]], axis=1)  # (T, 3 edges, 3)
    normal = np.cross(e[:, 0], e[:, 1])
    zero = np.zeros_like(e[..., 0])
    ex, ey, ez = e[..., 0], e[..., 1], e[..., 2]
    # e × x̂ = (0, ez, -ey); e × ŷ = (-ez, 0, ex); e × ẑ = (ey, -ex, 0)
    axes = np.concatenate(
        [
            np.stack([zero, ez, -ey], axis=-1),
            np.stack([-ez, zero, ex], axis=-1),
            np.stack([ey, -ex, zero], axis=-1),
        ],
        axis=1,
    )  # (T, 9, 3)
    axes_r = 0.5 * np.abs(axes).sum(axis=-1)  # box projection radius on each axis (half-size 0.5)
    normal_r = 0.5 * np.abs(normal).sum(axis=-1)
    return normal, normal_r, axes, axes_r


def _sat_overlaps(g: np.ndarray, t: np.ndarray, centre: np.ndarray, normal: np.ndarray, normal_r: np.ndarray,
                  axes: np.ndarray, axes_r: np.ndarray) -> np.ndarray:
    """Indices (into ``t``) of the (triangle t, unit voxel at ``centre``) pairs that overlap."""
    gt = g[t]
    v0, v1, v2 = gt[:, 0] - centre, gt[:, 1] - centre, gt[:, 2] - centre  # (K, 3) each, box at origin
    # 1) box face normals (explicit min/max of 3: far faster than reductions over a length-3 axis)
    ok = (np.minimum(np.minimum(v0, v1), v2) <= 0.5).all(axis=1)
    ok &= (np.maximum(np.maximum(v0, v1), v2) >= -0.5).all(axis=1)
    # 2) triangle normal (plane/box)
    nt = normal[t]
    ok &= np.abs(nt[:, 0] * v0[:, 0] + nt[:, 1] * v0[:, 1] + nt[:, 2] * v0[:, 2]) <= normal_r[t]
    # most bounding-box candidates of a tilted triangle fail the plane test: compact before the 9 axes
    sel = np.flatnonzero(ok)
    t, v0, v1, v2 = t[sel], v0[sel], v1[sel], v2[sel]
    # 3) edge cross products
    A = axes[t]  # (K', 9, 3)
    a0, a1, a2 = A[..., 0], A[..., 1], A[..., 2]
    p0 = a0 * v0[:, :1] + a1 * v0[:, 1:2] + a2 * v0[:, 2:]
    p1 = a0 * v1[:, :1] + a1 * v1[:, 1:2] + a2 * v1[:, 2:]
    p2 = a0 * v2[:, :1] + a1 * v2[:, 1:2] + a2 * v2[:, 2:]
    r = axes_r[t]
    ok2 = ((np.minimum(np.minimum(p0, p1), p2) <= r) & (np.maximum(np.maximum(p0, p1), p2) >= -r)).all(axis=1)
    return sel[ok2]


def dilate(mask: np.ndarray, radius: int = 1) -> np.ndarray:
    """Binary dilation by a (2r+1)³ cube: 26-neighbourhood for ``radius=1`` (Chebyshev distance ≤ r).

    Voxels beyond the array are treated as empty; the result has the input's shape.
    """
    if radius < 0:
        raise ValueError(f"radius must be >= 0, got {radius}")
    mask = np.asarray(mask, dtype=bool)
    if radius == 0:
        return mask.copy()
    return ndimage.binary_dilation(mask, structure=np.ones((2 * radius + 1,) * mask.ndim, dtype=bool))


def mip_chain(values: np.ndarray) -> list[np.ndarray]:
    """Dense isotropic box-filter mip chain of a cubic grid ``(N, N, N, C)``, N a power of two.

    Returns ``[level0, level1, ..., levelK]`` with ``level_l`` of shape ``(N >> l,)*3 + (C,)`` and the last level
    1³. ``level_{l+1}[i, j, k] = ⅛ Σ level_l[2i+a, 2j+b, 2k+c]`` for a, b, c ∈ {0, 1} — the plain mean of the 8
    children, empty children counting as 0 (values are premultiplied, so no opacity renormalisation).
    """
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 4 or not (v.shape[0] == v.shape[1] == v.shape[2]):
        raise ValueError(f"values must have shape (N, N, N, C), got {v.shape}")
    n = v.shape[0]
    if n < 1 or n & (n - 1):
        raise ValueError(f"grid size must be a power of two, got {n}")
    chain = [v]
    while n > 1:
        n //= 2
        c = v.shape[-1]
        v = v.reshape(n, 2, n, 2, n, 2, c).mean(axis=(1, 3, 5))
        chain.append(v)
    return chain


def trilinear_sample(
    level_array: np.ndarray,
    voxel_size_of_level: float,
    origin: Sequence[float] | np.ndarray,
    world_pos: np.ndarray,
) -> np.ndarray:
    """Trilinear sample of one grid level at world points, with OpenGL ``GL_LINEAR`` semantics.

    ``level_array`` is ``(nx, ny, nz, C)`` (or ``(nx, ny, nz)``), texel centres at
    ``origin + (i + 0.5) * voxel_size_of_level``. ``world_pos`` is ``(..., 3)``; returns ``(..., C)`` (or ``(...)``).
    Out-of-range taps read 0 — i.e. ``GL_CLAMP_TO_BORDER`` with border colour (0, 0, 0, 0), the right choice for
    premultiplied radiance where outside the volume is empty. (``GL_CLAMP_TO_EDGE`` would smear edge voxels out.)
    """
    a = np.asarray(level_array, dtype=np.float64)
    scalar = a.ndim == 3
    if scalar:
        a = a[..., None]
    if a.ndim != 4:
        raise ValueError(f"level_array must be (nx, ny, nz[, C]), got {a.shape}")
    p = np.asarray(world_pos, dtype=np.float64)
    batch = p.shape[:-1]
    p = p.reshape(-1, 3)
    u = (p - np.asarray(origin, dtype=np.float64).reshape(1, 3)) / float(voxel_size_of_level) - 0.5
    i0 = np.floor(u).astype(np.int64)
    f = u - i0
    shape = np.array(a.shape[:3])
    out = np.zeros((len(p), a.shape[3]), dtype=np.float64)
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                d = np.array([dx, dy, dz])
                idx = i0 + d
                w = np.prod(np.where(d == 1, f, 1.0 - f), axis=1)
                inside = ((idx >= 0) & (idx < shape)).all(axis=1)
                if not inside.any():
                    continue
                ii = idx[inside]
                out[inside] += w[inside, None] * a[ii[:, 0], ii[:, 1], ii[:, 2]]
    out = out.reshape(*batch, a.shape[3])
    return out[..., 0] if scalar else out


def quadrilinear(
    chain: Sequence[np.ndarray],
    lod: float | np.ndarray,
    pos: np.ndarray,
    voxel_size: float = 1.0,
    origin: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """``textureLod`` with ``GL_LINEAR_MIPMAP_LINEAR`` over a mip chain (as returned by :func:`mip_chain`).

    ``voxel_size`` is the size of level 0 (level l has ``voxel_size * 2**l``); ``pos`` is ``(..., 3)`` world
    points; ``lod`` is a scalar or broadcastable to ``pos.shape[:-1]``. The lod is clamped to
    ``[0, len(chain) - 1]``; the result is ``(1 - t) * trilinear(level ⌊lod⌋) + t * trilinear(level ⌊lod⌋ + 1)``
    with ``t = lod - ⌊lod⌋``, each level sampled with :func:`trilinear_sample` (zero border).
    """
    p = np.asarray(pos, dtype=np.float64)
    batch = p.shape[:-1]
    top = len(chain) - 1
    lod_a = np.clip(np.broadcast_to(np.asarray(lod, dtype=np.float64), batch), 0.0, float(top)).reshape(-1)
    pf = p.reshape(-1, 3)
    lo = np.minimum(np.floor(lod_a).astype(np.int64), top)
    t = lod_a - lo
    hi = np.minimum(lo + 1, top)
    first = np.asarray(chain[0])
    out = np.zeros((len(pf), *first.shape[3:]), dtype=np.float64)
    for level in np.unique(np.concatenate([lo, hi])):
        w = np.where(lo == level, 1.0 - t, 0.0) + np.where(hi == level, t, 0.0)
        sel = w != 0
        if not sel.any():
            continue
        s = trilinear_sample(chain[level], voxel_size * 2.0**level, origin, pf[sel])
        wv = w[sel].reshape((-1,) + (1,) * (s.ndim - 1))
        out[sel] += wv * s
    return out.reshape(batch + first.shape[3:])
