"""Built-in scenes: geometry is well formed (unit normals, winding agrees with normals) and the Cornell
box matches the published data."""

from __future__ import annotations

import numpy as np
import pytest

from vbct.errors import SceneError
from vbct.scene.builtin import (
    BUILTIN_SCENES,
    CORNELL_LIGHT_RADIANCE,
    builtin_scene,
    cornell,
)
from vbct.scene.emitters import light_materials, voxel_emitters
from vbct.scene.model import MeshPart, Scene


def _all_parts(scene: Scene) -> list[MeshPart]:
    return scene.parts + [p for d in scene.dynamic_objects for p in d.parts]


@pytest.fixture(scope="module", params=sorted(BUILTIN_SCENES))
def scene(request: pytest.FixtureRequest) -> Scene:
    return builtin_scene(request.param)


def test_arrays_shaped_as_model_says(scene: Scene) -> None:
    assert scene.parts and scene.triangle_count > 0
    for p in _all_parts(scene):
        V = p.positions.shape[0]
        assert p.positions.dtype == np.float32 and p.positions.shape == (V, 3)
        assert p.normals.dtype == np.float32 and p.normals.shape == (V, 3)
        assert p.uvs.dtype == np.float32 and p.uvs.shape == (V, 2)
        assert p.indices.dtype == np.uint32 and p.indices.ndim == 2 and p.indices.shape[1] == 3
        assert int(p.indices.max()) < V
        assert 0 <= p.material < len(scene.materials)
        assert np.isfinite(p.positions).all() and np.isfinite(p.uvs).all()


def test_normals_unit_and_finite(scene: Scene) -> None:
    for p in _all_parts(scene):
        assert np.isfinite(p.normals).all(), p.name
        # float32 normalisation: 1e-5 is a few ulps above what float32 rounding can produce
        np.testing.assert_allclose(np.linalg.norm(p.normals, axis=1), 1.0, atol=1e-5, err_msg=p.name)


def test_winding_agrees_with_normals(scene: Scene) -> None:
    for p in _all_parts(scene):
        P = p.positions[p.indices].astype(np.float64)
        face = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
        area2 = np.linalg.norm(face, axis=1)
        assert (area2 > 0).all(), f"{p.name}: degenerate triangle"
        # every vertex normal of every triangle lies on the CCW side (smooth normals deviate by < 90 degrees)
        dots = np.einsum("tc,tvc->tv", face / area2[:, None], p.normals[p.indices].astype(np.float64))
        assert (dots > 0).all(), f"{p.name}: {(dots <= 0).any(axis=1).sum()} triangles wound against their normals"


def test_cornell_bounds_are_the_published_ones() -> None:
    lo, hi = builtin_scene("cornell").bounds()
    # published extents (mm); 1e-3 allows for float32 storage of 548.8 / 559.2
    np.testing.assert_allclose(lo, [0.0, 0.0, 0.0], atol=1e-3)
    np.testing.assert_allclose(hi, [556.0, 548.8, 559.2], atol=1e-3)


def test_cornell_parts_and_facing() -> None:
    s = builtin_scene("cornell")
    parts = {p.name: p for p in s.parts}
    assert set(parts) == {"floor", "ceiling", "back", "left_red", "right_green", "short_block", "tall_block", "light"}
    # walls face into the box (the left wall is slightly tilted in the data, hence the loose tolerances)
    expected = {"floor": (0, 1, 0), "ceiling": (0, -1, 0), "back": (0, 0, -1), "right_green": (1, 0, 0),
                "left_red": (-1, 0, 0), "light": (0, -1, 0)}
    for name, n in expected.items():
        assert (parts[name].normals @ np.array(n, np.float32) > 0.99).all(), name
    assert s.materials[parts["left_red"].material].base_color == (0.63, 0.065, 0.05)
    assert s.materials[parts["right_green"].material].base_color == (0.14, 0.45, 0.091)
    # blocks face outward: every face normal points away from the block centre
    for name in ("short_block", "tall_block"):
        p = parts[name]
        c = p.positions.mean(axis=0)
        tri_c = p.positions[p.indices].mean(axis=1)
        assert (np.einsum("tc,tc->t", tri_c - c, p.normals[p.indices[:, 0]]) > 0).all(), name
    # the emissive quad sits 0.1 mm below the ceiling
    np.testing.assert_allclose(parts["light"].positions[:, 1], 548.7, atol=1e-3)
    assert s.materials[parts["light"].material].emission == CORNELL_LIGHT_RADIANCE
    assert s.sun is None and s.ambient == (0.0, 0.0, 0.0)
    # the quad is the light's area_quad: a direct light, never injected (vbct/scene/emitters.py)
    assert light_materials(s) == {parts["light"].material} and voxel_emitters(s) == set()


