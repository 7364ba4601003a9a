"""The rasterizer foundation against geometry and light we can compute by hand: G-buffer normals and
positions, point-light irradiance, shadows, alpha cut-outs, the default scene, the NaN guard.

Pixels are chosen by projecting known world points with the same camera matrices the passes use
(vbct.passes.base.Frame); G-buffer textures are read back in GL order (row 0 = bottom).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vbct.passes.base import Frame
from vbct.renderer import NumericalError, Renderer, RenderSettings, check_finite
from vbct.scene.builtin import CORNELL_LIGHT_AREA, CORNELL_LIGHT_RADIANCE, atrium, cornell, plane
from vbct.scene.model import Camera, Material, MeshPart, Scene, SunLight, Texture

SIZE = 128


def _read(tex, components: int | None = None) -> np.ndarray:
    """A texture as (H, W, C) in GL order (row 0 = bottom of the image)."""
    w, h = tex.size
    dtype = {"f1": np.uint8, "f2": np.float16, "f4": np.float32}[tex.dtype]
    c = components or tex.components
    return np.frombuffer(tex.read(), dtype=dtype).reshape(h, w, c).astype(np.float64)


def _frame(scene: Scene, size: tuple[int, int]) -> Frame:
    return Frame(time=0.0, camera=scene.camera, size=size)


def _pixel(frame: Frame, p) -> tuple[int, int]:
    """(column, GL row) of the pixel whose area contains the projection of world point p."""
    clip = frame.view_proj @ np.array([*p, 1.0])
    ndc = clip[:3] / clip[3]
    w, h = frame.size
    return int((ndc[0] * 0.5 + 0.5) * w), int((ndc[1] * 0.5 + 0.5) * h)


def _pixel_ray(frame: Frame, x: int, y: int) -> tuple[np.ndarray, np.ndarray]:
    """Eye and unit direction of the ray through the centre of pixel (x, GL row y)."""
    w, h = frame.size
    ndc = np.array([(x + 0.5) / w * 2 - 1, (y + 0.5) / h * 2 - 1, 1.0, 1.0])
    far = np.linalg.inv(frame.view_proj) @ ndc
    d = far[:3] / far[3] - frame.eye
    return frame.eye, d / np.linalg.norm(d)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v)


def _segment_hits(scene: Scene, a, b, parts: tuple[str, ...]) -> bool:
    """Does the open segment a-b cross any triangle of the named parts (Moller-Trumbore)?"""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    d = b - a
    for part in scene.parts:
        if part.name not in parts:
            continue
        tri = part.world_positions()[part.indices]
        e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        pv = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, pv)
        ok = np.abs(det) > 1e-12
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        tv = a - tri[:, 0]
        u = np.einsum("ij,ij->i", tv, pv) * inv
        qv = np.cross(tv, e1)
        v = (qv @ d) * inv
        t = np.einsum("ij,ij->i", e2, qv) * inv
        if np.any(ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-6) & (t < 1 - 1e-6)):
            return True
    return False


@pytest.fixture(scope="module")
def cornell_direct():
    """Cornell box with its cosine point proxy (the model these tests check; the area light's own tests are
    tests/test_area_light.py), direct light only, 128x128: (scene, frame, G-buffer textures, direct target)."""
    scene = cornell("point")
    with Renderer(scene, RenderSettings.create(width=SIZE, height=SIZE, terms=("direct",))) as r:
        result = r.render()
        g = {name: _read(t) for name, t in r.resource("gbuffer").textures.items()}
        g["g_position"] = r.resource("gbuffer").world_positions()  # camera-relative target + the eye (float64)
        g["depth"] = _read(r.resource("gbuffer").depth)
        direct = _read(next(p for p in r.passes if p.name == "direct").target)
        yield scene, _frame(scene, (SIZE, SIZE)), g, direct, result


# World points known (by the published coordinates) to be visible from the Cornell camera, with the
# analytic normal of the surface there (facing into the room / away from the block).
def _cornell_points() -> dict[str, tuple[tuple[float, float, float], np.ndarray]]:
    red_a, red_c, red_d = np.array([552.8, 0.0, 0.0]), np.array([556.0, 548.8, 559.2]), np.array([556.0, 548.8, 0.0])
    red_n = _unit(np.cross(red_c - red_a, red_d - red_a))
    red_n = red_n if red_n[0] < 0 else -red_n  # into the room (-x)
    tall_a, tall_b = np.array([265.0, 0.0, 296.0]), np.array([423.0, 0.0, 247.0])
    tall_n = _unit(np.cross(tall_b - tall_a, [0.0, 1.0, 0.0]))
    tall_n = tall_n if tall_n[2] < 0 else -tall_n  # the face toward the camera (-z)
    return {
        "floor": ((400.0, 0.0, 150.0), np.array([0.0, 1.0, 0.0])),
        "ceiling": ((278.0, 548.8, 420.0), np.array([0.0, -1.0, 0.0])),
        "back": ((150.0, 400.0, 559.2), np.array([0.0, 0.0, -1.0])),
        "right_green": ((0.0, 400.0, 300.0), np.array([1.0, 0.0, 0.0])),
        # centroid of the red wall's second triangle (a, c, d): the quad is not planar
        "left_red": (tuple((red_a + red_c + red_d) / 3), red_n),
        "short_block_top": ((185.0, 165.0, 170.0), np.array([0.0, 1.0, 0.0])),
        "tall_block_front": (tuple((tall_a + tall_b) / 2 + [0.0, 165.0, 0.0]), tall_n),
    }


@pytest.mark.parametrize("name", list(_cornell_points()))
def test_gbuffer_normals_match_analytic(cornell_direct, name: str) -> None:
    _, frame, g, _, _ = cornell_direct
    p, n = _cornell_points()[name]
    x, y = _pixel(frame, p)
    pos = g["g_position"][y, x]
    assert pos[3] == 1.0, f"{name}: no geometry at pixel {x},{y}"
    # The pixel must really show that surface: its world position lies on the surface's plane (0.5 mm).
    assert abs(float(np.dot(pos[:3] - np.asarray(p), n))) < 0.5, (name, pos)
    # Geometric normal: from screen derivatives in float32, stored as float16 (~1e-3): 3e-3 per component.
    np.testing.assert_allclose(g["g_geometric"][y, x, :3], n, atol=3e-3, err_msg=name)
    # Shading normal: the flat vertex normal (no normal maps), float16 storage.
    np.testing.assert_allclose(g["g_normal"][y, x, :3], n, atol=3e-3, err_msg=name)


def _ray_plane_check(scene: Scene, frame: Frame, g: dict, x: int, y: int, point, normal) -> None:
    eye, d = _pixel_ray(frame, x, y)
    point, normal = np.asarray(point, np.float64), np.asarray(normal, np.float64)
    t = float((point - eye) @ normal) / float(d @ normal)  # the ray through the pixel centre meets the plane
    hit = eye + t * d
    # Position is interpolated in float32 at the same pixel centre: agree to 0.05 mm (hits are ~1.1-1.4 m away).
    np.testing.assert_allclose(g["g_position"][y, x, :3], hit, atol=0.05)
    # Depth buffer: invert the projection to the eye-space depth; 0.5 mm (24-bit depth at ~1.4 m, near 10 mm).
    cam = scene.camera
    z_ndc = g["depth"][y, x, 0] * 2 - 1
    z_eye = 2 * cam.far * cam.near / (cam.far + cam.near - z_ndc * (cam.far - cam.near))
    forward = _unit(np.asarray(cam.target) - np.asarray(cam.eye))
    assert z_eye == pytest.approx(float((hit - eye) @ forward), abs=0.5)


def test_centre_pixel_hits_tall_block(cornell_direct) -> None:
    """The centre pixel (64, 64) sees the tall block's front face (the plane through (265,0,296), (423,0,247))."""
    scene, frame, g, _, _ = cornell_direct
    _, n = _cornell_points()["tall_block_front"]
    _ray_plane_check(scene, frame, g, SIZE // 2, SIZE // 2, (265.0, 0.0, 296.0), n)


def test_pixel_above_block_hits_back_wall(cornell_direct) -> None:
    """The pixel showing (278, 450, 559.2) is on the back wall z = 559.2 (above the tall block)."""
    scene, frame, g, _, _ = cornell_direct
    x, y = _pixel(frame, (278.0, 450.0, 559.2))
    _ray_plane_check(scene, frame, g, x, y, (0.0, 0.0, 559.2), (0.0, 0.0, -1.0))


def test_cornell_irradiance_matches_point_light_model(cornell_direct) -> None:
    """Floor near the lamp: radiance = albedo/pi * L*A*cos(theta)*cos(theta')/r^2 (cosine point light)."""
    scene, frame, g, direct, _ = cornell_direct
    light = scene.point_lights[0]
    lp = np.asarray(light.position)
    checked = 0
    for p in ((360.0, 0.0, 230.0), (400.0, 0.0, 150.0), (450.0, 0.0, 100.0)):
        assert not _segment_hits(scene, p, lp, ("short_block", "tall_block")), p
        x, y = _pixel(frame, p)
        pos = g["g_position"][y, x, :3]  # the analytic value at the pixel's own surface point
        assert abs(pos[1]) < 1e-3
        to_light = lp - pos
        r2 = float(to_light @ to_light)
        wi = to_light / math.sqrt(r2)
        cos_light = float(-wi @ np.asarray(light.axis))  # emission angle at the light (axis -y)
        cos_surf = float(wi[1])  # incidence angle at the floor (normal +y)
        E = np.asarray(CORNELL_LIGHT_RADIANCE) * CORNELL_LIGHT_AREA * cos_light * cos_surf / r2
        expected = np.asarray(scene.materials[0].base_color) / math.pi * E
        # 0.5 %: the albedo passes through the RGBA8 G-buffer (1/255 steps: up to 0.23 % here); the measured
        # ratios are 1.0007 / 0.9997 / 0.9977 (R, G, B). Shadow-map PCF must be exactly 1 on these unoccluded points.
        np.testing.assert_allclose(direct[y, x, :3] / expected, 1.0, rtol=5e-3, err_msg=str(p))
        checked += 1
    assert checked == 3


def test_block_shadow(cornell_direct) -> None:
    scene, frame, g, direct, _ = cornell_direct
    lp = scene.point_lights[0].position
    shadowed, lit = (69.0, 0.0, 116.0), (360.0, 0.0, 230.0)
    # Preconditions from the geometry: the short block blocks the first point's light, not the second's.
    assert _segment_hits(scene, shadowed, lp, ("short_block",))
    assert not _segment_hits(scene, lit, lp, ("short_block", "tall_block"))
    (xd, yd), (xl, yl) = _pixel(frame, shadowed), _pixel(frame, lit)
    assert g["g_position"][yd, xd, 3] == 1.0 and abs(g["g_position"][yd, xd, 1]) < 1e-3  # the floor is seen
    dark = direct[yd, xd, :3].sum()
    bright = direct[yl, xl, :3].sum()
    assert bright > 0.05
    # Hard point-light shadow, point ~30 mm inside it (PCF spreads ~2 texels = ~5 mm): essentially black.
    assert dark < 1e-3 * bright, (dark, bright)


def test_cornell_report(cornell_direct) -> None:
    *_, result = cornell_direct
    assert list(result.passes) == ["motion", "shadow", "gbuffer", "direct", "composite"]
    assert result.skipped == ["cascades"] and result.frame_ms > 0  # no sun: no cascades to draw
    assert result.memory_bytes["gbuffer"] > 0 and result.memory_bytes["shadow"] > 0
    check_finite(result.hdr, "cornell")
    assert result.hdr.shape == (SIZE, SIZE, 3)


def _quad(x0: float, x1: float, y0: float, y1: float, z: float, material: int, name: str) -> MeshPart:
    """A quad facing +z with UV (0,0) at (x0, y0) and (1,1) at (x1, y1)."""
    pos = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], np.float32)
    return MeshPart(positions=pos, normals=np.tile(np.float32([0, 0, 1]), (4, 1)),
                    uvs=np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32),
                    indices=np.array([[0, 1, 2], [0, 2, 3]], np.uint32), material=material, name=name)


