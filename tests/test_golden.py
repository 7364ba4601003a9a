"""Refactor guard: the HDR images of every structure and option set (tests/golden_configs.py), recorded before
the architecture refactor, must stay bit-identical on the renderer that recorded them. On another GL renderer
(a GPU, another Mesa) rounding differs legitimately, so there the check is a tolerance: RMSE <= 1 % of the
image mean, which any real change of the algorithm exceeds."""

from __future__ import annotations

import numpy as np
import pytest
from golden_configs import CONFIGS, SCENES, SIZE, TIMES, load_golden

from vbct.renderer import Renderer, RenderSettings
from vbct.scenes import load_scene


@pytest.fixture(scope="module")
def golden() -> dict[str, np.ndarray]:
    return load_golden()


@pytest.mark.parametrize("scene_name", SCENES)
@pytest.mark.parametrize("config", list(CONFIGS))
def test_golden_hdr(gpu, golden, scene_name: str, config: str) -> None:
    scene = load_scene(scene_name)
    exact = str(golden["renderer"]) == gpu.caps.renderer
    with Renderer(scene, RenderSettings.create(width=SIZE, height=SIZE, **CONFIGS[config]), gpu=gpu) as r:
        for i, t in enumerate(TIMES):
            hdr = r.render(time=t).hdr
            want = golden[f"{scene_name}/{config}/{i}"]
            if exact:
                diff = int(np.count_nonzero(hdr != want))
                assert diff == 0, f"{scene_name}/{config} frame {i}: {diff} values differ from the golden image"
            else:
                rmse = float(np.sqrt(np.mean((hdr - want) ** 2)))
                assert rmse <= 0.01 * max(float(want.mean()), 1e-6), f"{scene_name}/{config} frame {i}: {rmse}"
