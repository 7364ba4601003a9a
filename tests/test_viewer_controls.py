"""The viewer's controls on a real (headless) Renderer: what keys queue is applied at the next frame's start
through Renderer.configure, structure flags follow a switch, refused combinations become a message."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vbct.gl import Gpu
from vbct.renderer import Renderer
from vbct.scenes import load_scene
from vbct.settings import RenderSettings
from vbct.viewer_controls import Controls, ViewState
from vbct.viewer_structures import StructureCache


def _controls(gpu: Gpu, tmp_path: Path) -> tuple[Renderer, Controls]:
    settings = RenderSettings.create("none", width=48, height=36, shadow_size=256)
    r = Renderer(load_scene("cornell"), settings, gpu=gpu, structures=StructureCache())
    return r, Controls(r, ViewState(), tmp_path / "rec.json", None, {"voxels": 16})


def test_keys_queue_changes_applied_at_the_next_frame(gpu: Gpu, tmp_path: Path) -> None:
    r, c = _controls(gpu, tmp_path)
    with r:
        c.key("F3", False, 0.0)  # dense, with the --voxels given for later structures
        c.key("X", False, 0.0)  # diffuse off
        c.key("M", False, 0.0)  # one cone more
        assert r.settings.structure == "none"  # nothing changes before the frame applies it
        c.apply()
        assert r.settings.structure == "dense" and r.settings.voxel.voxels == 16
        assert "diffuse" not in r.settings.terms and r.settings.trace.cones == 7
        r.render()
        assert r.structure is not None and r.structure.n == 16
        c.key("X", False, 0.0)
        c.key("3", False, 0.0)  # view diffuse
        c.apply()
        assert r.settings.terms == ("direct", "diffuse", "specular", "ao") and r.settings.view == "diffuse"
        c.key("F2", False, 0.0)  # none: a traced view cannot stay, composite instead
        c.apply()
        assert r.settings.structure == "none" and r.settings.view == "composite"
        c.key("4", False, 0.0)  # specular needs a structure: refused with a message, nothing queued
        assert c.apply() == 0.0 and "needs a voxel structure" in c.state.message
        c.key("ESCAPE", False, 0.0)
        assert c.state.quit


def test_a_refused_change_is_a_message_not_a_crash(gpu: Gpu, tmp_path: Path) -> None:
    r, c = _controls(gpu, tmp_path)
    with r:
        c.change(view_level=-1)
        c.apply()
        assert "view-level" in c.state.message and r.settings.view_level == 0


def test_a_headless_render_never_imports_imgui(tmp_path: Path) -> None:
    """imgui-bundle is the viewer's alone: with it made unimportable, `vbct render` (whose CLI module also
    defines `vbct view`) still renders."""
    import subprocess
    import sys

    out = tmp_path / "r.png"
    code = ("import sys; sys.modules['imgui_bundle'] = None; from vbct.cli import main; "
            f"sys.exit(main(['render', '--scene', 'cornell', '--size', '32x24', '--structure', 'none', "
            f"'--out', {str(out)!r}]))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    assert out.stat().st_size > 0


def test_a_switch_over_the_budget_keeps_the_previous_frame_working(gpu: Gpu, tmp_path: Path) -> None:
    r, c = _controls(gpu, tmp_path)
    with r:
        before = r.render().hdr
        gpu.memory.budget = sum(e.bytes for e in gpu.memory.entries.values()) + 1024  # no room for a grid
        try:
            c.structure("dense")
            c.apply()
        finally:
            gpu.memory.budget = None
        assert "budget" in c.state.message and r.settings.structure == "none"
        assert np.array_equal(r.render().hdr, before)  # rebuilt from the settings it had
