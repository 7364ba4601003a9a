"""How far this checkout renders from the recorded golden HDR images (tests/data/golden_hdr.npz), per scene,
configuration and frame: max |difference|, RMSE / mean of the golden image, and the share of values that
differ. For deciding whether a numerics change is what it claims before re-recording
(``python3 tests/golden_configs.py``). Run: ``python3 tests/golden_diff.py``."""

from __future__ import annotations

import numpy as np
from golden_configs import CONFIGS, SCENES, SIZE, TIMES, load_golden

from vbct.gl import Gpu
from vbct.renderer import Renderer, RenderSettings
from vbct.scenes import load_scene


def main() -> None:
    gpu = Gpu.create()
    worst = 0.0
    golden = load_golden()
    for scene_name in SCENES:
        scene = load_scene(scene_name)
        for name, kwargs in CONFIGS.items():
            with Renderer(scene, RenderSettings.create(width=SIZE, height=SIZE, **kwargs), gpu=gpu) as r:
                for i, t in enumerate(TIMES):
                    hdr, want = r.render(time=t).hdr, golden[f"{scene_name}/{name}/{i}"]
                    rel = float(np.sqrt(np.mean((hdr - want) ** 2)) / max(float(want.mean()), 1e-6))
                    worst = max(worst, rel)
                    print(f"{scene_name:8s} {name:22s} frame {i}  max|d| {np.abs(hdr - want).max():.2e}  "
                          f"rmse/mean {rel:.2e}  differ {np.count_nonzero(hdr != want) / hdr.size:.1%}", flush=True)
    print(f"worst rmse/mean {worst:.2e}")


if __name__ == "__main__":
    main()
