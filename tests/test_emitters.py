"""Emissive surfaces: a voxel emitter or a direct light, never both (the rule: vbct/scene/emitters.py).

A dark box (black walls, 2 m cube) with a white wall at z = +1 facing an emissive 0.8 x 0.8 m quad at z = -0.9
(albedo 0, so it only emits). The camera sits between them, looking at the white wall.
- As a voxel emitter (no light in the scene) the quad is injected and lights the wall through the diffuse
  cones, in every structure and its default voxel model (dense and clipmap directional, the SVO).
- As the area light (a PointLight 'area' whose area_quad is the quad) the wall's light is the direct term
  (Lambert's polygon irradiance, exact), and the quad is not injected: the indirect term stays near zero.
"""

from __future__ import annotations

import numpy as np
import pytest
from area_light_tools import polygon_irradiance_over_radiance

from vbct.errors import SceneError
from vbct.gl import Gpu
from vbct.renderer import Renderer, RenderSettings
from vbct.report import read_gbuffer
from vbct.scene.builtin import _Builder
from vbct.scene.emitters import check_emitters, light_materials, voxel_emitters
from vbct.scene.model import Camera, Material, PointLight, Scene

SIZE = 48
EMISSION = (4.0, 2.0, 1.0)
WALL_ALBEDO = 0.8
QUAD = ((-0.4, 0.6, -0.9), (0.4, 0.6, -0.9), (0.4, 1.4, -0.9), (-0.4, 1.4, -0.9))  # CCW seen from +z: faces +z
CAMERA = Camera(eye=(0.0, 1.0, 0.0), target=(0.0, 1.0, 1.0), fov_y_deg=60.0, near=0.05, far=10.0)


def dark_box(area_light: bool) -> Scene:
    room, wall, quad = _Builder(), _Builder(), _Builder()
    room.box((-1, 0, -1), (1, 2, 1), inward=True, faces="xXyYz", max_edge=0.5)
    wall.quad((-1, 0, 1), (1, 0, 1), (1, 2, 1), (-1, 2, 1), hint=(0.0, 0.0, -1.0), max_edge=0.5)
    quad.quad(*QUAD, hint=(0.0, 0.0, 1.0))
    mats = [Material("black", (0.0, 0.0, 0.0), roughness=1.0), Material("white", (WALL_ALBEDO,) * 3, roughness=1.0),
            Material("emitter", (0.0, 0.0, 0.0), roughness=1.0, emission=EMISSION)]
    lights = [PointLight(position=(0.0, 1.0, -0.9), color=EMISSION, intensity=0.64, profile="area",
                         axis=(0.0, 0.0, 1.0), area_quad=QUAD, area_radiance=EMISSION)] if area_light else []
    return Scene(name="dark_box", materials=mats, parts=[room.part(0, "room"), wall.part(1, "wall"),
                                                         quad.part(2, "quad")],
                 camera=CAMERA, point_lights=lights, ambient=(0.0, 0.0, 0.0))