def test_cornell_point_light_is_the_area_light() -> None:
    s = cornell("point")
    assert len(s.point_lights) == 1
    pl = s.point_lights[0]
    L = np.array(CORNELL_LIGHT_RADIANCE)
    quad = np.array(pl.area_quad)
    # shoelace area of the planar quad in the xz plane: exactly 130 x 105 mm^2
    area = 0.5 * abs(np.dot(quad[:, 0], np.roll(quad[:, 2], -1)) - np.dot(quad[:, 2], np.roll(quad[:, 0], -1)))
    assert area == pytest.approx(13650.0, abs=1e-6)
    # I(theta) = L * A * cos(theta): intensity * colour = L * A per channel
    np.testing.assert_allclose(pl.intensity * np.array(pl.color), L * 13650.0, rtol=1e-9)
    assert pl.profile == "cosine" and pl.axis == (0.0, -1.0, 0.0)
    np.testing.assert_allclose(pl.area_radiance, L)
    # quad wound CCW seen from below: normal points down
    n = np.cross(quad[1] - quad[0], quad[2] - quad[0])
    assert n[1] < 0 and abs(n[0]) < 1e-9 and abs(n[2]) < 1e-9
    assert pl.position[0] == 278.0 and pl.position[2] == 279.5 and 547.0 <= pl.position[1] < 548.7
    area = cornell().point_lights[0]  # the default: the real area light (same quad, radiance, intensity)
    assert area.profile == "area" and area.area_quad == pl.area_quad and area.area_radiance == pl.area_radiance
    assert area.intensity == pl.intensity and area.position == (278.0, 548.7, 279.5)  # the quad's centre
    cam = s.camera
    assert cam.eye == (278.0, 273.0, -800.0) and cam.target == (278.0, 273.0, 0.0)
    assert cam.fov_y_deg == pytest.approx(39.3077)


def test_atrium_contents() -> None:
    s = builtin_scene("atrium")
    assert s.triangle_count <= 30_000
    assert any(m.has_alpha_mask for m in s.materials)
    assert s.sun is not None
    np.testing.assert_allclose(np.linalg.norm(s.sun.direction), 1.0, atol=1e-9)
    assert s.sun.direction[1] > 0.5  # sun high enough to shine into the court
    assert [d.name for d in s.dynamic_objects] == ["mover"]
    anim = s.dynamic_objects[0].animation
    assert anim.loop and 3 <= len(anim.keyframes) <= 4
    # the mover moves, and stays on the court floor (between the arcades, above y=0)
    a, b = anim.matrix(0.0)[:3, 3], anim.matrix(anim.keyframes[-1].time / 2)[:3, 3]
    assert np.linalg.norm(a - b) > 1.0
    lo, hi = s.bounds()
    np.testing.assert_allclose(lo, [-10.4, 0.0, -6.4], atol=1e-4)  # footprint + 0.4 m walls
    assert 8.0 <= hi[1] <= 12.0
    static = builtin_scene("atrium_static")
    assert not static.dynamic_objects
    assert static.triangle_count == s.triangle_count - s.dynamic_objects[0].parts[0].triangle_count
    # the camera is inside the court at eye height
    assert lo[0] < s.camera.eye[0] < hi[0] and abs(s.camera.eye[2]) < 3.0 and s.camera.eye[1] == pytest.approx(1.7)


def test_atrium_alpha_texture_has_holes() -> None:
    s = builtin_scene("atrium")
    m = next(m for m in s.materials if m.has_alpha_mask)
    alpha = m.base_color_texture.load()[..., 3]
    frac = (alpha < 128).mean()
    assert 0.2 < frac < 0.9, frac  # a real lattice: substantial holes and substantial bars
    part = next(p for p in s.parts if s.materials[p.material] is m)
    assert part.uvs.min() >= 0.0 and part.uvs.max() <= 1.0 and np.ptp(part.uvs) > 0.5


def test_tiny_test_scenes() -> None:
    p = builtin_scene("plane")
    lo, hi = p.bounds()
    np.testing.assert_allclose(lo, [-5, 0, -5])
    np.testing.assert_allclose(hi, [5, 0, 5])
    assert p.sun is not None and p.sun.direction == (0.0, 1.0, 0.0)
    assert p.camera.eye == (0.0, 5.0, 5.0)
    b = builtin_scene("closed_box")
    lo, hi = b.bounds()
    np.testing.assert_allclose(hi - lo, [2, 2, 2])
    assert b.sun is None and b.ambient == (0.0, 0.0, 0.0) and len(b.point_lights) == 1
    eye = np.array(b.camera.eye)
    assert (eye > lo).all() and (eye < hi).all()
    assert (np.array(b.point_lights[0].position) > lo).all() and (np.array(b.point_lights[0].position) < hi).all()
    # walls face inward: each normal points toward the box centre
    part = b.parts[0]
    tri_c = part.positions[part.indices].mean(axis=1)
    assert (np.einsum("tc,tc->t", -tri_c, part.normals[part.indices[:, 0]]) > 0).all()


def test_unknown_scene_raises_scene_error() -> None:
    with pytest.raises(SceneError, match="unknown built-in scene 'nope'"):
        builtin_scene("nope")
