"""Temporal stability scores of the diffuse GI term (issue 12, "Scores"), for any structure and preset:

- **flicker**: along a camera path over a static scene, each frame's indirect term against the previous
  frame's, reprojected (float64 world positions of the G-buffer projected with the previous camera, nearest
  pixel), over the pixels valid in both (the previous frame saw the same point: within 1.5 pixel footprints);
  the mean absolute difference relative to the mean indirect term. A perfectly stable GI scores the
  resampling difference only.
- **popping**: a dynamic object moved in 16 steps of 1/16 voxel (still camera); the GI change of each step is
  the mean absolute difference of the indirect term between consecutive frames; the score is the largest step
  over the mean step (<= 2 is the target: no step stands out as a voxel boundary crossing).

Both render through a real Renderer on the caller's Gpu; ``scores`` returns them as one JSON-able dict.
``proxy_error`` is the issue's error target with a 32-cone full-rate trace standing in for the path-traced
reference: indirect RMSE on the first frame at a pose (a camera cut) and after ``frames`` still frames.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from vbct.metrics import rmse
from vbct.renderer import Renderer
from vbct.scene.model import Animation, Camera, DynamicObject, Keyframe, Scene
from vbct.transforms import look_at, perspective

POP_STEPS = 16
FOOTPRINTS = 1.5  # a reprojected point within this many pixel footprints of the previous one is the same


def _indirect(r: Renderer) -> np.ndarray:
    from vbct.passes.gi_lowres import read_rgba

    return read_rgba(r.resource("indirect"))[..., :3].astype(np.float64)


def _dolly(scene: Scene, frames: int, fraction: float) -> list[Camera]:
    """The scene's camera path sampled at ``frames`` times, or (no path) the camera moved sideways by
    ``fraction`` of the scene diagonal in total."""
    cam = scene.camera
    if scene.camera_path is not None:
        path = scene.camera_path
        t0 = path.keys[0].time
        return [path.at(t0 + path.duration * i / max(frames - 1, 1), cam) for i in range(frames)]
    lo, hi = scene.bounds()
    eye, target = np.asarray(cam.eye, np.float64), np.asarray(cam.target, np.float64)
    side = np.cross(target - eye, np.asarray(cam.up, np.float64))
    side *= fraction * float(np.linalg.norm(hi - lo)) / max(float(np.linalg.norm(side)), 1e-30)
    out = []
    for i in range(frames):
        off = side * (i / max(frames - 1, 1))
        out.append(dataclasses.replace(cam, eye=tuple(eye + off), target=tuple(target + off)))
    return out


def _reproject(world: np.ndarray, camera: Camera, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Pixel (x, y) in GL order and view depth of world points seen by ``camera``, float64."""
    vp = perspective(camera.fov_y_deg, size[0] / size[1], camera.near, camera.far) @ look_at(
        camera.eye, camera.target, camera.up)
    clip = np.concatenate([world, np.ones((*world.shape[:-1], 1))], -1) @ vp.T
    uv = clip[..., :2] / clip[..., 3:4] * 0.5 + 0.5
    return np.floor(uv * np.asarray(size)).astype(np.int64), clip[..., 3]


def flicker(renderer: Renderer, scene: Scene, frames: int = 16, fraction: float = 0.02,
            time: float = 0.0, warmup: int = 16) -> float:
    """Mean |indirect_i - reprojected indirect_(i-1)| over pixels valid in both / mean indirect, after
    ``warmup`` still frames at the path's first pose (so a history starts converged, as in a session, rather
    than scoring its first frames' convergence)."""
    cams = _dolly(scene, frames, fraction)
    w, h = renderer.settings.render_size  # the G-buffer's
    for _ in range(warmup):
        renderer.render(time, camera=cams[0])
    prev: tuple[np.ndarray, np.ndarray, Camera] | None = None
    diffs, means = [], []
    for cam in cams:
        renderer.render(time, camera=cam)
        world = renderer.resource("gbuffer").world_positions()
        ind = _indirect(renderer)
        if prev is not None:
            p_world, p_ind, p_cam = prev
            px, depth = _reproject(world[..., :3], p_cam, (w, h))
            inside = (world[..., 3] != 0) & (px >= 0).all(-1) & (px[..., 0] < w) & (px[..., 1] < h) & (depth > 0)
            x, y = np.clip(px[..., 0], 0, w - 1), np.clip(px[..., 1], 0, h - 1)
            footprint = 2.0 * depth * np.tan(np.radians(p_cam.fov_y_deg) / 2.0) / h
            same = np.linalg.norm(p_world[y, x, :3] - world[..., :3], axis=-1) < FOOTPRINTS * footprint
            valid = inside & same & (p_world[y, x, 3] != 0)
            if valid.any():
                diffs.append(float(np.abs(ind - p_ind[y, x])[valid].mean()))
                means.append(float(ind[valid].mean()))
        prev = (world, ind, cam)
    return float(np.mean(diffs) / max(np.mean(means), 1e-30)) if diffs else 0.0


