"""Flicker and popping scores (vbct/stability.py) per preset, for dense at a small size on the atrium (its block
is the popping object; the flicker dolly is 2 % of the scene diagonal sideways over 16 frames, after 16 still
warm-up frames).

    python bench/stability.py [--size 128x72] [--voxels 32] [--scene atrium]

Also the indirect error of each preset against a 32-cone trace at 3 poses (vbct.stability.proxy_error).
Writes bench/results/stability.{json,md}.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from vbct.argtypes import image_size
from vbct.gl import Gpu
from vbct.outputs import save_json, save_text
from vbct.presets import PRESET_NAMES
from vbct.scenes import load_scene
from vbct.settings import RenderSettings
from vbct.stability import proxy_error, scores


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="atrium")
    ap.add_argument("--size", type=image_size, default=(128, 72))
    ap.add_argument("--voxels", type=int, default=32)
    ap.add_argument("--structure", default="dense")
    ap.add_argument("--out", default="bench/results/stability")
    args = ap.parse_args()
    gpu = Gpu.create()
    scene = load_scene(args.scene)
    rows = [scores(gpu, scene, RenderSettings.create(args.structure, width=args.size[0], height=args.size[1],
                                                     voxels=args.voxels, preset=p)) for p in PRESET_NAMES]
    md = [f"# Flicker and popping: {scene.name}, {args.structure} {args.voxels}^3, {args.size[0]}x{args.size[1]} "
          f"({gpu.caps.renderer})", "",
          "flicker: mean |frame - previous frame reprojected| / mean, indirect term, camera dolly on the static "
          "scene; popping: largest / mean per-step indirect change, object moved 16 x 1/16 voxel (target <= 2).",
          "", "| preset | flicker | popping max/mean | max step | mean step |", "|---|---|---|---|---|"]
    for r in rows:
        p = r.get("popping", {})
        md.append(f"| {r['preset']} | {r['flicker']:.4f} | {p.get('ratio', float('nan')):.2f} | "
                  f"{p.get('max_step', float('nan')):.3g} | {p.get('mean_step', float('nan')):.3g} |")
    static = load_scene(f"{args.scene}_static") if args.scene == "atrium" else scene
    errors = {p: proxy_error(gpu, static, RenderSettings.create(args.structure, width=args.size[0],
                                                                height=args.size[1], voxels=args.voxels, preset=p))
              for p in PRESET_NAMES}
    md += ["", "Indirect RMSE against a 32-cone full-rate trace (stand-in for the path-traced reference), at 3 "
           "poses 5 % of the diagonal apart: first frame (a camera cut) / after 16 still frames, and the ratio "
           "to the reference preset (issue targets: <= 1.5 / <= 1.15).", "",
           "| preset | pose | first | after 16 | first / ref | after 16 / ref |", "|---|---|---|---|---|---|"]
    for p, rows_p in errors.items():
        for i, (e, r) in enumerate(zip(rows_p, errors["reference"], strict=True)):
            md.append(f"| {p} | {i} | {e['first']:.4f} | {e['accumulated']:.4f} | {e['first'] / r['first']:.2f} | "
                      f"{e['accumulated'] / r['accumulated']:.2f} |")
    out = Path(args.out)
    save_json(out.with_suffix(".json"), {"scene": scene.name, "gl": gpu.caps.renderer, "rows": rows,
                                          "proxy_error": errors})
    save_text(out.with_suffix(".md"), "\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
