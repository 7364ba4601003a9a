"""The interactive viewer opens a real glfw window (under Xvfb) and shows exactly what `vbct render` writes."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

XVFB = shutil.which("xvfb-run")


@pytest.mark.skipif(XVFB is None, reason="xvfb-run not installed (apt-get install xvfb)")
def test_window_shows_the_rendered_image(tmp_path: Path) -> None:
    window_png, headless_png = tmp_path / "window.png", tmp_path / "headless.png"
    # The reference preset: frames of the default (interactive on llvmpipe) preset differ by their accumulation.
    common = ["--scene", "cornell", "--size", "96x72", "--structure", "dense", "--voxels", "16",
              "--preset", "reference"]
    subprocess.run([XVFB, "-a", "-s", "-screen 0 640x480x24", sys.executable, "-m", "vbct.cli", "view", *common,
                    "--frames", "3", "--screenshot", str(window_png)], check=True, timeout=120, capture_output=True)
    subprocess.run([sys.executable, "-m", "vbct.cli", "render", *common, "--out", str(headless_png)], check=True,
                   timeout=120, capture_output=True)
    window = np.asarray(Image.open(window_png)).astype(int)
    headless = np.asarray(Image.open(headless_png)).astype(int)
    assert window.shape == headless.shape == (72, 96, 3)
    assert window.mean() > 10, "the window shows a black image"
    # Same passes, same tone map in GLSL (present.frag) and NumPy (metrics.tonemap): only float rounding of
    # the final 8-bit quantisation may differ, so at most 1 LSB anywhere.
    assert np.abs(window - headless).max() <= 1