def test_alpha_masked_texels_are_discarded() -> None:
    rgba = np.full((8, 8, 4), 255, np.uint8)
    rgba[:, :4, 3] = 0  # the left half (u < 0.5) is a hole
    wall_colour, quad_colour = (0.8, 0.1, 0.1), (0.1, 0.7, 0.2)
    scene = Scene(
        name="alpha_test",
        materials=[Material("wall", wall_colour, roughness=1.0),
                   Material("cutout", quad_colour, base_color_texture=Texture(pixels=rgba), roughness=1.0)],
        parts=[_quad(-4, 4, -4, 4, -1.0, 0, "wall"), _quad(-1, 1, -1, 1, 0.0, 1, "cutout")],
        camera=Camera(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0), fov_y_deg=60.0, near=0.1, far=20.0),
        sun=SunLight((0.0, 0.0, 1.0), intensity=1.0),
    )
    with Renderer(scene, RenderSettings.create(width=64, height=64, view="albedo")) as r:
        hdr = r.render().hdr
        pos = r.resource("gbuffer").world_positions()
    frame = _frame(scene, (64, 64))
    for u, z_expected, colour in ((0.2, -1.0, wall_colour), (0.8, 0.0, quad_colour)):
        p = (-1 + 2 * u, 0.1, 0.0)
        x, y = _pixel(frame, p)
        assert pos[y, x, 2] == pytest.approx(z_expected, abs=1e-4), u  # which surface the pixel shows
        # Albedo view: plain base colour through RGBA8 (1/255) -> 0.005.
        np.testing.assert_allclose(hdr[63 - y, x], colour, atol=5e-3, err_msg=f"u={u}")
    # And the cut-out casts no shadow: the sun is behind the camera, the wall behind the hole is lit.
    with Renderer(scene, RenderSettings.create(width=64, height=64, view="direct")) as r:
        lit = r.render().hdr
    x, y = _pixel(frame, (-0.6, 0.1, 0.0))
    x2, y2 = _pixel(frame, (-3.0, 0.1, -1.0))  # wall far from the quad
    np.testing.assert_allclose(lit[63 - y, x], lit[63 - y2, x2], rtol=1e-3)


