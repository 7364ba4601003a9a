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
# Every cornell entry was re-recorded when the real area light became Cornell's default light (issue 13 item 2;
# golden_diff: RMSE / mean 4.6-5.3 %, max |d| 0.073, soft shadows and the exact near field; with
# --cornell-light point the old images are reproduced bit for bit; atrium bit-identical).
# The SVO likewise: "svo" / "svo_topdown" are the isotropic images recorded before, bit for bit;
# "svo_directional(_topdown)" were recorded when directional voxels became the SVO's default, and atrium's
# re-recorded with the static/dynamic segregation (vbct/structures/svo/segregation.py: reserved dynamic room moves
# the bricks in the brick pool; node values and bricks equal by position, tests/test_svo_dynamic.py; golden_diff:
# RMSE / mean 1.6 %, max |d| 0.14; the old full build with only its brick pool's columns changed differs from
# the old images by max |d| 0.09-0.10 too: the sampler's result depends on where a brick sits; Cornell unchanged).
# Every SVO entry re-recorded when that was fixed (shaders/structures/svo.glsl SVO_EDGE: the filter never reaches
# the next brick; conetrace.glsl: SVO faces take the dense faces' small-opacity limit; tests/test_svo_layout.py;
# golden_diff: svo_directional(_topdown) Cornell RMSE / mean 1.67 %, max |d| 0.063, atrium 2.69 %, 0.099;
# svo(_topdown) Cornell 4.0e-7, atrium 1.3e-6, max |d| 2e-5; every other configuration bit-identical).
# Every entry re-recorded when the G-buffer became a visibility buffer + per-pixel resolve (vbct/passes/gbuffer.py:
# positions from each pixel's ray through its triangle, texture LOD and the cotangent frame from analytic
# derivatives, float rounding only; tests/test_gbuffer.py checks it against a float64 ray cast; golden_diff:
# RMSE / mean <= 1.7e-5 and max |d| <= 3.3e-4 everywhere but atrium clipmap_directional(_full), 3.8e-3 and 0.056).
ISO = {"structure": "dense", "voxels": 32, "voxel_model": "isotropic"}
CLIP_ISO = {"structure": "clipmap", "voxels": 32, "levels": 4, "voxel_model": "isotropic"}
SVO_ISO = {"structure": "svo", "voxels": 32, "voxel_model": "isotropic"}
CONFIGS: dict[str, dict[str, Any]] = {
    "none": {"structure": "none"},
    "dense": ISO,
    "dense_binary": {**ISO, "coverage": "binary"},
    "dense_conservative": {**ISO, "coverage": "conservative"},
    "dense_aniso": {"structure": "dense", "voxels": 32, "anisotropic": True},
    "dense_ao_view": {**ISO, "view": "ao"},
    "dense_direct_diffuse": {**ISO, "terms": ("direct", "diffuse")},
    "dense_directional": {"structure": "dense", "voxels": 32},
    "dense_directional_mean": {"structure": "dense", "voxels": 32, "face_model": "mean"},
    "clipmap": {**CLIP_ISO},
    "clipmap_full": {**CLIP_ISO, "clipmap_update": "full"},
    "clipmap_directional": {"structure": "clipmap", "voxels": 32, "levels": 4},
    "clipmap_directional_full": {"structure": "clipmap", "voxels": 32, "levels": 4, "clipmap_update": "full"},
    "svo": {**SVO_ISO},
    "svo_topdown": {**SVO_ISO, "svo_traversal": "topdown"},
    "svo_directional": {"structure": "svo", "voxels": 32},
    "svo_directional_topdown": {"structure": "svo", "voxels": 32, "svo_traversal": "topdown"},
}


def golden_path() -> Any:
    from pathlib import Path

    return Path(__file__).parent / "data" / "golden_hdr.npz"


def record(names: list[str] | None = None) -> None:
    """Record every configuration, or only ``names`` (the others' recorded images kept as they are)."""
    import numpy as np

    from vbct.gl import Gpu
    from vbct.renderer import Renderer, RenderSettings
    from vbct.scenes import load_scene

    unknown = sorted(set(names or ()) - set(CONFIGS))
    if unknown:
        raise SystemExit(f"golden_configs: unknown configuration(s) {', '.join(unknown)}")
    gpu = Gpu.create()
    arrays: dict[str, Any] = load_golden() if names else {}
    arrays["renderer"] = np.array(gpu.caps.renderer)
    for scene_name in SCENES:
        scene = load_scene(scene_name)
        for name, kwargs in CONFIGS.items():
            if names and name not in names:
                continue
            with Renderer(scene, RenderSettings.create(width=SIZE, height=SIZE, **kwargs), gpu=gpu) as r:
                for i, t in enumerate(TIMES):
                    arrays[f"{scene_name}/{name}/{i}"] = r.render(time=t).hdr
            print(scene_name, name, flush=True)
    save_golden(arrays)


# The HDR images are float32; stored as they are, zlib finds little to share between neighbouring values.
# Stored as four byte planes (all first bytes, then all second bytes, ...), the exponent bytes compress well.
# Many entries are byte-identical (a still scene at both times, clipmap full vs incremental, SVO traversals):
# each image is stored once and its twins name it (SAME_SUFFIX). Both are lossless, so the bit-exact check is
# unchanged, and the file stays under the 2 MiB a tracked file may take.
SHAPE_SUFFIX = "#shape"
SAME_SUFFIX = "#same"


def save_golden(arrays: dict[str, Any]) -> None:
    import numpy as np

    stored: dict[str, Any] = {}
    first: dict[tuple[str, tuple[int, ...], bytes], str] = {}  # (dtype, shape, bytes) -> the key storing it
    for key, value in arrays.items():
        value = np.asarray(value)
        twin = first.setdefault((value.dtype.str, value.shape, value.tobytes()), key)
        if twin != key:
            stored[key + SAME_SUFFIX] = np.array(twin)
        elif value.dtype == np.float32:
            stored[key] = np.ascontiguousarray(value).view(np.uint8).reshape(-1, 4).T.copy()
            stored[key + SHAPE_SUFFIX] = np.array(value.shape, dtype=np.int64)
        else:
            stored[key] = value
    np.savez_compressed(golden_path(), **stored)


def load_golden() -> dict[str, Any]:
    import numpy as np

    with np.load(golden_path()) as data:
        raw = {k: data[k] for k in data.files}
    out: dict[str, Any] = {}
    for key, value in raw.items():
        if key.endswith((SHAPE_SUFFIX, SAME_SUFFIX)):
            continue
        shape = raw.get(key + SHAPE_SUFFIX)
        out[key] = value if shape is None else value.T.copy().view(np.float32).reshape(tuple(shape))
    for key, value in raw.items():
        if key.endswith(SAME_SUFFIX):
            out[key[: -len(SAME_SUFFIX)]] = out[str(value)].copy()
    return out


if __name__ == "__main__":
    import sys

    record(sys.argv[1:] or None)  # python3 tests/golden_configs.py [CONFIG ...]
