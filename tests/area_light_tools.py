"""Oracles and regions of the Cornell area-light tests (tests/test_area_light.py): Lambert's polygon irradiance
in NumPy (float64) and the pixel masks of the visible block faces and of the floor's penumbra."""

from __future__ import annotations

import numpy as np

from vbct.scene.builtin import _CORNELL_QUADS, CORNELL_LIGHT_QUAD


def polygon_irradiance_over_radiance(points: np.ndarray, normals: np.ndarray,
                                     quad: object = CORNELL_LIGHT_QUAD) -> np.ndarray:
    """E / L of a uniform one-sided polygon at each point (N, 3) with unit normal (N, 3), unoccluded: Lambert's
    formula 1/2 sum_i angle_i n.unit(r_i x r_i+1) over the polygon clipped to the point's upper half-space,
    evaluated on a 64 x 64 subdivision of the quad instead of clipping analytically (a cell is kept when its
    centre is above the plane: the clip's error is under one cell's share, < 0.1 % here)."""
    q = np.asarray(quad, np.float64)
    k = 64
    t = np.arange(k + 1) / k
    u, v = np.meshgrid(t, t, indexing="ij")
    grid = ((1 - u) * (1 - v))[..., None] * q[0] + (u * (1 - v))[..., None] * q[1] + \
        (u * v)[..., None] * q[2] + ((1 - u) * v)[..., None] * q[3]
    cells = np.stack([grid[:-1, :-1], grid[1:, :-1], grid[1:, 1:], grid[:-1, 1:]], axis=2).reshape(-1, 4, 3)
    centres = cells.mean(axis=1)
    out = np.zeros(len(points))
    for i, (p, n) in enumerate(zip(np.asarray(points, np.float64), np.asarray(normals, np.float64), strict=True)):
        keep = (centres - p) @ n > 0
        r = cells[keep] - p
        r /= np.linalg.norm(r, axis=-1, keepdims=True)
        a, b = r, np.roll(r, -1, axis=1)
        c = np.cross(a, b)
        s = np.linalg.norm(c, axis=-1)
        ang = np.arctan2(s, (a * b).sum(-1))
        f = (ang[..., None] * c / np.maximum(s, 1e-300)[..., None]).sum(axis=(0, 1)) * 0.5
        out[i] = abs(float(f @ n))
    return out


def _plane(quad: list) -> tuple[np.ndarray, np.ndarray]:
    q = np.asarray(quad, np.float64)
    n = np.cross(q[1] - q[0], q[2] - q[0])
    return q[0], n / np.linalg.norm(n)


def block_face_masks(P: np.ndarray, N: np.ndarray, margin: float = 8.0) -> dict[str, np.ndarray]:
    """Pixels on each camera-facing block face (G-buffer world positions P (H, W, 4), normals N (H, W, >=3)):
    within 0.5 mm of the face's plane, its normal, ``margin`` mm inside its edges."""
    out = {}
    for block in ("short_block", "tall_block"):
        for k, quad in enumerate(_CORNELL_QUADS[block]):
            o, n = _plane(quad)
            q = np.asarray(quad, np.float64)
            p = P[..., :3].astype(np.float64)
            m = (P[..., 3] > 0) & (np.abs((p - o) @ n) < 0.5) & (np.abs(N[..., :3] @ n) > 0.99)
            for a, b in zip(q, np.roll(q, -1, axis=0), strict=True):  # inside every edge by the margin
                inward = np.cross(n, b - a)
                inward /= np.linalg.norm(inward)
                m &= (p - a) @ inward > margin
            if m.sum() > 0:
                out[f"{block}[{k}]"] = m
    return out