def test_atrium_renders_with_shadows() -> None:
    scene = atrium()
    w, h = 128, 72
    with Renderer(scene, RenderSettings.create(width=w, height=h, terms=("direct",), shadow_size=1024)) as r:
        result = r.render()
        g = {"g_position": r.resource("gbuffer").world_positions(),
             "g_geometric": _read(r.resource("gbuffer").textures["g_geometric"])}
        direct = _read(next(p for p in r.passes if p.name == "direct").target)
    hdr = result.hdr
    assert np.isfinite(hdr).all()
    assert hdr.mean() > 0.05 and (hdr.max(axis=2) > 0.1).mean() > 0.2  # not black
    floor = (g["g_position"][..., 3] == 1.0) & (np.abs(g["g_position"][..., 1]) < 1e-3) & \
        (g["g_geometric"][..., 1] > 0.99)
    assert floor.sum() > 0.05 * w * h
    lum = direct[..., :3].mean(axis=2)[floor]
    # Sun irradiance 5 on a 0.52-albedo floor: ~0.7 lit at these angles; shadowed floor gets no direct.
    lit, dark = (lum > 0.2).mean(), (lum < 0.01).mean()
    assert lit > 0.05 and dark > 0.05, (lit, dark)


def test_check_finite_raises() -> None:
    img = np.zeros((4, 4, 3), np.float32)
    check_finite(img, "ok")
    img[2, 1, 0] = np.nan
    with pytest.raises(NumericalError, match="x=1, y=2"):
        check_finite(img, "bad")
    img[2, 1, 0] = np.inf
    with pytest.raises(NumericalError):
        check_finite(img, "bad")


def test_nan_in_scene_is_caught_by_renderer() -> None:
    """A NaN emission reaches the image through the real passes and stops the frame."""
    scene = plane()
    scene.materials[0].emission = (float("nan"), 0.0, 0.0)
    with Renderer(scene, RenderSettings.create(width=32, height=32)) as r, pytest.raises(NumericalError, match="plane"):
        r.render()
