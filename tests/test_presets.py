"""Quality presets (vbct/presets.py): what each bundles, that flags beside them win, the per-renderer default,
that the render JSON records them, and that ``--preset reference`` is today's full-rate image (the golden
images' settings, bit for bit)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vbct.cli import main
from vbct.gl import Gpu
from vbct.presets import PRESETS, default_preset
from vbct.renderer import Renderer, RenderSettings
from vbct.scenes import load_scene


def test_presets_bundle_settings_and_given_flags_win() -> None:
    s = RenderSettings.create("dense", preset="interactive")
    assert (s.preset, s.trace.gi_scale, s.trace.temporal) == ("interactive", 2, "on")
    assert RenderSettings.create("dense", preset="interactive", cones=9, gi_scale=4).trace.cones == 9
    assert RenderSettings.create("dense", preset="interactive", gi_scale=4).trace.gi_scale == 4
    # reference is what RenderSettings is without a preset: the settings the golden images were recorded with
    assert RenderSettings.create("dense", preset="reference") == RenderSettings.create("dense")
    for name, p in PRESETS.items():
        s = RenderSettings.create("svo", preset=name)
        assert (s.trace.gi_scale, s.trace.temporal, s.trace.cones) == (p.gi_scale, p.temporal, p.cones)


def test_default_preset_follows_the_renderer(gpu: Gpu) -> None:
    assert default_preset(gpu.caps) == ("interactive" if gpu.caps.is_llvmpipe else "quality")


def test_bad_preset_is_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["render", "--scene", "plane", "--size", "16x16", "--out", "", "--preset", "fast"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--preset" in err[0]


def test_render_json_records_the_preset_and_reference_is_the_full_rate_image(gpu: Gpu, tmp_path: Path) -> None:
    args = ["render", "--scene", "cornell", "--size", "32x32", "--voxels", "16", "--out", ""]
    assert main([*args, "--json", str(tmp_path / "a.json")]) == 0
    default = json.loads((tmp_path / "a.json").read_text())["settings"]
    assert default["preset"] == default_preset(gpu.caps)
    assert default["trace"]["gi_scale"] == PRESETS[default["preset"]].gi_scale
    assert main([*args, "--preset", "reference", "--hdr", str(tmp_path / "r.npy"), "--json",
                 str(tmp_path / "r.json")]) == 0
    ref = json.loads((tmp_path / "r.json").read_text())["settings"]
    assert (ref["preset"], ref["trace"]["gi_scale"], ref["trace"]["temporal"]) == ("reference", 1, "off")
    with Renderer(load_scene("cornell"), RenderSettings.create("dense", width=32, height=32, voxels=16),
                  gpu=gpu) as r:
        r.render(0.0)
        want = r.render(0.0).hdr  # vbct render: the build frame, then one timed frame
    assert np.array_equal(np.load(tmp_path / "r.npy"), want)


def test_a_presets_voxel_model_reaches_only_structures_that_have_one(monkeypatch: pytest.MonkeyPatch) -> None:
    """The hook for the voxel model (and shadow mode): a preset naming one sets it where the structure's
    settings declare it, and is no error for a structure without it."""
    import dataclasses

    from vbct import presets

    monkeypatch.setitem(presets.PRESETS, "interactive",
                        dataclasses.replace(presets.PRESETS["interactive"], voxel_model="isotropic"))
    assert RenderSettings.create("dense", preset="interactive").voxel.voxel_model == "isotropic"
    assert RenderSettings.create("svo", preset="interactive").trace.gi_scale == 2


def test_the_viewer_renders_the_interactive_preset_at_640x360_at_least_and_full_size_otherwise() -> None:
    """The window scaled down (aspect kept) until a side reaches 640x360, never above the window; the other
    presets render at the window's size (on a GPU the default is ``quality``: full quality)."""
    from vbct.presets import view_render_size

    assert view_render_size("interactive", (960, 540)) == (640, 360)  # the viewer's default window
    assert view_render_size("interactive", (1280, 800)) == (640, 400)  # 16:10: the width reaches 640 first
    assert view_render_size("interactive", (640, 400)) == (640, 400)  # already small: not below the window
    assert view_render_size("interactive", (320, 180)) == (320, 180)
    assert view_render_size("quality", (960, 540)) == (960, 540)
    assert view_render_size("reference", (1280, 720)) == (1280, 720)
