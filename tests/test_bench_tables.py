"""``vbct bench``'s comparison tables on a real (tiny) interactive run: the per-pass budget puts every pass of
the graph in exactly one category and compares each category with its share of the target; the targets say
met/missed from the exact values (a miss just over the limit is a miss) and only for the target
configuration."""

from __future__ import annotations

import copy
import json

import pytest

from vbct.bench_budget import BUDGET_SHARES, TARGET_SETUP, budget, targets
from vbct.cli import main


@pytest.fixture(scope="module")
def bench(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, str]:
    out = tmp_path_factory.mktemp("bench")
    assert main(["bench", "--scene", "atrium", "--size", "64x36", "--configs", "dense:16,svo:16", "--frames", "2",
                 "--warmup", "0", "--preset", "interactive", "--shadow-size", "256", "--out", str(out)]) == 0
    return json.loads((out / "bench.json").read_text()), (out / "bench.md").read_text()


def test_budget_covers_every_pass_once(bench: tuple[dict, str]) -> None:
    doc, md = bench
    assert sum(BUDGET_SHARES.values()) == pytest.approx(1.0, abs=1e-12)
    assert [(t["structure"], t["voxels"]) for t in doc["budget"]] == [("dense", 16), ("svo", 16)]
    for t, run in zip(doc["budget"], doc["runs"], strict=True):
        m = run["measurement"]
        assert t["target_ms"] == 200.0  # the interactive frame target
        assert sorted(p["pass"] for p in t["passes"]) == sorted(m["passes"])  # read from the run, none lost
        owned = {p["pass"] for p in t["passes"] if p["category"] == "structure update"}
        assert owned == set(m["structure_passes"]) & set(m["passes"])  # ownership from the graph
        assert sum(c["budget_ms"] for c in t["categories"]) == pytest.approx(t["target_ms"])
        for c in t["categories"]:
            mine = [p["median_ms"] for p in t["passes"] if p["category"] == c["category"]]
            assert c["measured_ms"] == pytest.approx(sum(mine)) and c["over"] == (c["measured_ms"] > c["budget_ms"])
    assert "## Frame budget (interactive preset)" in md and "| structure update | 40.0 |" in md


def _as_target(run: dict, frame_ms: dict) -> dict:
    """The dense run relabelled as the targets' dense 64^3 configuration, with the frame times given."""
    r = copy.deepcopy(run)
    r.update(voxels=64, size=TARGET_SETUP["size"], preset="interactive")
    r["measurement"]["frame_ms"].update(frame_ms)
    return r


def test_targets_never_round_a_miss_into_a_pass(bench: tuple[dict, str]) -> None:
    doc, md = bench
    assert doc["targets"] == []  # no run here has a targeted lattice size: nothing claimed
    assert "No run of this bench has a targeted structure" in md
    dense = doc["runs"][0]
    just_over = _as_target(dense, {"median": 200.001, "p95": 300.0})
    checks = {c["target"]: c for c in targets([just_over], "sponza")}
    assert not checks["frame median"]["met"] and checks["frame p95"]["met"]  # 200.001 > 200, 300 <= 300
    assert checks["frame median"]["differs"] == []  # the target configuration
    elsewhere = {c["target"]: c for c in targets([just_over], "atrium")}
    assert elsewhere["frame median"]["differs"] == ["scene atrium (target: sponza)"]


def test_svo_targets_from_the_run(bench: tuple[dict, str]) -> None:
    doc, _ = bench
    dense, svo = (copy.deepcopy(r) for r in doc["runs"])
    for r in (dense, svo):
        r.update(voxels=128)  # the SVO target's lattice, and dense at the same leaf resolution
    checks = {c["target"]: c for c in targets([dense, svo], "sponza")}
    m = svo["measurement"]
    share = sum(m["passes"][n]["mean"] for n in m["structure_passes"] if n in m["passes"]) / m["frame_ms"]["mean"]
    assert checks["dynamic update / frame (means)"]["measured"] == pytest.approx(share)
    cone = checks["cone trace / dense 128^3 (means)"]["measured"]
    ref = sum(p["mean"] for n, p in dense["measurement"]["passes"].items() if "conetrace" in n)
    assert cone == pytest.approx(sum(p["mean"] for n, p in m["passes"].items() if "conetrace" in n) / ref)
    assert budget(svo)["target_ms"] == 200.0
    (alone,) = [c for c in targets([svo], "sponza") if c["target"].startswith("cone trace")]
    assert alone["met"] is None and alone["why"] == "no dense 128^3 run in this bench"  # said, not claimed
