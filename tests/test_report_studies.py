"""``vbct report --studies``: the convergence, leak, phase and bounce studies at their smallest sizes (32^3, 32x32
images, 16 spp references; --quick) write their PNGs, Markdown sections and numbers, and the numbers say what
the studies exist to show:

- leak: the sealed room's directional dense voxels leak less than isotropic ones (measured at 32^3: 1.6 % /
  4.1 % against 11 % / 11 %, yaw 0 / 45), and a model a structure refuses (crassin outside the dense grid) is
  absent with its reason, not an error;
- phase: every structure's change is finite and positive (a shifted lattice is a different image);
- convergence: the dense directional indirect mean is within a factor 2 of the reference's at 32^3 (measured
  0.73; a loose bound: 32^3 is below the issue's sizes, the check is that the number is real and the
  measure can fail, e.g. an indirect term left at 0 gives 0);
- bounces: the dense N = 2 indirect mean exceeds N = 1's (a second bounce adds light: 16 spp is enough,
  the VCT side is noise-free), unlimited bounces (N = many, settled) exceed N = 3's, and other structures'
  N >= 2 rows are absent (they hold one bounce only).

Without Mitsuba the convergence and bounce studies are skipped with vbct's one-line reason; leak and phase
need no path tracer and still run.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")

from vbct.measurement_schema import validate
from vbct.mitsuba_probe import import_failure
from vbct.report import add_report_parser, run_report

PNG = b"\x89PNG\r\n\x1a\n"


def _args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="vbct")
    add_report_parser(p.add_subparsers(dest="command"))
    return p.parse_args(["report", *argv])


def _rows(study: dict, **match: object) -> list[dict]:
    return [r for r in study["rows"] if all(r.get(k) == v for k, v in match.items())]


def _one(study: dict, **match: object) -> dict:
    rows = _rows(study, **match)
    assert len(rows) == 1, (match, rows)
    return rows[0]


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    studies = ["leak", "phase"] if import_failure() else ["convergence", "leak", "phase", "bounces"]
    out = tmp_path_factory.mktemp("studies") / "rep"
    args = _args("--quick", "--studies", ",".join(studies), "--out", str(out))
    assert run_report(args) == 0
    return out, json.loads((out / "report.json").read_text())


def test_files_and_sections(report: tuple[Path, dict]) -> None:
    out, r = report
    validate(r)  # the one measurement schema's envelope
    md = (out / "report.md").read_text()
    for name in r["studies"]:
        png = out / f"{name}.png"
        assert png.read_bytes()[:8] == PNG and png.stat().st_size < 2 * 1024 * 1024, name
        assert f"({name}.png)" in md and f"{name}.png" in r["files"]
        assert r["studies"][name]["seconds"] > 0
    assert not (out / "pareto.png").exists()  # the sweep was not asked for
    assert r["study_plan"]["size"] == 32 and r["study_plan"]["leak_voxels"] == 32


def test_leak_directional_dense_below_isotropic(report: tuple[Path, dict]) -> None:
    leak = report[1]["studies"]["leak"]
    for yaw in (0.0, 45.0):
        directional = _one(leak, structure="dense", voxel_model="directional", yaw=yaw)
        isotropic = _one(leak, structure="dense", voxel_model="isotropic", yaw=yaw)
        assert directional["status"] == isotropic["status"] == "ok"
        assert 0.0 < directional["leak"] < isotropic["leak"], (yaw, directional["leak"], isotropic["leak"])
        assert directional["drawn_fraction"] == 1.0  # every pixel sees the room's inside
    assert all(r["status"] in ("ok", "absent") for r in leak["rows"])
    for r in _rows(leak, status="absent"):
        assert r["voxel_model"] == "crassin" and "crassin" in r["reason"], r
    md = (report[0] / "report.md").read_text()
    assert "| dense | directional | 0 deg |" in md


def test_phase_changes_are_real(report: tuple[Path, dict]) -> None:
    phase = report[1]["studies"]["phase"]
    assert {r["structure"] for r in _rows(phase, status="ok")} >= {"dense"}
    for r in _rows(phase, status="ok"):
        assert set(r["change"]) == {"(0.25, 0.25, 0.25)", "(0.5, 0.5, 0.5)"}
        assert all(math.isfinite(v) and v > 0.0 for v in r["change"].values()), r


def _needs_mitsuba(r: dict, name: str) -> dict:
    if name not in r["studies"]:
        pytest.skip(f"the {name} study needs Mitsuba: {import_failure()}")
    return r["studies"][name]


def test_convergence_numbers(report: tuple[Path, dict]) -> None:
    conv = _needs_mitsuba(report[1], "convergence")
    row = _one(conv, structure="dense", voxel_model="directional", voxels=32)
    assert 0.5 < row["mean_ratio"] < 2.0 and math.isfinite(row["rmse_over_ambient"]), row
    for model in ("isotropic", "crassin"):
        assert _one(conv, structure="dense", voxel_model=model, voxels=32)["status"] == "ok"
    assert conv["reference_indirect_mean"] > 0 and conv["ambient_rmse"] > 0


def test_bounce_sweep(report: tuple[Path, dict]) -> None:
    bounces = _needs_mitsuba(report[1], "bounces")
    dense = {r["bounces"]: r for r in _rows(bounces, structure="dense")}
    assert set(dense) == {1, 2, 3, "many"} and all(r["status"] == "ok" for r in dense.values())
    # unlimited bounces, settled: more light than three, against the unlimited reference, one pass a refresh
    assert dense["many"]["indirect_mean"] > dense[3]["indirect_mean"], (dense[3], dense["many"])
    assert dense["many"]["reference_indirect_mean"] > dense[3]["reference_indirect_mean"]
    assert dense["many"]["frames"] > 1 and dense["many"]["ms_per_bounce"] == dense["many"]["refresh_ms"] > 0.0
    assert dense[2]["indirect_mean"] > dense[1]["indirect_mean"], (dense[1], dense[2])
    assert dense[2]["reference_indirect_mean"] > dense[1]["reference_indirect_mean"]
    assert dense[1]["refresh_ms"] == 0.0 and dense[2]["refresh_ms"] > 0.0 and dense[3]["build_bounce_ms"] > 0.0
    others = [r for r in bounces["rows"] if r["structure"] != "dense"]
    for r in others:
        assert r["status"] == ("skipped" if r["bounces"] == 1 else "absent"), r
        if r["status"] == "absent":
            assert "one bounce" in r["reason"], r


@pytest.mark.parametrize("argv, needle", [
    (["--studies", "convergence,lightning"], "unknown study 'lightning'"),
    (["--study-size", "8"], "8 is out of range; use 16..1024"),
    (["--leak-voxels", "100"], "use a power of two from 16 to 512"),
    (["--bounce-counts", "1,x"], "'x' is not a whole number"),
])
def test_bad_study_option_is_one_clear_error(capsys: pytest.CaptureFixture, argv: list[str], needle: str) -> None:
    with pytest.raises(SystemExit) as e:
        _args(*argv, "--out", "x")
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert needle in err[-1], err
