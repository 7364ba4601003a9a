"""The configurations of the refactor golden test (tests/test_golden.py), shared with the script that records
them (python3 tests/golden_configs.py). Every structure and option set, on cornell and atrium at 64x64,
two frames (t=0 builds, t=0.5 moves atrium's block), so the incremental update paths are covered too."""

from __future__ import annotations

from typing import Any

SIZE = 64
TIMES = (0.0, 0.5)
SCENES = ("cornell", "atrium")

# name -> RenderSettings keyword arguments (beyond size)
# The dense entries before directional voxels became the default name their model: their images are the ones
# recorded before, bit for bit. "dense_directional" (the default) was recorded when it became the default, and
# re-recorded with the face mean and per-face opacity (issue 11 item 5; golden_diff: Cornell 6.95 %, atrium
# 13.8 % RMSE / mean, every other configuration bit-identical).
# The clipmap likewise: "clipmap" / "clipmap_full" are the isotropic images recorded before, bit for bit;
# "clipmap_directional(_full)" were recorded when directional voxels became the clipmap's default.
ISO = {"structure": "dense", "voxels": 32, "voxel_model": "isotropic"}
CLIP_ISO = {"structure": "clipmap", "voxels": 32, "levels": 4, "voxel_model": "isotropic"}
CONFIGS: dict[str, dict[str, Any]] = {
    "none": {"structure": "none"},
    "dense": ISO,
    "dense_binary": {**ISO, "coverage": "binary"},
    "dense_conservative": {**ISO, "coverage": "conservative"},
    "dense_aniso": {"structure": "dense", "voxels": 32, "anisotropic": True},
    "dense_ao_view": {**ISO, "view": "ao"},
    "dense_direct_diffuse": {**ISO, "terms": ("direct", "diffuse")},
    "dense_directional": {"structure": "dense", "voxels": 32},
    "clipmap": {**CLIP_ISO},
    "clipmap_full": {**CLIP_ISO, "clipmap_update": "full"},
    "clipmap_directional": {"structure": "clipmap", "voxels": 32, "levels": 4},
    "clipmap_directional_full": {"structure": "clipmap", "voxels": 32, "levels": 4, "clipmap_update": "full"},
    "svo": {"structure": "svo", "voxels": 32},
    "svo_topdown": {"structure": "svo", "voxels": 32, "svo_traversal": "topdown"},
}


def golden_path() -> Any:
    from pathlib import Path

    return Path(__file__).parent / "data" / "golden_hdr.npz"


def record() -> None:
    import numpy as np

    from vbct.gl import Gpu
    from vbct.renderer import Renderer, RenderSettings
    from vbct.scenes import load_scene

    gpu = Gpu.create()
    arrays: dict[str, Any] = {"renderer": np.array(gpu.caps.renderer)}
    for scene_name in SCENES:
        scene = load_scene(scene_name)
        for name, kwargs in CONFIGS.items():
            with Renderer(scene, RenderSettings.create(width=SIZE, height=SIZE, **kwargs), gpu=gpu) as r:
                for i, t in enumerate(TIMES):
                    arrays[f"{scene_name}/{name}/{i}"] = r.render(time=t).hdr
            print(scene_name, name, flush=True)
    np.savez_compressed(golden_path(), **arrays)


if __name__ == "__main__":
    record()