def _render(gpu: Gpu, scene: Scene, **settings) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Composite and direct HDR (float64), world positions and normals of the frame."""
    s = RenderSettings.create(width=SIZE, height=SIZE, point_shadow_size=128, **settings)
    with Renderer(scene, s, gpu=gpu) as r:
        hdr = r.render(0.0).hdr.astype(np.float64)
        direct = r.resource("direct")
        P, N = read_gbuffer(r, "g_position"), read_gbuffer(r, "g_normal")
        img = np.frombuffer(direct.read(), np.float32).reshape(SIZE, SIZE, 4)[::-1, :, :3].astype(np.float64)
    return hdr, img, P, N


def _wall_centre(P: np.ndarray) -> np.ndarray:
    """The white wall within 0.3 m of its centre (0, 1, 1)."""
    return (P[..., 3] > 0) & (P[..., 2] > 0.999) & (np.abs(P[..., 0]) < 0.3) & (np.abs(P[..., 1] - 1) < 0.3)


def _oracle(P: np.ndarray, m: np.ndarray) -> np.ndarray:
    """albedo / pi x L x E/L of the quad at each pixel of ``m``: (n, 3)."""
    up = np.tile([0.0, 0.0, -1.0], (int(m.sum()), 1))
    e = polygon_irradiance_over_radiance(P[m][:, :3], up, QUAD)
    return WALL_ALBEDO / np.pi * np.asarray(EMISSION) * e[:, None]


def test_the_rule_names_each_emitter_once() -> None:
    assert voxel_emitters(dark_box(False)) == {2} and light_materials(dark_box(False)) == set()
    assert voxel_emitters(dark_box(True)) == set() and light_materials(dark_box(True)) == {2}
    scene = dark_box(True)
    extra = _Builder()
    extra.quad((0.5, 0.1, 0.5), (0.9, 0.1, 0.5), (0.9, 0.5, 0.5), (0.5, 0.5, 0.5), hint=(0.0, 0.0, -1.0))
    scene.parts.append(extra.part(2, "second"))  # the light's material on a quad no light stands for
    with pytest.raises(SceneError, match="no light stands for"):
        check_emitters(scene)


# (structure, voxels, bounds on wall / analytic) with the default voxel model of each. Measured: dense 32^3
# directional 1.157 (its faces lie in front of the quad: a face emits over a whole voxel); clipmap 64^3 x 6
# directional 0.509 (at 32^3 the wall, 1 m from the camera, reads nothing through any cone -- 0 also with a
# lit wall instead of the emitter: a clipmap coverage limit, not emission's); SVO 32^3 directional 0.717 (its
# faces compose front to back like the dense grid's; the isotropic SVO's mips lost the one-voxel-thin emitter
# as 2^-level: 0.089, 0.044 at 64^3, 0.028 at 128^3). Bounds: about 0.5x..1.5x of each measurement, never
# including 0.
EMITTER_CASES = [("dense", 32, 0.6, 1.6), ("clipmap", 64, 0.25, 1.0), ("svo", 32, 0.35, 1.1)]


@pytest.mark.parametrize(("structure", "voxels", "lo", "hi"), EMITTER_CASES, ids=[c[0] for c in EMITTER_CASES])
def test_voxel_emitter_lights_the_facing_wall(gpu: Gpu, structure: str, voxels: int, lo: float, hi: float) -> None:
    """No light: the wall is lit by the injected quad alone, in its hue (R:G:B = 4:2:1 within 2 %: 8-bit
    emission, fp16 voxels) and at a fraction of the analytic one-bounce radiance albedo / pi x L x E/L that
    depends on the structure (bounds above); the direct term is black."""
    hdr, direct, P, _ = _render(gpu, dark_box(False), structure=structure, voxels=voxels)
    m = _wall_centre(P)
    assert m.sum() > 50
    got, exact = hdr[m].mean(axis=0), _oracle(P, m).mean(axis=0)
    assert direct[m].max() == 0.0
    np.testing.assert_allclose(got / got[2], np.asarray(EMISSION) / EMISSION[2], rtol=0.02)
    assert lo * exact[0] < got[0] < hi * exact[0], f"{structure}: wall / analytic {got[0] / exact[0]:.3f}"


def test_area_light_is_not_injected(gpu: Gpu) -> None:
    """The quad as the area light: the wall's direct term is Lambert's polygon irradiance (0.2 %: float32
    shading), and the indirect term (composite - direct) stays under 2 % of it (measured 0: the walls are
    black, the quad reflects nothing). With the quad injected as well (the rule bypassed) it measures 116 %."""
    hdr, direct, P, _ = _render(gpu, dark_box(True), structure="dense", voxels=32)
    m = _wall_centre(P)
    exact = _oracle(P, m)
    np.testing.assert_allclose(direct[m], exact, rtol=2e-3)
    indirect = (hdr[m] - direct[m]).sum(axis=1).mean()
    assert indirect < 0.02 * direct[m].sum(axis=1).mean(), indirect
