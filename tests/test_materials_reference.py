"""``--materials diffuse`` in the Mitsuba reference (vbct/reference_scene.py): the scene it builds has no specular
(blendbsdf / roughconductor) and no normal-map plugin, keeps the cut-out mask, and its direct light on the strips
floor (tests/material_scenes.py) is the same Lambert value the rasterizer gives (tests/test_materials.py)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from optional_deps import require_mitsuba

mi = require_mitsuba()

from material_scenes import lambert_floor, strip_masks, strips_scene  # noqa: E402
from test_shading import SIZE, floor_points  # noqa: E402

from vbct import reference  # noqa: E402
from vbct.mitsuba_probe import mitsuba as _mi  # noqa: E402
from vbct.reference_scene import bsdf_dicts, build_mitsuba_scene  # noqa: E402
from vbct.scene.materials import with_materials  # noqa: E402

SPECULAR_OR_NORMAL = {"blendbsdf", "roughconductor", "normalmap"}


def _dict_types(d: object) -> set[str]:
    """Every plugin ``type`` in a nested Mitsuba dict."""
    if not isinstance(d, dict):
        return set()
    own = {d["type"]} if isinstance(d.get("type"), str) else set()
    return own.union(*(_dict_types(v) for v in d.values()))


def _built_plugins(materials: str) -> list[set[str]]:
    """Plugin class names of each shape's BSDF in the *loaded* mi.Scene (from Mitsuba's own description)."""
    scene, _ = build_mitsuba_scene(strips_scene(), 8, 8, 0, materials=materials)
    return [{n.lower() for n in re.findall(r"([A-Za-z]+)\[", str(s.bsdf()))} for s in scene.shapes()]


def test_diffuse_reference_has_no_specular_or_normal_map_plugins() -> None:
    """The BSDF dicts and the loaded scene: with ``diffuse`` no blendbsdf/roughconductor/normalmap anywhere, every
    material still a (textured) diffuse, the masked one still a mask; with ``full`` the glossy strip has the
    specular lobe and the normal-mapped one its normalmap (so the check can fail)."""
    m = _mi()
    full = [_dict_types(d) for d in bsdf_dicts(m, strips_scene())]
    diffuse = [_dict_types(d) for d in bsdf_dicts(m, with_materials(strips_scene(), "diffuse"))]
    assert {"blendbsdf", "roughconductor"} <= full[0] and "normalmap" in full[1] and "mask" in full[2]
    for types in diffuse:
        assert not types & SPECULAR_OR_NORMAL and "diffuse" in types, types
    assert "mask" in diffuse[2]

    built_full, built_diffuse = _built_plugins("full"), _built_plugins("diffuse")
    assert "roughconductor" in set().union(*built_full) and "normalmap" in set().union(*built_full)
    for plugins in built_diffuse:
        assert not plugins & SPECULAR_OR_NORMAL and "smoothdiffuse" in plugins, plugins
    assert any("mask" in p for p in built_diffuse)


def test_diffuse_reference_is_the_lambert_floor_and_keeps_the_hole(tmp_path) -> None:
    """Direct light only (bounces 0), 64x64, 4 spp: a sun is a delta light and the floor is diffuse, so every
    sample of a pixel inside a strip returns the same value -- no noise: each strip is 0.8 / pi * E cos(theta) to
    fp32 (bound 1e-5 relative; measured 1.2e-7), the hole is black. The cache key differs from the full one."""
    scene = strips_scene()
    img, meta = reference.render_reference_info(scene, SIZE, SIZE, 4, 0, use_cache=False, materials="diffuse")
    assert meta["materials"] == "diffuse"
    # 0.1 m inside every edge: the reference's pixels average over their footprint (up to ~8 cm here at the far
    # rows) and its bilinear alpha is fractional within a texel (6 cm) of the cut-out's edge.
    regions = strip_masks(floor_points(scene.camera), margin=0.1)
    expected = lambert_floor()
    for name in ("glossy", "normal", "opaque"):
        err = np.abs(img[regions[name]].astype(np.float64) - expected).max() / expected
        assert err < 1e-5, f"{name}: max error {err:.2e} of the Lambert value"
    assert img[regions["hole"]].max() == 0.0
    diffuse_scene = with_materials(scene, "diffuse")
    assert reference.reference_cache_key(scene, SIZE, SIZE, 4, 0) != \
        reference.reference_cache_key(diffuse_scene, SIZE, SIZE, 4, 0)


def test_report_with_diffuse_materials_and_ssaa(tmp_path) -> None:
    """`vbct report --materials diffuse --ssaa 2` on a tiny Cornell sweep: the references are path-traced with
    diffuse materials (their cache sidecars say so), every row renders, both settings are recorded, and the
    emitter mask taken from the supersampled G-buffer still removes the light (RMSE surfaces < RMSE)."""
    import argparse
    import glob
    import json

    for extra in ("matplotlib", "flip_evaluator", "skimage"):  # the report's other '[reference]' extras
        pytest.importorskip(extra)
    from vbct.report import add_report_parser, run_report

    p = argparse.ArgumentParser(prog="vbct")
    add_report_parser(p.add_subparsers(dest="command"))
    out = tmp_path / "rep"
    args = p.parse_args(["report", "--scene", "cornell", "--size", "32x32", "--spp", "4", "--frames", "1",
                         "--warmup", "0", "--sweep", "structures=dense", "voxels=16", "cones=4", "presets=reference",
                         "--studies", "sweep", "--materials",
                         "diffuse", "--ssaa", "2", "--cache-dir", str(tmp_path / "cache"), "--out", str(out)])
    assert run_report(args) == 0
    report = json.loads((out / "report.json").read_text())
    assert (report["materials"], report["ssaa"]) == ("diffuse", 2)
    sidecars = [json.loads(open(f).read()) for f in glob.glob(str(tmp_path / "cache" / "*.json"))]
    assert len(sidecars) == 3 and all(m["materials"] == "diffuse" for m in sidecars)
    rows = [*report["baselines"].values(), *report["configs"]]
    assert all(r.get("status", "ok") == "ok" for r in rows)
    for r in rows:
        assert 0.0 < r["rmse_surfaces"] < r["rmse"], r["name"]
    assert "supersampling: 2x2" in (out / "report.md").read_text()
