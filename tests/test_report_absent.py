"""``vbct report`` with a structure that is listed but not built in this version: the sweep still runs the
built ones, and the unbuilt one is reported absent (in report.json and report.md), never with numbers.
The structure is registered here by the test alone (a registry entry whose module does not exist), so
this branch runs whatever structures the package ships."""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from optional_deps import require_mitsuba

pytest.importorskip("matplotlib")
pytest.importorskip("flip_evaluator")
pytest.importorskip("skimage")

import vbct.structures as structures
from vbct.report import add_report_parser, run_report

require_mitsuba()  # after the imports: none of them imports Mitsuba itself

GHOST = "ghost"


def _args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="vbct")
    add_report_parser(p.add_subparsers(dest="command"))
    return p.parse_args(["report", *argv])


@pytest.fixture
def unbuilt_structure() -> Iterator[str]:
    """Register a structure whose module is missing, as a structure not built in this version would be."""
    dense = structures.spec("dense")
    structures.register(structures.StructureSpec(GHOST, "vbct.structures.ghost_not_built:GhostStructure",
                                                 dense.settings, dense.sampler_glsl))
    try:
        assert GHOST in structures.names() and GHOST not in structures.available()
        yield GHOST
    finally:
        structures.registry.unregister(GHOST)


def test_report_lists_an_unbuilt_structure_as_absent(tmp_path: Path, unbuilt_structure: str) -> None:
    out = tmp_path / "rep"
    args = _args("--scene", "cornell", "--size", "16x16", "--spp", "4", "--frames", "1", "--studies", "sweep",
                 "--sweep", f"structures=dense,{unbuilt_structure}", "models=directional", "voxels=16", "cones=4",
                 "presets=reference",
                 "--cache-dir", str(tmp_path / "cache"), "--out", str(out))
    assert run_report(args) == 0
    r = json.loads((out / "report.json").read_text())
    assert r["absent"] == [unbuilt_structure]
    rows = {c["structure"]: c for c in r["configs"]}
    assert set(rows) == {"dense", unbuilt_structure}
    assert rows["dense"]["status"] == "ok" and rows["dense"]["measurement"]["frame_ms"]["median"] > 0
    ghost = rows[unbuilt_structure]
    assert ghost["status"] == "absent" and "flip" not in ghost and "measurement" not in ghost
    assert f"| {unbuilt_structure} | absent" in (out / "report.md").read_text()
    assert not list((out / "images").glob(f"{unbuilt_structure}*"))  # nothing rendered for it
