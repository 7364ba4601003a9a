"""What too small a shadow map does to radiance injection (thesis Figs 4.5-4.6): the atrium (sun) and the
Cornell box (point light, cube-atlas faces) injected into a dense 64^3 grid with shadow maps from small to
large (for the sun its injection map, by texels per voxel of the lattice: vbct/passes/sun_inject.py); per
size, the fraction of lit voxels whose injected radiance changes against the largest map, and a PNG of the
voxel view (``RenderSettings.create(view='voxels')``). Writes bench/results/shadow_resolution.{json,md} and
bench/results/shadow_<scene>_<size>.png.

    python bench/shadow_resolution.py [--voxels 64]
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from vbct.gl import Gpu
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import atrium_static, cornell

RESULTS = Path(__file__).resolve().parent / "results"
SUN_SIZES = (1, 2, 4, 8, 16)  # injection-map texels per voxel (16 at 64^3: 1776^2, under the 2048 soft cap)
POINT_SIZES = (32, 64, 128, 256, 512, 1024)  # per cube face (the atlas is 3 x 2 faces)
LIT = 0.01  # a voxel is lit when its radiance exceeds 1 % of the brightest voxel's (largest map)
CHANGED = (0.05, 0.25)  # relative change thresholds


def _png(hdr: np.ndarray, path: Path) -> None:
    from vbct.outputs import save_rgb8_png

    peak = float(np.percentile(hdr, 99.5)) or 1.0
    x = np.clip(hdr / peak, 0.0, 1.0) ** (1 / 2.2)
    save_rgb8_png(path, (x * 255 + 0.5).astype(np.uint8))


def run_scene(gpu: Gpu, name: str, make: Any, sizes: tuple[int, ...], voxels: int) -> dict[str, Any]:
    point = name == "cornell"
    levels: dict[int, np.ndarray] = {}
    for size in sizes:
        shadow = {"point_shadow_size": size} if point else {"inject_shadow_texels": float(size)}
        s = RenderSettings.create(width=320, height=180 if not point else 320, structure="dense", voxels=voxels,
                                  **shadow)
        with Renderer(make(), s, gpu=gpu) as r:
            r.render(0.0)
            levels[size] = r.structure.read_level(0)[..., :3].astype(np.float64)
        view = RenderSettings.create(width=s.width, height=s.height, structure="dense", voxels=voxels, view="voxels",
                              **shadow)
        with Renderer(make(), view, gpu=gpu) as r:
            _png(r.render(0.0).hdr, RESULTS / f"shadow_{name}_{size}.png")
    ref = levels[sizes[-1]].sum(axis=-1)
    lit = ref > LIT * ref.max()
    rows = []
    for size in sizes:
        got = levels[size].sum(axis=-1)
        rel = np.abs(got - ref)[lit] / ref[lit]
        newly_lit = (~lit) & (got > LIT * ref.max())
        rows.append({"size": size, "lit_voxels": int(lit.sum()),
                     **{f"changed_gt_{int(t * 100)}pct": float(np.mean(rel > t)) for t in CHANGED},
                     "darkened_gt_25pct": float(np.mean((ref[lit] - got[lit]) / ref[lit] > 0.25)),
                     "newly_lit_fraction": float(newly_lit.sum() / max(lit.sum(), 1)),
                     "mean_abs_rel_change": float(rel.mean()),
                     "total_radiance_ratio": float(got.sum() / ref.sum()),
                     "png": f"shadow_{name}_{size}.png"})
    return {"scene": name, "light": "point (per-face size)" if point else "sun (injection map, texels per voxel)",
            "voxels": voxels, "rows": rows}


def markdown(results: list[dict[str, Any]]) -> str:
    lines = ["# Shadow-map resolution vs voxel injection", "",
             f"Dense {results[0]['voxels']}^3; lit voxel = injected radiance > {LIT:.0%} of the brightest (largest "
             "map); changes are relative to the largest map. PNGs: the voxel view per size.", ""]
    for res in results:
        lines += [f"## {res['scene']} ({res['light']})", "",
                  "| map | lit voxels | changed > 5 % | changed > 25 % | darkened > 25 % | newly lit | "
                  "mean rel. change | total radiance ratio |", "|---|---|---|---|---|---|---|---|"]
        for r in res["rows"]:
            lines.append(f"| {r['size']} | {r['lit_voxels']} | {r['changed_gt_5pct']:.1%} | "
                         f"{r['changed_gt_25pct']:.1%} | {r['darkened_gt_25pct']:.1%} | "
                         f"{r['newly_lit_fraction']:.1%} | "
                         f"{r['mean_abs_rel_change']:.3f} | {r['total_radiance_ratio']:.3f} |")
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--voxels", type=int, default=64)
    args = ap.parse_args()
    from vbct.measurement_schema import document
    from vbct.outputs import save_json, save_text

    gpu = Gpu.create()
    results = [run_scene(gpu, "atrium", atrium_static, SUN_SIZES, args.voxels),
               run_scene(gpu, "cornell", cornell, POINT_SIZES, args.voxels)]
    gl = {"renderer": gpu.caps.renderer, "version": gpu.caps.version}
    save_json(RESULTS / "shadow_resolution.json", document("shadow_resolution", "atrium,cornell", gl,
                                                           gpu.clock.name, results=results))
    md = markdown(results)
    save_text(RESULTS / "shadow_resolution.md", md)
    print(md)


if __name__ == "__main__":
    main()
