"""``bench/gpu.sh --quick``: the thesis-configuration script runs end to end on llvmpipe (a tiny version: atrium,
64x36, 16^3 lattices, one timed frame) and writes a bench.json/bench.md with the clock named and the thesis's
tables beside ours."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from vbct.measurement_schema import validate
from vbct.thesis import TABLES

ROOT = Path(__file__).resolve().parent.parent


def test_gpu_script_quick(tmp_path: Path) -> None:
    out = tmp_path / "gpu"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    run = subprocess.run(["bash", str(ROOT / "bench" / "gpu.sh"), "--quick", "--out", str(out)], env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    doc = json.loads((out / "bench.json").read_text())
    assert len(validate(doc)) == 3 and doc["quick"] and doc["size"] == [64, 36]
    assert [(r["structure"], r["voxels"]) for r in doc["runs"]] == [("clipmap", 16), ("svo", 16), ("dense", 16)]
    clock = doc["clock"]
    assert clock == ("finish+perf_counter" if "llvmpipe" in doc["gl"]["renderer"] else "gl_timer")
    assert all(r["measurement"]["clock"] == clock for r in doc["runs"])
    assert f"clock {clock}" in run.stdout and doc["gl"]["renderer"] in run.stdout
    if clock != "gl_timer":
        assert "not a GPU run" in run.stdout

    thesis = doc["thesis"]
    assert thesis["tables"] == json.loads(json.dumps(TABLES))  # the thesis's numbers, as data
    for block, structure in ((thesis["svo"], "svo"), (thesis["clipmap"], "clipmap")):
        (entry,) = block
        m = next(r["measurement"] for r in doc["runs"] if r["structure"] == structure)
        mapped = [n for row in entry["rows"] for n in row["passes"]]
        # every pass of the graph lands in exactly one thesis row (or "other"): none lost, none twice
        # (the SVO table lists every pass the structure owns, one that never ran included: a segregated pool
        # of a scene with movers has no neighbour pass to run, and its row says "never")
        expected = m["passes"] if structure == "clipmap" else {**m["build"]["passes"], **m["passes"],
                                                               **dict.fromkeys(m["structure_passes"])}
        assert sorted(mapped) == sorted(expected)
        if structure == "svo":
            ran = {**m["build"]["passes"], **m["passes"]}
            runs = {n: w for row in entry["rows"] for n, w in row["runs"].items()}
            assert all(runs[n] == "never" for n in m["structure_passes"] if n not in ran), runs
        # (the same numbers summed in another order: equal to float rounding)
        total = sum(p["median"] for p in m["passes"].values())
        assert sum(row["median_ms"] for row in entry["rows"]) == pytest.approx(total, rel=1e-12)
    svo_rows = {row["row"]: row for row in thesis["svo"][0]["rows"]}
    assert svo_rows["Octree construction"]["passes"]  # our octree pass maps onto the thesis's row
    md = (out / "bench.md").read_text()
    for ref in ("thesis table 5.1, p. 39", "thesis table 5.2, p. 40", "thesis table 5.4, p. 40",
                "thesis table 5.5, p. 41", "## Static build", "## GPU memory per group", "## Targets"):
        assert ref in md, ref
