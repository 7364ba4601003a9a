"""The `vbct` command line: outputs and one-line user errors (run as a real subprocess)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from optional_deps import require_mitsuba
from PIL import Image

from vbct.cli import main
from vbct.measurement_schema import validate


def vbct(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "vbct.cli", *args], capture_output=True, text=True, timeout=120,
                          cwd=cwd)


def assert_user_error(out: subprocess.CompletedProcess[str], *needles: str) -> str:
    """Exit 2, exactly one stderr line starting 'vbct: error:', no traceback."""
    assert out.returncode == 2, (out.returncode, out.stderr)
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith("vbct: error: "), lines[0]
    assert "Traceback" not in out.stderr + out.stdout
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def test_render_png_json_hdr(tmp_path: Path) -> None:
    png, js, npy = tmp_path / "sub" / "x.png", tmp_path / "x.json", tmp_path / "x.npy"
    out = vbct("render", "--scene", "cornell", "--size", "64x48", "--out", str(png), "--json", str(js),
               "--hdr", str(npy), "--frames", "2", "--structure", "none")
    assert out.returncode == 0, out.stderr
    with Image.open(png) as im:
        assert im.size == (64, 48) and im.mode == "RGB"
        assert np.asarray(im).max() > 50  # the lit box, not a black image
    report = json.loads(js.read_text())
    assert validate(report) == ["$.measurement"]  # the one measurement schema
    for key in ("scene", "size", "gl", "clock", "settings", "measurement"):
        assert key in report, key
    assert report["scene"] == "cornell" and report["size"] == [64, 48] and report["command"] == "render"
    m = report["measurement"]
    assert m["frames"] == 2 and m["warmup"] == 0 and m["scenario"] == "still"
    assert {"gbuffer", "direct", "composite"} <= set(m["passes"])
    assert "shadow" in m["build"]["passes"]  # the build frame draws the shadow maps ...
    # ... the timed frames of a static scene: nothing moved (and cornell has no sun: no cascades to draw)
    assert m["skipped_passes"] == ["motion", "shadow", "cascades"]
    assert report["settings"]["width"] == 64 and m["memory_bytes"]["gbuffer"] > 0
    hdr = np.load(npy)
    assert hdr.shape == (48, 64, 3) and hdr.dtype == np.float32 and np.isfinite(hdr).all()
    assert "frame" in out.stdout and "MiB" in out.stdout and report["clock"] in out.stdout
    assert not [p for p in tmp_path.rglob(".*.tmp")]  # no temporary files left behind


def test_render_in_process_options(tmp_path: Path, capsys) -> None:
    png = tmp_path / "d.png"
    rc = main(["render", "--scene", "plane", "--size", "32x32", "--out", str(png), "--terms", "direct",
               "--view", "albedo", "--exposure", "2", "--structure", "none", "--json", "-"])
    assert rc == 0
    captured = capsys.readouterr()
    report = json.loads(captured.out)  # with '--json -' stdout is only the JSON, the table goes to stderr
    assert "frame" in captured.err
    assert report["settings"]["view"] == "albedo" and report["settings"]["terms"] == ["direct"]
    assert png.is_file()


def test_bad_size(tmp_path: Path) -> None:
    assert_user_error(vbct("render", "--size", "12x", "--out", str(tmp_path / "a.png")), "12x")
    assert not (tmp_path / "a.png").exists()


def test_unknown_scene(tmp_path: Path) -> None:
    assert_user_error(vbct("render", "--scene", "no_such_scene", "--out", str(tmp_path / "a.png")),
                      "no_such_scene", "cornell", "sponza")
    assert not (tmp_path / "a.png").exists()


def test_scene_file_unknown_key(tmp_path: Path) -> None:
    f = tmp_path / "s.toml"
    f.write_text('[camera]\neye = [0, 1, 5]\ntarget = [0, 0, 0]\nfvo = 50\n')
    assert_user_error(vbct("render", "--scene", str(f), "--out", str(tmp_path / "a.png")), "s.toml", "fvo")


def test_scene_file_missing_mesh(tmp_path: Path) -> None:
    f = tmp_path / "s.toml"
    f.write_text('[camera]\neye = [0, 1, 5]\ntarget = [0, 0, 0]\n[[meshes]]\npath = "missing.obj"\n')
    assert_user_error(vbct("render", "--scene", str(f), "--out", str(tmp_path / "a.png")), "missing.obj")
    assert_user_error(vbct("render", "--scene", str(tmp_path / "gone.ply")), "gone.ply")


def test_bad_terms_and_missing_command() -> None:
    assert_user_error(vbct("render", "--terms", "direct,glow"), "glow")
    assert_user_error(vbct())


def test_view_bad_clock_cap_is_one_line() -> None:
    """Refused before a window opens (no display needed)."""
    assert_user_error(vbct("view", "--scene", "cornell", "--clock-cap", "-1"), "--clock-cap")
    assert_user_error(vbct("view", "--scene", "cornell", "--clock-cap", "inf"), "--clock-cap")


def test_mesh_file_scene(tmp_path: Path) -> None:
    """A bare mesh gets a camera framing it and a sun: its pixels are lit."""
    obj = tmp_path / "tri.obj"
    obj.write_text("v -1 0 0\nv 1 0 0\nv 0 1.5 0\nvn 0 0 1\nf 1//1 2//1 3//1\n")
    png = tmp_path / "tri.png"
    out = vbct("render", "--scene", str(obj), "--size", "48x32", "--out", str(png), "--structure", "none")
    assert out.returncode == 0, out.stderr
    with Image.open(png) as im:
        px = np.asarray(im).astype(int)
    assert px.max() > 80 and (px.max(axis=2) > 80).mean() > 0.05  # the triangle fills a good part of the view


def test_reference_needs_out() -> None:
    assert_user_error(vbct("reference", "--scene", "cornell"), "--out")


def test_reference_command(tmp_path: Path) -> None:
    require_mitsuba()
    out = vbct("reference", "--scene", "cornell", "--size", "16x16", "--spp", "4", "--bounces", "0",
               "--out", str(tmp_path / "r.npy"), "--png", str(tmp_path / "r.png"), "--cache-dir", str(tmp_path / "c"))
    assert out.returncode == 0, out.stderr
    img = np.load(tmp_path / "r.npy")
    assert img.shape == (16, 16, 3) and np.isfinite(img).all() and img.max() > 0
    with Image.open(tmp_path / "r.png") as im:
        assert im.size == (16, 16)


def test_reference_without_mitsuba(tmp_path: Path) -> None:
    """Without Mitsuba the command says how to get it, in one line."""
    code = ("import sys; sys.modules['mitsuba'] = None; from vbct.cli import main; "
            f"sys.exit(main(['reference', '--out', {str(tmp_path / 'r.npy')!r}]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert_user_error(out, "pip install 'vbct[reference]'")


def test_bench_bad_options_are_one_line(tmp_path: Path) -> None:
    out = tmp_path / "b"
    assert_user_error(vbct("bench", "--structures", "dense,octree", "--out", str(out)), "unknown structure 'octree'")
    assert_user_error(vbct("bench", "--voxels", "64,x", "--out", str(out)), "'x' is not a whole number")
    assert_user_error(vbct("bench", "--scene", "cornell", "--scenario", "camera", "--out", str(out)),
                      "no camera path")
    assert not out.exists()  # nothing written, nothing half-written