def stepped_scene(scene: Scene, step: float, steps: int = POP_STEPS, time: float = 0.0) -> Scene:
    """``scene`` with its first dynamic object frozen at its pose at ``time`` and then moved along x by
    ``step`` per unit of time, for ``steps`` units (frame k at t = k)."""
    obj = scene.dynamic_objects[0]
    k = obj.animation.sample(time)
    start = np.asarray(k.translation, np.float64)
    keys = [Keyframe(0.0, tuple(start), k.rotation_deg, k.scale),
            Keyframe(float(steps), tuple(start + np.array([step * steps, 0.0, 0.0])), k.rotation_deg, k.scale)]
    moved = DynamicObject(obj.name, obj.parts, Animation(keys, loop=False))
    return dataclasses.replace(scene, dynamic_objects=[moved, *scene.dynamic_objects[1:]])


def popping(renderer: Renderer, steps: int = POP_STEPS) -> dict[str, float]:
    """Render t = 0..steps of a ``stepped_scene`` renderer: the per-step GI change, its max over its mean."""
    renderer.render(0.0)
    prev = _indirect(renderer)
    changes = []
    for k in range(1, steps + 1):
        renderer.render(float(k))
        ind = _indirect(renderer)
        changes.append(float(np.abs(ind - prev).mean()))
        prev = ind
    mean = float(np.mean(changes))
    return {"max_step": max(changes), "mean_step": mean, "ratio": max(changes) / mean if mean > 0 else 0.0}


def scores(gpu: Any, scene: Scene, settings: Any, frames: int = 16) -> dict[str, Any]:
    """Flicker on ``scene`` with its objects frozen (time 0) and popping of its first dynamic object (if any)
    under ``settings``; the preset and structure are recorded beside them."""
    static = dataclasses.replace(scene, dynamic_objects=[])
    out: dict[str, Any] = {"structure": settings.structure, "preset": settings.preset,
                           "size": [settings.width, settings.height]}
    with Renderer(static, settings, gpu=gpu) as r:
        out["flicker"] = flicker(r, static, frames)
    if scene.dynamic_objects:
        with Renderer(scene, settings, gpu=gpu) as probe:
            voxel = float(probe.structure.voxel_size()) if probe.structure is not None else 1.0
        with Renderer(stepped_scene(scene, voxel / POP_STEPS), settings, gpu=gpu) as r:
            out["popping"] = popping(r)
    return out


def proxy_error(gpu: Any, scene: Scene, settings: Any, poses: int = 3, frames: int = 16,
                fraction: float = 0.05) -> list[dict[str, float]]:
    """Per pose of ``_dolly``: indirect RMSE against the 32-cone full-rate trace of the first frame and of
    frame ``frames`` (still camera), for ``settings``."""
    def indirect(cam: Camera, n: int, s: Any) -> np.ndarray:
        with Renderer(scene, s, gpu=gpu) as r:
            for _ in range(n):
                r.render(0.0, camera=cam)
            return _indirect(r)

    truth_settings = settings.replace(preset="reference", cones=32)  # full rate, no history, 32 cones
    out = []
    for cam in _dolly(scene, poses, fraction):
        truth = indirect(cam, 1, truth_settings)
        first, last = indirect(cam, 1, settings), indirect(cam, frames, settings)
        out.append({"first": rmse(first, truth), "accumulated": rmse(last, truth)})
    return out
