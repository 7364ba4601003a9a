"""Temporal accumulation of the diffuse cones (vbct/passes/temporal.py, shaders/gi/temporal.frag) and the
G-buffer's motion vectors, on the real GL passes.

- Motion vectors: under camera motion over a static scene, each pixel's previous uv and view depth equal the
  float64 projection of its world position with the previous camera, and the previous frame's G-buffer holds
  the same world point there; a moving object's pixels reproject through its previous transform.
- A still camera converges to full resolution: gi-scale 2 after 16 frames (each pixel traced exactly at 4 of
  them, with 4 cone rotations) matches the full-resolution accumulation of the same 4 rotations, and is no
  further from a 32-cone trace (the converged stand-in) than the reference preset's fixed 6 cones are.
- A moved object leaves no ghost: where it was, the history is rejected (object ID and depth) and the result is
  the frame without history; on the static surfaces whose light it changed, the clamp drops most of the old
  light at once.
- A camera cut forgets the history: the frame after a jump (detected, vbct.camera_cut, or declared with
  ``render(cut=True)``) is bit for bit a fresh renderer's first frame at that camera; a path-sized step keeps it.
"""

from __future__ import annotations

import numpy as np
import pytest

from vbct.gl import Gpu
from vbct.passes.gi_lowres import read_rgba
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import atrium, atrium_static, cornell
from vbct.scene.model import Camera

SIZE = 64


