"""Light paths no built-in scene exercises, each in a small scene made here with the scene model:

- spot lights: the cone falloff of direct light against the analytic profile of vbct/scene/model.py
  (smoothstep between cos(outer) and cos(inner), shaders/common/lights.glsl);
- the specular cone: a mirror-like floor (roughness 0.1, specular 1) reflects a red wall;
- the emission injection path: an emissive panel injected into the voxels lights the floor in front of it
  through the diffuse cones, and does not when the scene marks its emission as a light proxy.

Pixels are picked by projecting world points with a pinhole camera written here (not the renderer's matrices),
so a wrong camera convention fails the tests too.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from vbct.gl import Gpu
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import _Builder
from vbct.scene.model import Camera, Material, PointLight, Scene, SunLight

SIZE = 64
UP = np.array([0.0, 1.0, 0.0])


def _floor(builder: _Builder, half: float) -> None:
    builder.quad((-half, 0, -half), (half, 0, -half), (half, 0, half), (-half, 0, half), hint=UP, max_edge=1.0)


def _render(scene: Scene, gpu: Gpu, **settings) -> np.ndarray:
    """(H, W, 3) HDR, row 0 at the top."""
    s = RenderSettings.create(width=SIZE, height=SIZE, shadow_size=512, point_shadow_size=256, **settings)
    with Renderer(scene, s, gpu=gpu) as r:
        return r.render(0.0).hdr.astype(np.float64)


def _basis(cam: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    eye = np.asarray(cam.eye, np.float64)
    f = np.asarray(cam.target, np.float64) - eye
    f /= np.linalg.norm(f)
    right = np.cross(f, cam.up)
    right /= np.linalg.norm(right)
    return f, right, np.cross(right, f), math.tan(math.radians(cam.fov_y_deg) / 2.0)


def floor_points(cam: Camera) -> np.ndarray:
    """World point on the plane y = 0 seen through each pixel centre, (H, W, 3), row 0 at the top
    (square image: aspect 1)."""
    f, right, up, t = _basis(cam)
    c = (np.arange(SIZE) + 0.5) / SIZE * 2.0 - 1.0
    x, y = np.meshgrid(c, -c)  # row 0 = top: NDC y = +1
    d = f + (x[..., None] * right + y[..., None] * up) * t
    eye = np.asarray(cam.eye, np.float64)
    return eye + d * (-eye[1] / d[..., 1])[..., None]


def pixel_of(cam: Camera, p) -> tuple[int, int]:
    """(row, col) of world point p (row 0 at the top)."""
    f, right, up, t = _basis(cam)
    v = np.asarray(p, np.float64) - np.asarray(cam.eye, np.float64)
    z = v @ f
    x, y = (v @ right) / (z * t), (v @ up) / (z * t)
    row, col = int((1.0 - y) * 0.5 * SIZE), int((x + 1.0) * 0.5 * SIZE)
    assert z > 0 and 1 <= row < SIZE - 1 and 1 <= col < SIZE - 1, f"{p} is not inside the image"
    return row, col


def _mean_at(img: np.ndarray, cam: Camera, p) -> np.ndarray:
    row, col = pixel_of(cam, p)
    return img[row - 1:row + 2, col - 1:col + 2].reshape(-1, 3).mean(axis=0)


# --- spot lights ---------------------------------------------------------------------------------------------
SPOT = PointLight(position=(0.0, 2.0, 0.0), color=(1.0, 0.9, 0.8), intensity=5.0, profile="spot",
                  axis=(0.0, -1.0, 0.0), inner_angle_deg=20.0, outer_angle_deg=35.0)
SPOT_ALBEDO = 0.8  # 204/255 exactly in the RGBA8 G-buffer


def spot_scene() -> Scene:
    b = _Builder()
    _floor(b, 4.0)
    return Scene(name="spot", materials=[Material("white", (SPOT_ALBEDO,) * 3, roughness=1.0)],
                 parts=[b.part(0, "floor")], point_lights=[SPOT], ambient=(0.0, 0.0, 0.0),
                 camera=Camera(eye=(0.0, 3.5, 0.0), target=(0.0, 0.0, 0.0), up=(0.0, 0.0, -1.0), fov_y_deg=60.0,
                               near=0.1, far=20.0))


def smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def test_spot_light_cone_falloff(gpu: Gpu) -> None:
    """Floor under a spot light pointing down, seen from straight above, direct light only. The measured
    profile is the image divided by the Lambert term without the cone, albedo/pi * I / r^2 * cos(theta_i):
    1 inside the inner angle, 0 outside the outer one, monotone in between, and equal to the analytic
    smoothstep everywhere. Everything is fp32 at the same pixel-centre points and the floor is unoccluded
    (PCF visibility 1): measured max error 9e-7 of the on-axis value; bound 2e-5 (~300 fp32 ulps)."""
    scene = spot_scene()
    hdr = _render(scene, gpu)
    p = floor_points(scene.camera)
    d = np.asarray(SPOT.position) - p
    r2 = (d * d).sum(-1)
    L = d / np.sqrt(r2)[..., None]
    cos_axis = L @ -np.asarray(SPOT.axis)  # angle between the axis and the direction to the point
    I = SPOT.intensity * np.asarray(SPOT.color)
    lambert = SPOT_ALBEDO / math.pi * I * (L[..., 1] / r2)[..., None]  # cos(theta_i) = L.y on the floor
    expected = lambert * smoothstep(math.cos(math.radians(SPOT.outer_angle_deg)),
                                    math.cos(math.radians(SPOT.inner_angle_deg)), cos_axis)[..., None]
    peak = lambert.max()
    err = np.abs(hdr - expected).max() / peak
    assert err < 2e-5, f"max error {err:.2e} of the on-axis value"

    theta = np.degrees(np.arccos(np.clip(cos_axis, -1.0, 1.0)))
    profile = (hdr / lambert)[..., 0]
    inner, outer = theta < SPOT.inner_angle_deg - 0.5, theta > SPOT.outer_angle_deg + 0.5
    assert inner.sum() > 100 and outer.sum() > 100
    np.testing.assert_allclose(profile[inner], 1.0, atol=2e-5)
    assert np.abs(hdr[outer]).max() == 0.0  # no light outside the cone at all
    band = ~inner & ~outer
    order = np.argsort(theta[band])
    assert band.sum() > 100 and (np.diff(profile[band][order]) <= 2e-5).all()  # monotone, to fp32 noise
    assert profile[band].max() - profile[band].min() > 0.9  # and it really falls from ~1 to ~0 there


def test_direct_light_on_a_glossy_floor_is_the_model_brdf(gpu: Gpu) -> None:
    """The same spot light on a glossy floor (specular 1, roughness 0.5): every pixel's direct light equals
    the model's BRDF (test_brdf.brdf_model, float64) at wi = towards the light, wo = towards the eye, times
    I profile / r^2 cos(theta_i) -- so direct.frag passes the directions and material the way the model
    means them. The light and the eye share the axis, so the highlight is in the centre, 5.95x the Lambert
    peak. Measured max error 4e-6 of the peak; bound 1e-4 (fp32, plus the GGX lobe's 16 eps / a^2 = 2e-5
    relative, see test_brdf.tolerance)."""
    from test_brdf import brdf_model

    scene = spot_scene()
    scene.materials[0] = Material("glossy", (SPOT_ALBEDO,) * 3, roughness=0.5, specular=1.0)
    hdr = _render(scene, gpu)
    p = floor_points(scene.camera).reshape(-1, 3)
    d = np.asarray(SPOT.position) - p
    r2 = (d * d).sum(-1)
    wi = d / np.sqrt(r2)[:, None]
    wo = np.asarray(scene.camera.eye) - p
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    n = np.broadcast_to(UP, p.shape)
    ones = np.ones(len(p))
    f = brdf_model(np.full((len(p), 3), SPOT_ALBEDO), ones, 0.5 * ones, n, wi, wo)
    shape = smoothstep(math.cos(math.radians(SPOT.outer_angle_deg)), math.cos(math.radians(SPOT.inner_angle_deg)),
                       wi @ -np.asarray(SPOT.axis))
    expected = (f * SPOT.intensity * np.asarray(SPOT.color) * (shape * wi[:, 1] / r2)[:, None]).reshape(hdr.shape)
    lambert_peak = SPOT_ALBEDO / math.pi * SPOT.intensity / SPOT.position[1] ** 2
    assert expected.max() > 1.5 * lambert_peak  # the lobe really adds a highlight
    err = np.abs(hdr - expected).max() / expected.max()
    assert err < 1e-4, f"max error {err:.2e} of the peak"


def test_spot_light_outside_the_cone_stays_dark_when_narrowed(gpu: Gpu) -> None:
    """The same light with both angles halved: pixels between 17.5 and 35 degrees go dark, so the
    profile follows the light's angles rather than a fixed cone."""
    narrow = replace(SPOT, inner_angle_deg=10.0, outer_angle_deg=17.5)
    wide_scene, narrow_scene = spot_scene(), spot_scene()
    narrow_scene.point_lights = [narrow]
    wide, tight = _render(wide_scene, gpu), _render(narrow_scene, gpu)
    p = floor_points(wide_scene.camera)
    theta = np.degrees(np.arctan2(np.hypot(p[..., 0], p[..., 2]), SPOT.position[1]))
    ring = (theta > 18.0) & (theta < 19.5)
    assert ring.sum() > 20 and wide[ring].min() > 0.1 * wide.max() and tight[ring].max() == 0.0


