"""TOML scene files and camera-path JSON: schema checks, transforms, @assets paths, the shipped Sponza scene."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from vbct.errors import SceneError
from vbct.paths import scene_dir
from vbct.scene.camera_path import load_camera_path, save_camera_path
from vbct.scene.model import Camera, CameraKey, CameraPath, Scene
from vbct.scene.scenefile import load_scene_file

CORNELL_TOML = """
name = "cornell_test"
[camera]
eye = [278.0, 273.0, -800.0]
target = [278.0, 273.0, 0.0]
fov = 39.3
near = 1.0
far = 3000.0
[[point_lights]]
position = [278.0, 548.0, 279.5]
intensity = 100.0
profile = "cosine"
[[meshes]]
path = "@assets/cornell/cornell_box.obj"
"""


# A generated asset root with the two paths the TOML snippets name, so the schema tests need no shared assets:
# a unit-ish box of 12 triangles in two materials, and a tetrahedron standing in for the teapot (x min -3).
_BOX_OBJ = """mtllib box.mtl
v 0 0 0\nv 556 0 0\nv 556 548.8 0\nv 0 548.8 0\nv 0 0 559.2\nv 556 0 559.2\nv 556 548.8 559.2\nv 0 548.8 559.2
usemtl white
f 1 2 3\nf 1 3 4\nf 5 7 6\nf 5 8 7\nf 1 5 6\nf 1 6 2\nf 4 3 7\nf 4 7 8
usemtl red
f 1 4 8\nf 1 8 5\nf 2 6 7\nf 2 7 3
"""
_BOX_MTL = "newmtl white\nKd 0.7 0.7 0.7\nnewmtl red\nKd 0.6 0.05 0.05\n"
_TETRA_OBJ = "v -3 0 0\nv 3 0 0\nv 0 3 0\nv 0 0 3\nf 1 2 3\nf 1 4 2\nf 2 4 3\nf 3 4 1\n"


@pytest.fixture(scope="module")
def schema_assets(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("assets")
    (root / "cornell").mkdir()
    (root / "objects").mkdir()
    (root / "cornell" / "cornell_box.obj").write_text(_BOX_OBJ)
    (root / "cornell" / "box.mtl").write_text(_BOX_MTL)
    (root / "objects" / "teapot.obj").write_text(_TETRA_OBJ)
    return root


def _toml(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# ----------------------------------------------------------------------------------------------- camera paths

def test_camera_path_round_trip_and_interpolation(tmp_path: Path) -> None:
    path = CameraPath([CameraKey(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), 60.0),
                       CameraKey(2.0, (10.0, 2.0, 0.0), (10.0, 2.0, -1.0), 40.0),
                       CameraKey(4.0, (10.0, 2.0, 8.0), (0.0, 0.0, 0.0), 40.0)], loop=True)
    f = tmp_path / "p.json"
    save_camera_path(f, path)
    back = load_camera_path(f)
    assert back == path  # dataclass equality: every key, every value, loop flag
    base = Camera((0, 0, 0), (0, 0, -1), up=(0.0, 1.0, 0.0), near=0.5, far=99.0)
    mid = back.at(1.0, base)  # halfway between keys 0 and 1: exact linear midpoint
    assert mid.eye == pytest.approx((5.0, 1.0, 0.0))
    assert mid.target == pytest.approx((5.0, 1.0, -1.0))
    assert mid.fov_y_deg == pytest.approx(50.0)
    assert (mid.near, mid.far, mid.up) == (0.5, 99.0, (0.0, 1.0, 0.0))  # from the base camera
    assert back.at(3.0, base).eye == pytest.approx((10.0, 2.0, 4.0))
    assert back.at(5.0, base).eye == pytest.approx((5.0, 1.0, 0.0))  # loop: period 4 s
    assert back.duration == 4.0


def test_camera_path_errors(tmp_path: Path) -> None:
    def bad(doc: object, pattern: str) -> None:
        f = tmp_path / "bad.json"
        f.write_text(doc if isinstance(doc, str) else json.dumps(doc))
        with pytest.raises(SceneError, match=pattern):
            load_camera_path(f)

    key = {"t": 0.0, "eye": [0, 0, 0], "target": [0, 0, -1], "fov": 60}
    bad({"keys": []}, r"bad\.json.*non-empty")
    bad({"keys": [key, {**key, "t": -1.0}]}, r"bad\.json: keys\[1\]\.t.*sort")
    bad({"keys": [key, {"t": 1.0, "eye": [0, 0, 0], "target": [0, 0, -1]}]}, r"keys\[1\]: missing fov")
    bad({"keys": [{**key, "eye": [0, 0]}]}, r"keys\[0\]\.eye.*3 numbers")
    bad({"keys": [{**key, "fov": 200}]}, r"keys\[0\]\.fov")
    bad({"keys": [{**key, "zoom": 2}]}, r"keys\[0\]: unknown key\(s\) zoom")
    bad({"keys": [key], "speed": 1}, r"unknown key\(s\) speed; allowed: loop, keys")
    bad("{not json", r"bad\.json: not valid JSON \(line 1")
    bad({"keys": [{**key, "eye": [0, 1e39, 0]}]}, r"keys\[0\]\.eye: 1e\+39 overflows 32-bit floats")
    bad('{"keys": [{"t": NaN, "eye": [0, 0, 0], "target": [0, 0, -1], "fov": 60}]}', r"keys\[0\]\.t: expected a finite")
    with pytest.raises(SceneError, match=r"gone\.json.*not found"):
        load_camera_path(tmp_path / "gone.json")


def test_shipped_sponza_path_is_valid() -> None:
    path = load_camera_path(scene_dir() / "sponza_path.json")
    assert 5 <= len(path.keys) <= 8 and path.duration == pytest.approx(10.0)
    for k in path.keys:  # ground floor, inside the court (free strip z in [-189, 92], see sponza.toml)
        assert -1200 < k.eye[0] < 1000 and 100 < k.eye[1] < 300 and -189 < k.eye[2] < 92


# ----------------------------------------------------------------------------------------------- TOML

def test_scene_with_assets(assets_root: Path, tmp_path: Path) -> None:
    scene = load_scene_file(_toml(tmp_path, CORNELL_TOML), assets_root)
    assert isinstance(scene, Scene) and scene.name == "cornell_test"
    assert scene.triangle_count == 32 and len(scene.materials) == 4
    assert scene.camera.fov_y_deg == 39.3 and scene.camera.far == 3000.0
    assert scene.sun is None and len(scene.point_lights) == 1
    assert scene.point_lights[0].profile == "cosine" and scene.point_lights[0].axis == (0.0, -1.0, 0.0)
    assert scene.source == tmp_path / "s.toml"
    lo, hi = scene.bounds()
    np.testing.assert_allclose(lo, (0.0, 0.0, 0.0), atol=1e-3)
    np.testing.assert_allclose(hi, (556.0, 548.8, 559.2), atol=1e-3)


def test_generated_assets_scene(schema_assets: Path, tmp_path: Path) -> None:
    scene = load_scene_file(_toml(tmp_path, CORNELL_TOML), schema_assets)
    by_name = {m.name: m for m in scene.materials}
    assert scene.triangle_count == 12 and sorted(by_name) == ["red", "white"]
    assert by_name["red"].base_color == (0.6, 0.05, 0.05)
    lo, hi = scene.bounds()
    np.testing.assert_allclose(hi - lo, (556.0, 548.8, 559.2), atol=1e-3)


def test_static_transform(schema_assets: Path, tmp_path: Path) -> None:
    text = CORNELL_TOML.replace('path = "@assets/cornell/cornell_box.obj"',
                                'path = "@assets/cornell/cornell_box.obj"\nscale = 0.001\n'
                                'rotate_deg = [0.0, 0.0, 90.0]\ntranslate = [1.0, 2.0, 3.0]')
    scene = load_scene_file(_toml(tmp_path, text), schema_assets)
    ref = load_scene_file(_toml(tmp_path, CORNELL_TOML, "ref.toml"), schema_assets)
    for p, q in zip(scene.parts, ref.parts, strict=True):
        # mm -> m, then 90 deg about Z: (x, y, z) -> (-y, x, z), then the translation.
        expect = np.column_stack([-q.positions[:, 1], q.positions[:, 0], q.positions[:, 2]]) * 0.001 + (1, 2, 3)
        np.testing.assert_allclose(p.world_positions(), expect, atol=1e-5)
        rotated_n = np.column_stack([-q.normals[:, 1], q.normals[:, 0], q.normals[:, 2]])
        np.testing.assert_allclose(p.normals, rotated_n, atol=1e-5)  # rotated, still unit (uniform scale)


@pytest.mark.parametrize("real", [False, True], ids=["generated", "shared_assets"])
def test_material_override_and_dynamic(real: bool, schema_assets: Path, tmp_path: Path,
                                       request: pytest.FixtureRequest) -> None:
    root = request.getfixturevalue("assets_root") if real else schema_assets
    base_tris, base_mats, pot_tris = (32, 4, 6320) if real else (12, 2, 4)
    text = CORNELL_TOML + """
