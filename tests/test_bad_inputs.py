"""Bad and odd inputs through the real command line (vbct.cli.main), on files generated here.

A bad input gives exit status 2, exactly one stderr line ``vbct: error: ...`` and no output file (nor a
temporary one); a valid but odd input gives a finite image and at most a one-line warning per oddity.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from vbct.cli import main

SIZE = "32x24"
BOX = trimesh.creation.box(extents=(2.0, 1.0, 1.5))
QUAD_OBJ = "v -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nf 1 3 2\nf 1 4 3\n"
SCENE_TOML = """[camera]
eye = [0.0, 2.0, 4.0]
target = [0.0, 0.0, 0.0]
[sun]
direction = [0.3, 1.0, 0.2]
[[meshes]]
path = "box.obj"
"""


def _run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, list[str]]:
    rc = main(list(args))
    return rc, [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]


def _render(capsys: pytest.CaptureFixture[str], tmp_path: Path, scene: Path, *extra: str) -> tuple[int, list[str]]:
    return _run(capsys, "render", "--scene", str(scene), "--size", SIZE, "--structure", "none",
                "--shadow-size", "256", "--out", str(tmp_path / "out" / "image.png"),
                "--hdr", str(tmp_path / "out" / "image.npy"), *extra)


def _assert_rejected(rc: int, lines: list[str], tmp_path: Path, pattern: str) -> None:
    assert rc == 2, lines
    assert len(lines) == 1 and lines[0].startswith("vbct: error: "), lines
    assert pattern in lines[0], lines[0]
    out = tmp_path / "out"
    assert not out.exists() or not any(out.iterdir())  # no image, no HDR, no temporary file


def _assert_finite_image(rc: int, lines: list[str], tmp_path: Path) -> np.ndarray:
    assert rc == 0, lines
    assert (tmp_path / "out" / "image.png").is_file()
    hdr = np.load(tmp_path / "out" / "image.npy")
    assert hdr.shape == (24, 32, 3) and np.isfinite(hdr).all()
    return hdr


def _warnings(lines: list[str]) -> list[str]:
    return [ln for ln in lines if ln.startswith("vbct: warning: ")]


# --------------------------------------------------------------------------- truncated, garbage, empty files
def _obj_bytes() -> bytes:
    return b"mtllib box.mtl\nusemtl grey\n" + BOX.export(file_type="obj").encode()


def _files(fmt: str) -> bytes:
    """A valid file of the format, as bytes."""
    if fmt == "obj":
        return _obj_bytes()
    if fmt == "ply":
        return BOX.export(file_type="ply")  # binary little-endian
    if fmt == "glb":
        return BOX.export(file_type="glb")
    if fmt == "gltf":
        files = trimesh.Scene(BOX).export(file_type="gltf", embed_buffers=True)
        return files["model.gltf"]
    raise AssertionError(fmt)


def _truncate(data: bytes, fmt: str) -> bytes:
    if fmt == "obj":  # cut inside the last vertex line
        cut = data.index(b"\nv ", data.index(b"\nv ") + 1) + 5
        return data[:cut]
    return data[: len(data) * 2 // 3]


def _garbage(n: int = 600) -> bytes:
    return np.random.default_rng(3).integers(0, 256, n, dtype=np.uint8).tobytes()


@pytest.mark.parametrize("fmt", ["obj", "ply", "gltf", "glb"])
@pytest.mark.parametrize("damage", ["truncated", "garbage", "empty"])
def test_damaged_mesh_files(fmt: str, damage: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "box.mtl").write_text("newmtl grey\nKd 0.5 0.5 0.5\n")
    data = {"truncated": lambda: _truncate(_files(fmt), fmt), "garbage": _garbage, "empty": lambda: b""}[damage]()
    path = tmp_path / f"box.{fmt}"
    path.write_bytes(data)
    rc, lines = _render(capsys, tmp_path, path)
    _assert_rejected(rc, lines, tmp_path, f"box.{fmt}")


@pytest.mark.parametrize(("mtl", "pattern"), [
    ("newmtl grey\nKd 0.5 0.", "'kd 0.5 0.' needs 3 numbers"),  # truncated
    (None, "not a text MTL file"),  # garbage
    ("", "defines no material"),  # empty
])
def test_damaged_mtl(mtl: str | None, pattern: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "box.mtl").write_bytes(_garbage() if mtl is None else mtl.encode())
    (tmp_path / "box.obj").write_bytes(_obj_bytes())
    rc, lines = _render(capsys, tmp_path, tmp_path / "box.obj")
    _assert_rejected(rc, lines, tmp_path, pattern)


@pytest.mark.parametrize(("text", "pattern"), [
    (SCENE_TOML[:40], "not valid TOML"),  # truncated inside an array
    (None, "s.toml"),  # garbage
    ("", "missing required table [camera]"),  # empty
])
def test_damaged_toml(text: str | None, pattern: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "box.obj").write_text(QUAD_OBJ)
    (tmp_path / "s.toml").write_bytes(_garbage() if text is None else text.encode())
    rc, lines = _render(capsys, tmp_path, tmp_path / "s.toml")
    _assert_rejected(rc, lines, tmp_path, pattern)


@pytest.mark.parametrize(("doc", "pattern"), [
    ('{"keys": [{"t": 0, "eye": [0, 1, 4], "tar', "p.json: not valid JSON"),  # truncated
    (None, "p.json"),  # garbage
    ("", "p.json: not valid JSON"),  # empty
])
def test_damaged_camera_path(doc: str | None, pattern: str, tmp_path: Path,
                             capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "box.obj").write_text(QUAD_OBJ)
    (tmp_path / "p.json").write_bytes(_garbage() if doc is None else doc.encode())
    (tmp_path / "s.toml").write_text('camera_path = "p.json"\n' + SCENE_TOML)
    rc, lines = _render(capsys, tmp_path, tmp_path / "s.toml")
    _assert_rejected(rc, lines, tmp_path, pattern)


# ----------------------------------------------------------------------------------------- bad values
def test_overflowing_obj_coordinate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "big.obj").write_text(QUAD_OBJ.replace("v 1 0 1", "v 1e39 0 1"))
    rc, lines = _render(capsys, tmp_path, tmp_path / "big.obj")
    _assert_rejected(rc, lines, tmp_path, "1e+39 overflows 32-bit floats")


def test_overflowing_toml_value(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "box.obj").write_text(QUAD_OBJ)
    (tmp_path / "s.toml").write_text(SCENE_TOML.replace("eye = [0.0, 2.0, 4.0]", "eye = [0.0, 2.0, 1e39]"))
    rc, lines = _render(capsys, tmp_path, tmp_path / "s.toml")
    _assert_rejected(rc, lines, tmp_path, "'camera.eye'")


def test_zero_extent_scene(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "point.obj").write_text("v 2 2 2\nv 2 2 2\nv 2 2 2\nv 2 2 2\nf 1 2 3\nf 1 3 4\n")
    rc, lines = _render(capsys, tmp_path, tmp_path / "point.obj")
    _assert_rejected(rc, lines, tmp_path, "every triangle has zero area (extent 0)")


def test_too_many_point_lights(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "box.obj").write_text(QUAD_OBJ)
    lights = "".join(f"[[point_lights]]\nposition = [0.0, {1 + i}.0, 0.0]\n" for i in range(5))
    (tmp_path / "s.toml").write_text(SCENE_TOML + lights)
    rc, lines = _render(capsys, tmp_path, tmp_path / "s.toml")
    _assert_rejected(rc, lines, tmp_path, "5 point lights; at most 4 are supported")


def test_missing_texture_warns_or_fails_with_strict(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "box.mtl").write_text("newmtl grey\nKd 0.8 0.2 0.2\nmap_Kd gone.png\n")
    (tmp_path / "box.obj").write_bytes(_obj_bytes())
    rc, lines = _render(capsys, tmp_path, tmp_path / "box.obj", "--strict")
    _assert_rejected(rc, lines, tmp_path, "'gone.png' (map_kd) not found")
    rc, lines = _render(capsys, tmp_path, tmp_path / "box.obj")
    hdr = _assert_finite_image(rc, lines, tmp_path)
    (warning,) = _warnings(lines)
    assert "gone.png" in warning and "material's own colour" in warning
    # The fallback is exactly the material without its map: the same image as a file that names none.
    (tmp_path / "box.mtl").write_text("newmtl grey\nKd 0.8 0.2 0.2\n")
    rc, lines = _render(capsys, tmp_path, tmp_path / "box.obj")
    assert rc == 0 and not _warnings(lines)
    np.testing.assert_array_equal(hdr, np.load(tmp_path / "out" / "image.npy"))


# ---------------------------------------------------------------------------------- valid but odd
def test_nan_and_inf_vertices_are_dropped_with_a_count(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "nan.obj").write_text(QUAD_OBJ + "v nan 0 0\nv 0 inf 0\nv 0 1 1\nf 5 6 7\nf 1 2 7\n")
    rc, lines = _render(capsys, tmp_path, tmp_path / "nan.obj")
    _assert_finite_image(rc, lines, tmp_path)
    (warning,) = _warnings(lines)
    assert "nan.obj: 2 vertex(es) with NaN/Inf coordinates dropped" in warning


def test_zero_area_and_degenerate_triangles(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    odd = "v 0 0.5 0\nv 0.5 0.5 0\nv 1 0.5 0\nf 5 6 7\nf 1 1 2\n"  # collinear corners; a repeated index
    (tmp_path / "odd.obj").write_text(QUAD_OBJ + odd)
    rc, lines = _render(capsys, tmp_path, tmp_path / "odd.obj")
    _assert_finite_image(rc, lines, tmp_path)
    (warning,) = _warnings(lines)
    assert "odd.obj: 2 of 4 triangles have zero area" in warning


@pytest.mark.parametrize("structure", ["dense", "svo"])
def test_one_triangle(structure: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """One triangle in the plane z = 0: a scene of zero thickness, voxelized into a flat lattice."""
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    rc, lines = _render(capsys, tmp_path, tmp_path / "tri.obj", "--structure", structure, "--voxels", "16")
    hdr = _assert_finite_image(rc, lines, tmp_path)
    assert hdr.max() > 0 and not _warnings(lines)


def _crowded_obj(path: Path, n: int = 20_000) -> None:
    """A 2x2 floor plus n tiny triangles inside a 1e-3 cube at its centre (one voxel at any lattice size)."""
    rng = np.random.default_rng(5)
    corners = rng.uniform(-5e-4, 5e-4, (n, 3, 3)) + np.array([0.0, 0.01, 0.0])
    verts = "".join(f"v {x:.7f} {y:.7f} {z:.7f}\n" for x, y, z in corners.reshape(-1, 3))
    faces = "".join(f"f {5 + 3 * i} {6 + 3 * i} {7 + 3 * i}\n" for i in range(n))
    path.write_text(QUAD_OBJ + verts + faces)


@pytest.mark.parametrize("structure", ["dense", "svo"])
def test_20k_triangles_in_one_voxel(structure: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _crowded_obj(tmp_path / "crowd.obj")
    rc, lines = _render(capsys, tmp_path, tmp_path / "crowd.obj", "--structure", structure, "--voxels", "16")
    hdr = _assert_finite_image(rc, lines, tmp_path)
    assert hdr.max() > 0


# ---------------------------------------------------------------------------------- GPU limits, budget
def test_clipmap_atlas_over_the_3d_texture_limit(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from vbct.gl import Capabilities, create_headless_context
    from vbct.gl_limits import supported_3d_texture_size

    ctx = create_headless_context()
    limit = supported_3d_texture_size(Capabilities.query(ctx).max_3d_texture_size)
    ctx.release()
    levels, n = 8, 8  # the most levels the clipmap takes, and the smallest power of two they cannot stack
    while levels * (n + 2) <= limit:
        n *= 2
    (tmp_path / "box.obj").write_text(QUAD_OBJ)
    rc, lines = _render(capsys, tmp_path, tmp_path / "box.obj", "--structure", "clipmap", "--voxels", str(n),
                        "--levels", str(levels))
    _assert_rejected(rc, lines, tmp_path, f"over the 3D texture limit of {limit} (vbct/gl_limits.py); use fewer "
                                          "--levels or a smaller --voxels")


def test_svo_pool_over_the_memory_budget(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A budget that holds everything but the octree: the SVO's allocation fails, before it is made."""
    _crowded_obj(tmp_path / "crowd.obj", n=200)
    rc, lines = _render(capsys, tmp_path, tmp_path / "crowd.obj", "--json", str(tmp_path / "none.json"))
    assert rc == 0
    shared = sum(json.loads((tmp_path / "none.json").read_text())["measurement"]["memory_bytes"].values())
    for p in (tmp_path / "out").iterdir():
        p.unlink()
    rc, lines = _render(capsys, tmp_path, tmp_path / "crowd.obj", "--structure", "svo", "--voxels", "64",
                        "--memory-budget", str(shared + 256 * 1024))  # + the cone tracer's own output
    # The budget is so tight that an injection sun map allocated during the build is first shrunk to what is
    # left (one warning saying so, vbct/passes/sun_inject.py); then the octree is refused with the one error line.
    warnings = [ln for ln in lines if ln.startswith("vbct: warning: injection shadow map")]
    assert len(warnings) <= 1, lines
    lines = [ln for ln in lines if ln not in warnings]
    _assert_rejected(rc, lines, tmp_path, "vbct: error: svo/")
    assert "GPU memory budget" in lines[0] and "--memory-budget" in lines[0]


@pytest.mark.parametrize(("value", "pattern"), [("lots", "bad memory size 'lots'"), ("-1G", "bad memory size")])
def test_bad_memory_budget_value(value: str, pattern: str, tmp_path: Path,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "box.obj").write_text(QUAD_OBJ)
    rc, lines = _render(capsys, tmp_path, tmp_path / "box.obj", f"--memory-budget={value}")
    _assert_rejected(rc, lines, tmp_path, pattern)