def _rms(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> float:
    d = (a - b)[..., :3] if mask is None else (a - b)[mask][..., :3]
    return float(np.sqrt(np.mean(d ** 2)))


def _project(camera: Camera, world: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """float64 uv and view depth of world points seen by ``camera`` (the oracle of the motion vectors)."""
    from vbct.transforms import look_at, perspective

    vp = perspective(camera.fov_y_deg, size[0] / size[1], camera.near, camera.far) @ look_at(
        camera.eye, camera.target, camera.up)
    clip = np.concatenate([world, np.ones((*world.shape[:-1], 1))], -1) @ vp.T
    return clip[..., :2] / clip[..., 3:4] * 0.5 + 0.5, clip[..., 3]


def test_motion_vectors_reproject_a_static_scene_under_camera_motion(gpu: Gpu) -> None:
    scene = atrium_static()
    a = scene.camera
    b = Camera(eye=tuple(np.add(a.eye, [0.4, 0.15, -0.3])), target=tuple(np.add(a.target, [0.8, 0.0, 0.0])),
               up=a.up, fov_y_deg=a.fov_y_deg, near=a.near, far=a.far)
    s = RenderSettings.create("none", width=SIZE, height=SIZE, temporal="on")
    with Renderer(scene, s, gpu=gpu) as r:
        r.render(0.0, camera=a)
        world_a = r.resource("gbuffer").world_positions()
        r.render(0.0, camera=b)
        gb = r.resource("gbuffer")
        world_b, motion = gb.world_positions(), read_rgba(gb.textures["g_motion"])
    hit = world_b[..., 3] != 0
    uv, depth = _project(a, world_b[..., :3], (SIZE, SIZE))
    # float32 positions, matrices and interpolation: 1e-4 of the image is 1/150 pixel here.
    assert np.abs(motion[..., :2] - uv)[hit].max() < 1e-4
    assert (np.abs(motion[..., 3] - depth) / depth)[hit].max() < 1e-4
    assert (motion[..., 2][hit] == 0).all()  # static geometry: object ID 0
    # The previous frame saw the same world point at the reprojected pixel (inside one surface: away from
    # silhouettes, the nearest pixel's point is within one pixel footprint, ~2 depth * tan(fov/2) / SIZE).
    inside = hit & (uv > 0).all(-1) & (uv < 1).all(-1)
    px = np.clip(np.floor(uv * SIZE).astype(int), 0, SIZE - 1)
    seen = world_a[px[..., 1], px[..., 0], :3]
    footprint = 2.0 * depth * np.tan(np.radians(a.fov_y_deg) / 2.0) / SIZE
    close = np.linalg.norm(seen - world_b[..., :3], axis=-1) < 1.5 * footprint
    assert close[inside].mean() > 0.85  # the rest: silhouettes and disocclusions


def test_motion_vectors_follow_a_moving_object(gpu: Gpu) -> None:
    scene = atrium()
    s = RenderSettings.create("none", width=SIZE, height=SIZE, temporal="on")
    t0, t1 = 5.5, 6.0  # the block comes close to the camera
    with Renderer(scene, s, gpu=gpu) as r:
        r.render(t0)
        r.render(t1)
        gb = r.resource("gbuffer")
        world, motion = gb.world_positions(), read_rgba(gb.textures["g_motion"])
    mover = motion[..., 2] == 1
    assert mover.sum() > 10, "the moving block must be in view"
    anim = scene.dynamic_objects[0].animation
    back = anim.matrix(t0) @ np.linalg.inv(anim.matrix(t1))  # its t1 points where they were at t0
    p = np.concatenate([world[..., :3], np.ones((SIZE, SIZE, 1))], -1) @ back.T
    uv, _ = _project(scene.camera, p[..., :3], (SIZE, SIZE))
    assert np.abs(motion[..., :2] - uv)[mover].max() < 1e-4
    own = (np.stack(np.meshgrid(np.arange(SIZE), np.arange(SIZE)), -1) + 0.5) / SIZE
    assert np.abs(motion[..., :2] - own)[mover].max() > 1.0 / SIZE  # it did move on screen


def _indirect(gpu: Gpu, scene, frames: int, times: list[float] | None = None, **settings) -> tuple:
    s = RenderSettings.create("dense", width=SIZE, height=SIZE, voxels=32, shadow_size=512, **settings)
    with Renderer(scene, s, gpu=gpu) as r:
        for k in range(frames):
            r.render(times[k] if times else 0.0)
        temporal = r.pass_named("gi_temporal")
        n = temporal.history_length() if temporal is not None else None
        ids = read_rgba(r.resource("gbuffer").textures["g_motion"])[..., 2] if "temporal" in settings else None
        return read_rgba(r.resource("indirect")), n, ids


def test_still_camera_converges_to_full_resolution(gpu: Gpu) -> None:
    """Measured on llvmpipe (Cornell, 64^2, dense 32^3): the 4-rotation accumulations at scales 2 and 1 differ
    by 0.23x what the rotations change the image (bound 0.4x: the clamp and the nearest-depth fallback at
    edges are the difference); against the 32-cone trace the 16-frame result's RMSE is 0.59x the reference
    preset's (bound 1.0x: no worse than the fixed 6 cones)."""
    scene = cornell()
    ref6, _, _ = _indirect(gpu, scene, 1)
    ref32, _, _ = _indirect(gpu, scene, 1, cones=32)
    full4, _, _ = _indirect(gpu, scene, 4, temporal="on")
    low16, n, _ = _indirect(gpu, scene, 16, temporal="on", gi_scale=2)
    hit = ref6[..., 3] < 1.0  # geometry (the background keeps AO 1 and no light)
    assert np.median(n[hit]) == 4  # every pixel traced exactly at 4 of the 16 frames
    spread = _rms(full4, ref6, hit)
    err = _rms(low16, full4, hit)
    print(f"scale-2 x16 vs scale-1 x4: {err:.4g}; rotations' spread {spread:.4g}; vs 32 cones: "
          f"{_rms(low16, ref32, hit):.4g} (reference preset {_rms(ref6, ref32, hit):.4g})")
    assert err < 0.4 * spread
    assert _rms(low16, ref32, hit) <= _rms(ref6, ref32, hit)


def _moved(gpu: Gpu, scale: int, reset_last: bool, **settings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(indirect, history length, object IDs) after 16 frames at t = 6 and one at t = 7; ``reset_last``
    forgets the history before the last frame (same jitter and cone rotation, no history)."""
    s = RenderSettings.create("dense", width=SIZE, height=SIZE, voxels=32, shadow_size=512, temporal="on",
                              gi_scale=scale, **settings)
    with Renderer(atrium(), s, gpu=gpu) as r:
        for i, t in enumerate([6.0] * 16 + [7.0]):
            if i == 16 and reset_last:
                r.pass_named("gi_temporal").reset()
            r.render(t)
        ids = read_rgba(r.resource("gbuffer").textures["g_motion"])[..., 2]
        return read_rgba(r.resource("indirect")), r.pass_named("gi_temporal").history_length(), ids


@pytest.mark.parametrize("scale", [1, 2])
def test_a_moved_object_leaves_no_ghost(gpu: Gpu, scale: int) -> None:
    """The atrium's block jumps (t 6.0 -> 7.0, near the camera) after 16 still frames. Where it was, every
    history tap is rejected (another object ID, another depth): at most this frame's exact sample remains, and
    the result there is exactly the frame rendered without any history (same jitter and cone rotation), while
    the static surroundings kept theirs."""
    out, n, ids_new = _moved(gpu, scale, reset_last=False)
    fresh, _, _ = _moved(gpu, scale, reset_last=True)
    _, _, ids_old = _indirect(gpu, atrium(), 1, [6.0], temporal="on", gi_scale=scale)
    uncovered = (ids_old == 1) & (ids_new == 0)
    assert uncovered.sum() > 50
    assert n[uncovered].max() <= 1
    assert np.array_equal(out[uncovered], fresh[uncovered])
    static = (ids_old == 0) & (ids_new == 0)
    assert np.median(n[static]) >= 3  # elsewhere the history was kept ...
    assert not np.array_equal(out[static], fresh[static])  # ... and used


def test_light_that_changed_with_the_move_is_clamped(gpu: Gpu) -> None:
    """On the static surfaces whose indirect light the block's jump changed (by > 0.02 in the full-rate
    frames at t 6 and 7), the first frame after the jump keeps < 1/2 of the old light relative to the frame
    without history: g of out - fresh = g (old - new), least squares (measured 0.38 with the 1-sigma clamp
    used while something moves; 0.78 at 3 sigma; ~1 or more without a clamp, where the history is 7/8 old).
    The isotropic voxel model: its light leaks make the block's change of the surroundings large enough to
    measure (with the directional default only ~80 pixels change by > 0.01, and g drowns in the cone-rotation
    noise)."""
    model = {"voxel_model": "isotropic"}
    out, _, ids_new = _moved(gpu, 2, reset_last=False, **model)
    fresh, _, _ = _moved(gpu, 2, reset_last=True, **model)
    _, _, ids_old = _indirect(gpu, atrium(), 1, [6.0], temporal="on", gi_scale=2, **model)
    old, _, _ = _indirect(gpu, atrium(), 1, [6.0], **model)
    new, _, _ = _indirect(gpu, atrium(), 1, [7.0], **model)
    changed = (ids_old == 0) & (ids_new == 0) & (np.abs(old - new)[..., :3].max(-1) > 0.02)
    assert changed.sum() > 50
    d = (old - new)[changed][:, :3].ravel()
    kept = float(np.dot((out - fresh)[changed][:, :3].ravel(), d) / np.dot(d, d))
    print(f"{int(changed.sum())} px whose light changed keep {kept:.3f} of the old light")
    assert kept < 0.5


def _cut_settings() -> RenderSettings:
    return RenderSettings.create("dense", width=SIZE, height=SIZE, voxels=32, shadow_size=512,
                                 preset="interactive")


def _moved_camera(camera: Camera, dx: float) -> Camera:
    """``camera`` moved by ``dx`` along x, looking the same way (no turn)."""
    return Camera(eye=tuple(np.add(camera.eye, [dx, 0.0, 0.0])), target=tuple(np.add(camera.target, [dx, 0.0, 0.0])),
                  up=camera.up, fov_y_deg=camera.fov_y_deg, near=camera.near, far=camera.far)


def _fresh(gpu: Gpu, scene, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    with Renderer(scene, _cut_settings(), gpu=gpu) as r:
        hdr = r.render(0.0, camera=camera).hdr
        return hdr, read_rgba(r.resource("indirect"))


@pytest.mark.parametrize("declared", [False, True])
def test_a_camera_cut_forgets_the_history(gpu: Gpu, declared: bool) -> None:
    """The interactive preset after 6 frames at the atrium's camera. Detected: the camera jumps 6 units along the
    hall (0.23 of the scene's 26.4-unit diagonal, over vbct.camera_cut's 0.125); declared: it moves a path step
    (0.1 units) with ``cut=True``. Either way the frame is exactly a fresh renderer's first frame there (same
    jitter and cone rotation, no history: bit for bit, image and indirect term) and says so in its stats."""
    scene = atrium_static()
    here = scene.camera
    there = _moved_camera(here, 0.1 if declared else -6.0)
    with Renderer(scene, _cut_settings(), gpu=gpu) as r:
        for _ in range(6):
            r.render(0.0, camera=here)
        got = r.render(0.0, camera=there, cut=declared)
        indirect = read_rgba(r.resource("indirect"))
        n = r.pass_named("gi_temporal").history_length()
    fresh_hdr, fresh_indirect = _fresh(gpu, scene, there)
    assert got.stats.get("camera_cut") is True
    assert n.max() <= 1  # at most this frame's own exact sample
    assert np.array_equal(got.hdr, fresh_hdr)
    assert np.array_equal(indirect, fresh_indirect)


def test_a_path_step_keeps_the_history(gpu: Gpu) -> None:
    """Steps of 0.2 units (0.008 diagonals, about what the viewer's capped flying moves in 0.1 s without Shift)
    along the hall: no cut, the history grows (median 2 exact visits after 8 frames at gi-scale 2, 4 pixels per
    block) and the frame differs from a fresh renderer's."""
    scene = atrium_static()
    with Renderer(scene, _cut_settings(), gpu=gpu) as r:
        for k in range(8):
            camera = _moved_camera(scene.camera, -0.2 * k)
            got = r.render(0.0, camera=camera)
            assert "camera_cut" not in got.stats
        n = r.pass_named("gi_temporal").history_length()
    fresh_hdr, _ = _fresh(gpu, scene, camera)
    hit = n > 0
    assert np.median(n[hit]) >= 2
    assert not np.array_equal(got.hdr, fresh_hdr)
