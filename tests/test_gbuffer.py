"""The G-buffer (vbct/passes/gbuffer.py: visibility buffer + resolve) against independent float64 checks.

- Against a CPU ray caster: every pixel's ray (through its centre, from the float64 camera) is intersected with
  every scene triangle (the mover at its animated pose); where the nearest hit is unambiguous, the G-buffer holds
  that hit's position, its face normal and interpolated vertex normal turned to the viewer, and its material's
  albedo and emission. Left out: pixels whose centre lies within 0.05 px of the hit triangle's projected edges
  (the rasterizer snaps vertices to 1/256 px and decides edges by its own rule), nearly coplanar second hits
  (depth ties), and pixels where a cut-out material (the atrium grille) lies in front: its mask is a texture.
- Against the depth target: each position lies on its pixel's ray at the depth the rasterizer wrote.
"""

from __future__ import annotations

import numpy as np
import pytest

from vbct.passes.base import Frame
from vbct.renderer import Renderer, RenderSettings
from vbct.scenes import load_scene

SIZE = (64, 48)
TIME = 0.5  # atrium's mover away from its rest pose


def _triangles(scene, time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T, 3, 3) float64 world corners, (T, 3, 3) vertex normals (world), (T,) material of every triangle."""
    corners, normals, materials = [], [], []
    movers = [(np.eye(4), p) for p in scene.parts]
    movers += [(obj.animation.matrix(time), p) for obj in scene.dynamic_objects for p in obj.parts]
    for model, part in movers:
        tri = part.indices.reshape(-1, 3)
        world = np.asarray(part.positions, np.float64) + np.asarray(part.origin, np.float64)
        world = world @ model[:3, :3].T + model[:3, 3]
        normal = np.asarray(part.normals, np.float64) @ np.linalg.inv(model[:3, :3])  # inverse transpose
        corners.append(world[tri])
        normals.append(normal[tri])
        materials.append(np.full(len(tri), part.material))
    return np.concatenate(corners), np.concatenate(normals), np.concatenate(materials)


def _rays(frame: Frame, offset: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """(H * W, 3) unit directions of the rays through the pixel centres + ``offset`` px (row 0 at the bottom)."""
    w, h = frame.size
    inv = np.linalg.inv(frame.view_proj)
    x, y = np.meshgrid((np.arange(w) + 0.5 + offset[0]) / w * 2 - 1, (np.arange(h) + 0.5 + offset[1]) / h * 2 - 1)
    far = np.stack([x, y, np.ones_like(x), np.ones_like(x)], axis=-1).reshape(-1, 4) @ inv.T
    d = far[:, :3] / far[:, 3:] - frame.eye
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _cast(eye: np.ndarray, dirs: np.ndarray, corners: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per ray (two-sided Moeller-Trumbore, float64): nearest and second-nearest hit distance, and the nearest
    triangle's index and barycentrics (u, v of corners 1, 2); inf and triangle -1 where nothing is hit."""
    p0, e1, e2 = corners[:, 0], corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    s = eye - p0
    q = np.cross(s, e1)
    out = np.full((len(dirs), 5), np.inf)
    for lo in range(0, len(dirs), 128):  # rays in chunks: rays x triangles arrays stay small
        d = dirs[lo:lo + 128]
        pvec = np.cross(d[:, None], e2[None])
        det = np.einsum("tk,rtk->rt", e1, pvec)
        ok = np.abs(det) > 1e-12
        det = np.where(ok, det, 1.0)
        u = np.einsum("tk,rtk->rt", s, pvec) / det
        v = (d @ q.T) / det
        t = np.einsum("tk,tk->t", e2, q)[None] / det
        t = np.where(ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0), t, np.inf)
        order = np.argsort(t, axis=1)[:, :2]
        rows = np.arange(len(d))
        tri = order[:, 0]
        found = np.isfinite(t[rows, tri])
        out[lo:lo + 128] = np.stack([t[rows, tri], t[rows, order[:, 1]] if t.shape[1] > 1 else np.inf,
                                     np.where(found, tri, -1), u[rows, tri], v[rows, tri]], axis=-1)
    return out[:, 0], out[:, 1], out[:, 2:]


def _read(r: Renderer, name: str) -> np.ndarray:
    gb = r.resource("gbuffer")
    tex = gb.textures[name]
    dtype = {"f1": "u1", "f2": "f2", "f4": "f4"}[tex.dtype]
    w, h = gb.size
    return np.frombuffer(tex.read(), dtype=dtype).reshape(h * w, 4).astype(np.float64)