# --- the specular cone ---------------------------------------------------------------------------------------
WALL_RED = (0.8, 0.05, 0.05)
MIRROR_CAMERA = Camera(eye=(0.0, 1.0, 3.0), target=(0.0, 0.3, -2.0), fov_y_deg=60.0, near=0.05, far=30.0)
# Floor points whose mirror ray from the camera hits the wall (z = -2, 0 <= y <= 3): the ray from floor point z
# reaches the wall at height (z + 2) / (3 - z), below 3 m for z < 1.75; all four are well inside the image.
MIRROR_POINTS = ((0.0, 0.0, -1.0), (0.8, 0.0, -0.3), (-0.8, 0.0, 0.3), (0.0, 0.0, 0.6))


def mirror_scene(floor_specular: float = 1.0) -> Scene:
    floor, wall = _Builder(), _Builder()
    _floor(floor, 4.0)
    wall.quad((-4, 0, -2), (4, 0, -2), (4, 3, -2), (-4, 3, -2), hint=(0.0, 0.0, 1.0), max_edge=1.0)
    mats = [Material("mirror", (0.5, 0.5, 0.5), roughness=0.1, specular=floor_specular),
            Material("red", WALL_RED, roughness=1.0)]
    sun = SunLight(direction=tuple(np.array([0.0, 0.5, 1.0]) / math.sqrt(1.25)), intensity=3.0)
    return Scene(name="mirror", materials=mats, parts=[floor.part(0, "floor"), wall.part(1, "wall")],
                 camera=MIRROR_CAMERA, sun=sun, ambient=(0.0, 0.0, 0.0))