[[dynamic_objects]]
name = "pot"
path = "@assets/objects/teapot.obj"
scale = 10.0
material = { base_color = [0.9, 0.1, 0.1], roughness = 0.3, specular = 0.5 }
loop = false
[[dynamic_objects.keys]]
t = 0.0
translate = [100.0, 0.0, 100.0]
[[dynamic_objects.keys]]
t = 2.0
translate = [300.0, 0.0, 100.0]
rotate_deg = [0.0, 90.0, 0.0]
scale = 2.0
"""
    scene = load_scene_file(_toml(tmp_path, text), root)
    (obj,) = scene.dynamic_objects
    assert obj.name == "pot" and not obj.animation.loop and len(obj.animation.keyframes) == 2
    mat = scene.materials[obj.parts[0].material]
    assert (mat.name, mat.base_color, mat.roughness, mat.specular) == ("pot", (0.9, 0.1, 0.1), 0.3, 0.5)
    assert obj.parts[0].material == base_mats  # after the box's materials
    k = obj.animation.sample(1.0)
    assert k.translation == pytest.approx((200.0, 0.0, 100.0)) and k.scale == pytest.approx(1.5)
    lo, _ = obj.parts[0].bounds()
    assert lo[0] == pytest.approx(-30.0, abs=1e-3)  # teapot x min -3 units, x10 object-space scale
    assert scene.triangle_count == base_tris + pot_tris


@pytest.mark.parametrize(("snippet", "pattern"), [
    ('[sun]\ndirection = [0, 1, 0]\ncolour = [1, 1, 1]\n',
     r"s\.toml: unknown key 'sun\.colour'; allowed in \[sun\]: direction, color, intensity"),
    ('fog = 1\n', r"unknown key 'fog'; allowed in the top level: name,"),
    ('[[point_lights]]\nposition = [0, 0, 0]\nradius = 2\n', r"unknown key 'point_lights\[1\]\.radius'"),
    ('[[point_lights]]\nposition = [0, 0]\n', r"'point_lights\[1\]\.position': expected a list of 3 numbers"),
    ('[[point_lights]]\nposition = [0, 0, 0]\nprofile = "laser"\n', r"'point_lights\[1\]\.profile'.*spot"),
    ('[sun]\ndirection = [0, 0, 0]\n', r"'sun\.direction': a direction must not be the zero vector"),
    ('[sun]\ndirection = [0, 1, 0]\nintensity = "high"\n', r"'sun\.intensity': expected a number"),
    ('ambient = "dark"\n', r"'ambient': expected a list of 3 numbers"),
    ('[[dynamic_objects]]\npath = "@assets/objects/teapot.obj"\n[[dynamic_objects.keys]]\nt = 0\nrotate = 1\n',
     r"unknown key 'dynamic_objects\[0\]\.keys\[0\]\.rotate'; allowed in \[dynamic_objects\[0\]\.keys\[0\]\]"),
    ('[[dynamic_objects]]\npath = "@assets/objects/teapot.obj"\n',
     r"'dynamic_objects\[0\]\.keys' needs at least one"),
    ('[[meshes]]\npath = "@assets/cornell/cornell_box.obj"\nmaterial = { colour = [1, 0, 0] }\n',
     r"unknown key 'meshes\[1\]\.material\.colour'"),
    # Finite in float64, infinite on the GPU: an error, not infinite bounds and a NaN lattice.
    ('[[point_lights]]\nposition = [0, 1e39, 0]\n', r"'point_lights\[1\]\.position'.*overflows 32-bit floats"),
    ('[sun]\ndirection = [0, 1, 0]\nintensity = 1e39\n', r"'sun\.intensity': 1e\+39 overflows 32-bit floats"),
    ('[[meshes]]\npath = "@assets/cornell/cornell_box.obj"\nscale = 1e37\n',
     r"'meshes\[1\]\.scale' on cornell_box\.obj: transformed vertex coordinate .* overflows"),
    ("".join(f"[[point_lights]]\nposition = [0, {i}, 0]\n" for i in range(4)),
     r"'point_lights': 5 point lights; at most 4 are supported"),
])
def test_schema_errors(schema_assets: Path, tmp_path: Path, snippet: str, pattern: str) -> None:
    # Top-level keys must precede the tables in TOML, so insert the snippet where it parses as intended.
    text = snippet + CORNELL_TOML if not snippet.startswith("[") else CORNELL_TOML + snippet
    with pytest.raises(SceneError, match=pattern):
        load_scene_file(_toml(tmp_path, text), schema_assets)


def test_scene_file_errors(schema_assets: Path, tmp_path: Path) -> None:
    assets_root = schema_assets
    with pytest.raises(SceneError, match=r"needs the external asset root.*--assets.*VBCT_ASSETS"):
        load_scene_file(_toml(tmp_path, CORNELL_TOML), None)
    with pytest.raises(SceneError, match=r"s\.toml: not valid TOML"):
        load_scene_file(_toml(tmp_path, "[camera\n"), assets_root)
    with pytest.raises(SceneError, match=r"missing required table \[camera\]"):
        load_scene_file(_toml(tmp_path, '[[meshes]]\npath = "x.obj"\n'), assets_root)
    with pytest.raises(SceneError, match=r"nope\.toml: scene file not found"):
        load_scene_file(tmp_path / "nope.toml", assets_root)
    missing = CORNELL_TOML.replace("@assets/cornell/cornell_box.obj", "meshes/absent.obj")
    pattern = r"absent\.obj: mesh file not found.*referenced by .*s\.toml: 'meshes\[0\]\.path'"
    with pytest.raises(SceneError, match=pattern):
        load_scene_file(_toml(tmp_path, missing), assets_root)
    far = CORNELL_TOML.replace("far = 3000.0", "far = 0.5")
    with pytest.raises(SceneError, match=r"'camera\.far': far \(0\.5\) must be greater than near"):
        load_scene_file(_toml(tmp_path, far), assets_root)


def test_relative_mesh_and_camera_path(tmp_path: Path) -> None:
    """Paths relative to the scene file; no asset root needed."""
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    save_camera_path(tmp_path / "sub" / "p.json", CameraPath([CameraKey(0.0, (0, 0, 5), (0, 0, 0), 45.0)]))
    text = ('camera_path = "sub/p.json"\n[camera]\neye = [0, 0, 5]\ntarget = [0, 0, 0]\n'
            '[sun]\ndirection = [0, 2, 0]\n[[meshes]]\npath = "sub/tri.obj"\n')
    scene = load_scene_file(_toml(tmp_path, text), None)
    assert scene.triangle_count == 1 and scene.name == "s"
    assert scene.camera_path is not None and scene.camera_path.keys[0].fov_y_deg == 45.0
    assert scene.sun is not None and scene.sun.direction == (0.0, 1.0, 0.0)  # normalised


# ----------------------------------------------------------------------------------------------- Sponza

@pytest.fixture(scope="module")
def sponza_scene(assets_root: Path) -> Scene:
    if not (assets_root / "sponza" / "sponza.obj").is_file():
        pytest.skip("sponza/sponza.obj missing from the asset root")
    return load_scene_file(scene_dir() / "sponza.toml", assets_root)


def test_sponza_scene(sponza_scene: Scene) -> None:
    s = sponza_scene
    assert s.name == "sponza"
    assert s.triangle_count == 262_267 + 16_301 + 6_320 + 3_851  # Sponza + bunny + teapot + small bunny
    assert len(s.materials) == 25 + 3 and len(s.dynamic_objects) == 3
    assert s.sun is not None and math.isclose(math.hypot(*s.sun.direction), 1.0, rel_tol=1e-12)
    assert s.sun.direction[1] > 0.9  # steep: through the roof opening
    assert s.camera_path is not None and s.camera_path.duration == pytest.approx(10.0)
    assert s.camera.near == 1.0 and s.camera.far == 5000.0
    for obj in s.dynamic_objects:
        mat = s.materials[obj.parts[0].material]
        assert mat.base_color_texture is None  # plain coloured
        for t in np.linspace(0.0, 12.0, 49):  # over more than one loop
            m = obj.animation.matrix(float(t))
            w = obj.parts[0].world_positions() @ m[:3, :3].T + m[:3, 3]
            lo, hi = w.min(axis=0), w.max(axis=0)
            # On the floor (y = -2.5; 1 unit of slack), inside the court's free strip z in [-189, 92].
            assert lo[1] > -3.5 and lo[2] > -189 and hi[2] < 92 and -1000 < lo[0] and hi[0] < 1000, (obj.name, t)