@pytest.mark.parametrize("scene_name", ["cornell", "atrium"])
def test_gbuffer_matches_ray_cast(gpu, scene_name: str) -> None:
    scene = load_scene(scene_name)
    settings = RenderSettings.create("none", width=SIZE[0], height=SIZE[1], temporal="on")
    with Renderer(scene, settings, gpu=gpu) as r:
        r.render(time=0.0)
        r.render(time=TIME)
        frame = Frame(time=TIME, camera=scene.camera, size=SIZE)
        corners, normals, materials = _triangles(scene, TIME)
        eye, dirs = frame.eye, _rays(frame)
        near, second, nearest = _cast(eye, dirs, corners)
        tri, u, v = nearest[:, 0].astype(int), nearest[:, 1], nearest[:, 2]
        # Rays 0.07 px off the centre along x and y: an edge of any triangle within 0.05 px of the centre changes
        # the nearest triangle of one of them.
        edge = np.zeros(len(near), bool)
        for offset in ((0.07, 0.0), (-0.07, 0.0), (0.0, 0.07), (0.0, -0.07)):
            edge |= _cast(eye, _rays(frame, offset), corners)[2][:, 0] != tri
        cutout = np.array([m.has_alpha_mask for m in scene.materials])
        # Pixels where a cut-out triangle is hit before the nearest opaque one: the mask decides, left out.
        blocked = np.zeros(len(near), bool)
        if cutout.any():
            blocked = near < _cast(eye, dirs, corners[~cutout[materials]])[0] * (1 - 1e-9)
        hit = tri >= 0
        clean = hit & ~blocked & ~edge & (second > near * (1 + 1e-4))
        position, geometric, normal = _read(r, "g_position"), _read(r, "g_geometric"), _read(r, "g_normal")
        albedo, emission = _read(r, "g_albedo") / 255.0, _read(r, "g_emission")
        gb = r.resource("gbuffer")
        # Coverage: exactly where a ray hits something (edges aside).
        sure = clean | (~hit)
        assert np.array_equal(position[sure, 3] == 1.0, hit[sure]), "coverage differs from the ray cast"
        assert clean.sum() > 0.5 * hit.sum(), f"only {clean.sum()} of {hit.sum()} covered pixels checked"
        d = dirs
        want = eye + near[:, None] * d
        got = position[:, :3] + gb.eye
        # float32 camera-relative arithmetic: ~1e-6 of the distance; 1e-4 of it is far below a texel of anything.
        err = np.linalg.norm(got - want, axis=1)[clean]
        assert err.max() <= 1e-4 * near[clean].max(), f"position error {err.max():.3g}"
        face = np.cross(corners[tri, 1] - corners[tri, 0], corners[tri, 2] - corners[tri, 0])
        face /= np.linalg.norm(face, axis=1, keepdims=True)
        face *= -np.sign(np.einsum("rk,rk->r", face, d))[:, None]
        # The targets are float16 (relative 2^-11); the GPU's normal comes from float32 pixel-ray differences.
        assert np.abs(geometric[clean, :3] - face[clean]).max() < 2e-3
        vn = (1 - u - v)[:, None] * normals[tri, 0] + u[:, None] * normals[tri, 1] + v[:, None] * normals[tri, 2]
        vn /= np.linalg.norm(vn, axis=1, keepdims=True)
        vn *= np.sign(np.einsum("rk,rk->r", vn, face))[:, None]
        assert np.abs(normal[clean, :3] - vn[clean]).max() < 2e-3
        mats = scene.materials
        untextured = np.array([m.base_color_texture is None for m in mats])[materials[tri]] & clean
        base = np.array([m.base_color[:3] for m in mats])[materials[tri]]
        assert np.abs(albedo[untextured, :3] - base[untextured]).max() <= 1.0 / 255  # 8-bit target: 1/2 step each
        em = np.array([m.emission for m in mats])[materials[tri]]
        assert np.abs(emission[clean, :3] - em[clean]).max() <= 1e-3 * max(1.0, em.max())  # float16
        # Depth: the position lies on its ray at the rasterizer's depth (24-bit: within a few steps of it).
        depth = np.frombuffer(gb.depth.read(), dtype="f4").reshape(-1).astype(np.float64)
        ndc = np.stack([*(np.meshgrid((np.arange(SIZE[0]) + 0.5) / SIZE[0] * 2 - 1,
                                      (np.arange(SIZE[1]) + 0.5) / SIZE[1] * 2 - 1)), np.zeros(SIZE[::-1])],
                       axis=-1).reshape(-1, 3)
        ndc[:, 2] = depth * 2 - 1
        world = np.concatenate([ndc, np.ones((len(ndc), 1))], axis=1) @ np.linalg.inv(frame.view_proj).T
        world = world[:, :3] / world[:, 3:]
        ndc2 = ndc.copy()
        ndc2[:, 2] += 2 * 8 * 2.0 ** -24  # 8 steps of the 24-bit window depth
        world2 = np.concatenate([ndc2, np.ones((len(ndc), 1))], axis=1) @ np.linalg.inv(frame.view_proj).T
        slack = np.linalg.norm(world2[:, :3] / world2[:, 3:] - world, axis=1)
        drawn = position[:, 3] == 1.0
        gap = np.linalg.norm(world - got, axis=1)
        assert (gap[drawn] <= slack[drawn] + 1e-5 * near[drawn & hit].max()).all(), f"depth gap {gap[drawn].max()}"