MIRROR_SETTINGS = {"structure": "dense", "voxels": 64}


def _rg(c: np.ndarray) -> float:
    return float(c[0] / max(c[1], 1e-9))


def test_mirror_floor_reflects_the_red_wall(gpu: Gpu) -> None:
    """The specular term alone (--view specular) on the mirror floor in front of the wall has the wall's
    hue: the wall's radiance is sun * cos * albedo / pi, R/G = 0.8 / 0.05 = 16 (measured 15.7 at all four
    points; bound 12..20). Its level is the wall's radiance times the cone's weight (~1 for a narrow lobe
    with specular 1): 3 * 0.894 * 0.8 / pi = 0.683, measured 0.585..0.616 (fp16 voxels, the cone's opacity
    stopping at 0.99, the mip blend at the wall's edge voxel); bound 0.7x..1.1x."""
    spec = _render(mirror_scene(), gpu, view="specular", **MIRROR_SETTINGS)
    wall_radiance = 3.0 * (1.0 / math.sqrt(1.25)) * WALL_RED[0] / math.pi
    for p in MIRROR_POINTS:
        c = _mean_at(spec, MIRROR_CAMERA, p)
        assert 12.0 < _rg(c) < 20.0, (p, c)
        assert 0.7 * wall_radiance < c[0] < 1.1 * wall_radiance, (p, c, wall_radiance)


def test_the_reflection_comes_from_the_specular_term(gpu: Gpu) -> None:
    """In the composite, the floor in front of the wall turns red with the specular term and stays close to
    grey without it (then only the diffuse bounce of the wall tints it): R/G measured 3.3 with it against
    1.04..1.27 without; bound 2x and < 2. A floor with specular weight 0 reflects nothing (its specular view
    is below 1 % of the mirror's; measured exactly 0)."""
    scene = mirror_scene()
    with_spec = _render(scene, gpu, **MIRROR_SETTINGS)
    without = _render(scene, gpu, terms=("direct", "diffuse", "ao"), **MIRROR_SETTINGS)
    matte = _render(mirror_scene(floor_specular=0.0), gpu, view="specular", **MIRROR_SETTINGS)
    mirror = _render(scene, gpu, view="specular", **MIRROR_SETTINGS)
    for p in MIRROR_POINTS:
        a, b = _mean_at(with_spec, MIRROR_CAMERA, p), _mean_at(without, MIRROR_CAMERA, p)
        assert _rg(a) > 2.0 * _rg(b), (p, a, b)
        assert _rg(b) < 2.0, (p, b)
        assert _mean_at(matte, MIRROR_CAMERA, p).max() < 0.01 * _mean_at(mirror, MIRROR_CAMERA, p).max()


# --- emission injection ----------------------------------------------------------------------------------------
PANEL_EMISSION = (4.0, 2.0, 1.0)
PANEL_CAMERA = Camera(eye=(0.0, 2.0, 2.5), target=(0.0, 0.0, -0.5), fov_y_deg=60.0, near=0.05, far=30.0)
NEAR_PANEL = (0.0, 0.0, -0.5)  # floor, 0.5 m in front of the panel (z = -1)
FAR_FROM_PANEL = (0.0, 0.0, 1.0)  # 2 m in front of it


