"""``vbct report``: one tiny sweep on the Cornell box writes every file with finite numbers; absent
structures are listed as absent; bad --sweep values are one clear error."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import pytest
from optional_deps import require_mitsuba

pytest.importorskip("matplotlib")
pytest.importorskip("flip_evaluator")
pytest.importorskip("skimage")

from vbct.errors import VbctError
from vbct.measurement_schema import validate
from vbct.report import add_report_parser, default_sweep, parse_sweep, run_report, structure_of
from vbct.structures import available_structures

require_mitsuba()  # after the imports: none of them imports Mitsuba itself

SWEEP_NAMES = default_sweep()["structures"]  # the registered structures
MODELS = ("directional", "crassin")  # crassin: dense only, so the other structures' crassin rows are absent


def _args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="vbct")
    add_report_parser(p.add_subparsers(dest="command"))
    return p.parse_args(["report", *argv])


def _finite_numbers(d: dict, keys: tuple[str, ...]) -> None:
    for k in keys:
        v = d[k]
        assert isinstance(v, int | float) and math.isfinite(v), f"{d.get('name')}: {k} = {v!r}"


METRICS = ("flip", "flip_hdr", "rmse", "rmse_surfaces", "ssim", "indirect_rmse")


def _timed(d: dict) -> dict:
    """The harness's measurement block of a row, checked against the one schema's statistics."""
    m = d["measurement"]
    _finite_numbers(m["frame_ms"], ("median", "p95"))
    _finite_numbers(m["build"], ("frame_ms",))
    _finite_numbers(m, ("memory_total_bytes",))
    assert m["frames"] == 2 and m["warmup"] == 1 and m["scenario"] == "both"  # the report's default scenario
    assert m["frame_ms"]["median"] > 0 and m["memory_total_bytes"] > 0
    return m


def test_report_on_cornell_writes_everything(tmp_path: Path) -> None:
    out = tmp_path / "rep"
    args = _args("--scene", "cornell", "--size", "48x48", "--spp", "16", "--frames", "2", "--studies", "sweep",
                 "--sweep", "structures=" + ",".join(SWEEP_NAMES), "models=" + ",".join(MODELS), "voxels=16,32",
                 "cones=4", "presets=reference", "--cache-dir", str(tmp_path / "cache"), "--out", str(out))
    assert args.func is run_report
    assert run_report(args) == 0
    for name in ("report.json", "report.md", "pareto.png", "images.png", "images/reference_b1.png",
                 "images/baseline_direct_plus_ambient.png", "images/dense-directional-v16-c4_flip.png",
                 "images/dense-crassin-v16-c4_flip.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert not list(out.glob(".*.tmp")), "a temporary file was left behind"
    for png in ("pareto.png", "images.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    r = json.loads((out / "report.json").read_text())
    blocks = validate(r)  # the one measurement schema
    for key in ("scene", "size", "spp", "sweep", "gl", "clock", "reference", "baselines", "configs", "absent"):
        assert key in r, key
    assert r["scene"] == "cornell" and r["size"] == [48, 48]
    assert set(r["reference"]) == {"b0", "b1", "many"}
    for name in ("direct_only", "direct_plus_ambient"):
        _finite_numbers(r["baselines"][name], METRICS)
        _timed(r["baselines"][name])
        _finite_numbers(r["baselines"][name]["many"], ("flip", "rmse"))
    amb = r["baselines"]["direct_plus_ambient"]["ambient"]
    assert len(amb) == 3 and all(v >= 0 for v in amb) and max(amb) > 0  # the box has indirect light to fit

    built = set(available_structures())
    assert sorted(r["absent"]) == sorted(s for s in SWEEP_NAMES if structure_of(s)[0] not in built)
    assert len(r["configs"]) == len(SWEEP_NAMES) * len(MODELS) * 2  # every combination listed, built or not
    assert len(blocks) == 2 + sum(c["status"] == "ok" for c in r["configs"])
    for c in r["configs"]:
        if c["model"] == "crassin" and c["structure"] != "dense":  # refused before a frame: absent, its reason
            assert c["status"] == "absent" and "crassin is dense only" in c["reason"] and "flip" not in c, c
        elif structure_of(c["structure"])[0] in built:
            assert c["status"] == "ok", c
            _finite_numbers(c, METRICS)
            _finite_numbers(c["many"], ("flip", "rmse"))
            assert 0.0 <= c["flip"] <= 1.0 and -1.0 <= c["ssim"] <= 1.0
            m = _timed(c)
            assert m["structure_bytes"] > 0 and "conetrace" in m["passes"]
        else:  # not built: reported absent, never with numbers
            assert c["status"] == "absent" and "flip" not in c and "measurement" not in c
    dense = {c["voxels"]: c["measurement"] for c in r["configs"] if c["label"] == "dense-directional"}
    assert dense[32]["structure_bytes"] > dense[16]["structure_bytes"]  # 8x the voxels: more memory

    md = (out / "report.md").read_text()
    assert "| baseline: direct only |" in md and "| dense-directional-v16-c4 |" in md
    assert "| dense-crassin-v16-c4 |" in md and "| svo-crassin-v16-c4 | reference | absent: svo:" in md
    for s in r["absent"]:
        assert f"| {s} | absent" in md


@pytest.mark.parametrize("tokens, needle", [
    (["voxels=64,abc"], "'abc' is not a whole number"),
    (["voxels=100"], "power of two"),
    (["cones=0"], "out of range"),
    (["structures=dense,octree"], "unknown structure 'octree'"),
    (["bounces=2"], "unknown key 'bounces'"),
    (["models=octree"], "unknown model 'octree'"),
    (["voxels"], "use KEY=V1,V2"),
    (["cones=4", "cones=6"], "given twice"),
])
def test_bad_sweep_is_one_clear_error(tokens: list[str], needle: str) -> None:
    with pytest.raises(VbctError) as e:
        parse_sweep(tokens)
    msg = str(e.value)
    assert needle in msg and "\n" not in msg and msg.startswith("--sweep")


def test_bad_sweep_fails_before_any_work(tmp_path: Path) -> None:
    args = _args("--scene", "cornell", "--sweep", "voxels=7", "--out", str(tmp_path / "rep"))
    with pytest.raises(VbctError, match="power of two"):
        run_report(args)
    assert not (tmp_path / "rep").exists()


def test_sweep_defaults_and_aliases() -> None:
    s = parse_sweep(None)
    assert s == {"structures": ["dense", "clipmap", "svo"], "models": ["isotropic", "crassin", "directional"],
                 "voxels": [64, 128, 256], "cones": [4, 6, 9], "presets": ["interactive", "quality", "reference"]}
    assert parse_sweep(["model=isotropic"])["models"] == ["isotropic"]
    s = parse_sweep(["structure=svo,dense,svo", "voxels=32"])
    assert s["structures"] == ["svo", "dense"] and s["voxels"] == [32] and s["cones"] == [4, 6, 9]


def test_presets_are_rows_and_moving_frames_pay_the_structure_updates(tmp_path: Path) -> None:
    """The atrium's mover moves in the default scenario (both), so every timed frame re-voxelizes it: the
    report's frame time holds those updates. The interactive preset is a row of its own (its bundle, compared
    after accumulating still frames) beside the reference preset's cone row."""
    out = tmp_path / "rep"
    args = _args("--scene", "atrium", "--size", "32x32", "--spp", "4", "--frames", "2", "--warmup", "0",
                 "--shadow-size", "256",  # the cascades (4 x 2048^2 by default) would be most of the test's time
                 "--studies", "sweep", "--sweep", "structures=dense", "models=directional", "voxels=16", "cones=4",
                 "presets=reference,interactive", "--cache-dir", str(tmp_path / "cache"), "--out", str(out))
    assert run_report(args) == 0
    r = json.loads((out / "report.json").read_text())
    validate(r)
    rows = {c["name"]: c for c in r["configs"]}
    assert list(rows) == ["dense-directional-v16-c4", "dense-directional-v16-interactive"]
    ref, fast = rows["dense-directional-v16-c4"], rows["dense-directional-v16-interactive"]
    assert (ref["preset"], ref["cones"], ref["temporal"], ref["accumulated_frames"]) == ("reference", 4, "off", 1)
    assert (fast["preset"], fast["gi_scale"], fast["temporal"], fast["accumulated_frames"]) == (
        "interactive", 2, "on", 16)
    for row in (ref, fast):
        _finite_numbers(row, METRICS)
        m = row["measurement"]
        assert m["scenario"] == "both" and m["objects_move"]
        assert m["passes"]["voxelize"]["ran"] == 2  # the mover re-voxelized in every timed frame ...
        update = sum(m["passes"][n]["mean"] for n in m["structure_passes"] if n in m["passes"])
        # ... and the frame time is the sum of its passes, those updates included (means add exactly)
        assert update > 0 and m["frame_ms"]["mean"] >= update
        assert m["frame_ms"]["mean"] == pytest.approx(sum(p["mean"] for p in m["passes"].values()), abs=0.01)
    md = (out / "report.md").read_text()
    assert "| dense-directional-v16-interactive | interactive |" in md
    assert "| dense-directional-v16-c4 | reference |" in md
    assert r["shadow_size"] == 256