def panel_scene(proxy: bool) -> Scene:
    """A white floor and an emissive 1.6 x 1 m panel standing on it, no light at all."""
    floor, panel = _Builder(), _Builder()
    _floor(floor, 3.0)
    panel.quad((-0.8, 0, -1), (0.8, 0, -1), (0.8, 1, -1), (-0.8, 1, -1), hint=(0.0, 0.0, 1.0))
    mats = [Material("white", (0.8, 0.8, 0.8), roughness=1.0),
            Material("panel", (0.5, 0.5, 0.5), roughness=1.0, emission=PANEL_EMISSION)]
    return Scene(name="panel", materials=mats, parts=[floor.part(0, "floor"), panel.part(1, "panel")],
                 camera=PANEL_CAMERA, ambient=(0.0, 0.0, 0.0), emission_is_light_proxy=proxy)


def panel_irradiance_over_radiance(p) -> float:
    """E / L at floor point p from the panel (midpoint rule on a 400^2 grid, float64): the form-factor
    integral of cos(floor) cos(panel) / r^2 over the panel."""
    n = 400
    x, y = np.meshgrid((np.arange(n) + 0.5) / n * 1.6 - 0.8, (np.arange(n) + 0.5) / n)
    d = np.stack([x - p[0], y - p[1], np.full_like(x, -1.0 - p[2])], axis=-1)
    r2 = (d * d).sum(-1)
    cos_floor, cos_panel = d[..., 1] / np.sqrt(r2), -d[..., 2] / np.sqrt(r2)
    return float((cos_floor * cos_panel / r2).sum() * 1.6 / n**2)


@pytest.mark.parametrize("structure", ["dense", "clipmap", "svo"])
def test_emissive_panel_lights_the_floor_through_the_cones(gpu: Gpu, structure: str) -> None:
    """With no light in the scene, the floor in front of the panel is lit only by the panel's injected
    emission, gathered by the diffuse cones:
    - in the panel's hue: R:G:B = 4:2:1 on a white floor (measured exactly; bound 2 %: 8-bit emission
      relative to its per-channel maximum, fp16 voxels);
    - at about the analytic one-bounce radiance albedo / pi * L * integral cos cos / r^2 dA = 0.748 (R) 0.5 m
      in front of the panel: measured 0.51 dense, 0.57 clipmap, 0.42 svo (6 cones of 60 degrees sample a
      hemisphere the panel half fills); bound 0.4x..1.1x. (2 m away the cones see almost nothing of a panel
      low over the horizon: measured 1e-4 dense and 0 clipmap/svo against 0.075 -- a known limit of the
      surface-aware footprint, so not asserted);
    - not at all when the scene marks its emission as a light proxy: the floor is black (no light at all).
    The panel itself shows its emission in both cases (drawn, whatever is injected)."""
    # Isotropic voxels, the measured values above. Directional voxels (the default, with --face-model blend)
    # measure 0.20 dense, 0.19 clipmap, 0.17 svo (0.27x, 0.26x, 0.22x): a sample blends the lit face (d_z^2)
    # with faces nothing faces (d_y^2, black but opaque). The dense grid's face mean (--face-model mean,
    # common/voxel_faces.glsl FACE_MEAN) measures 0.93 (1.25x: its faces lie half a voxel or more in front of
    # the panel, and the floor voxels at the panel's foot share its emission) -- reported in issue 11, not
    # bounded here.
    settings = {"structure": structure, "voxels": 32, "voxel_model": "isotropic"}
    lit = _render(panel_scene(proxy=False), gpu, **settings)
    dark = _render(panel_scene(proxy=True), gpu, **settings)
    near = _mean_at(lit, PANEL_CAMERA, NEAR_PANEL)
    np.testing.assert_allclose(near / near[2], (4.0, 2.0, 1.0), rtol=0.02)
    analytic = 0.8 / math.pi * PANEL_EMISSION[0] * panel_irradiance_over_radiance(NEAR_PANEL)
    assert 0.4 * analytic < near[0] < 1.1 * analytic, (near, analytic)
    assert near.sum() > 3.0 * _mean_at(lit, PANEL_CAMERA, FAR_FROM_PANEL).sum()
    assert _mean_at(dark, PANEL_CAMERA, NEAR_PANEL).max() == 0.0
    panel_centre = (0.0, 0.5, -1.0)
    for img in (lit, dark):
        np.testing.assert_allclose(_mean_at(img, PANEL_CAMERA, panel_centre), PANEL_EMISSION, rtol=1e-6)
