"""The camera view's direct term against a path-traced one (Mitsuba, 0 bounces, no sky): how much sun light the
shadow maps leak. Image mean, and the mean over the shadowed region (reference pixels below ``SHADOWED`` of the
lit level: under Sponza's arcades, the galleries, the court's shadowed half), as ratios VCT / reference.
Default settings (the full-quality render). Writes bench/results/shadow_accuracy.{json,md}.

    DRJIT_LIBLLVM_PATH=... python bench/shadow_accuracy.py [--scene sponza] [--size 320x180] [--spp 256]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
SHADOWED = 0.1  # a reference pixel is shadowed below 10 % of the 90th percentile of the lit pixels
# Sponza at its scene camera: the arch under the left (north) arcade, image fractions (x0, x1, y0, y1) from the
# top left; the sun reaches only its floor edge in the reference, and a coarse map leaks light onto it.
ARCADE = (0.09, 0.31, 0.17, 0.67)


def direct_images(scene_name: str, width: int, height: int, spp: int, **settings: Any) -> dict[str, Any]:
    from vbct.reference import render_reference
    from vbct.renderer import Renderer, RenderSettings
    from vbct.scenes import load_scene

    scene = dataclasses.replace(load_scene(scene_name), ambient=(0.0, 0.0, 0.0))  # the sun's term alone
    ref = render_reference(scene, width, height, spp, 0).astype(np.float64)
    s = RenderSettings.create(width=width, height=height, terms=("direct",), view="direct", **settings)
    with Renderer(scene, s) as r:
        img = r.render(0.0).hdr.astype(np.float64)
    return {"ref": ref, "img": img}


def compare(img: np.ndarray, ref: np.ndarray) -> dict[str, float]:
    """Luminance means: the image's and the shadowed region's, VCT / reference."""
    w = np.array([0.2126, 0.7152, 0.0722])
    y, yr = img @ w, ref @ w
    lit = yr[yr > 0]
    level = float(np.percentile(lit, 90)) if lit.size else 1.0
    shadowed = (yr < SHADOWED * level) & (yr >= 0)
    # The region's reference mean is small but not noise: at 256 spp its standard error is < 1 % of it.
    h, w = y.shape
    x0, x1, y0, y1 = ARCADE
    box = (slice(int(y0 * h), int(y1 * h)), slice(int(x0 * w), int(x1 * w)))
    return {"mean_ratio": float(y.mean() / yr.mean()), "arcade_ratio": float(y[box].mean() / yr[box].mean()),
            "shadowed_ratio": float(y[shadowed].mean() / max(yr[shadowed].mean(), 1e-12)),
            "shadowed_fraction": float(shadowed.mean()),
            "shadowed_excess_of_mean": float((y[shadowed].sum() - yr[shadowed].sum()) / yr.sum()),
            "rmse_over_mean": float(np.sqrt(np.mean((y - yr) ** 2)) / yr.mean())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="sponza")
    ap.add_argument("--size", default="320x180")
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--label", default="default")
    ap.add_argument("--shadow-size", type=int, default=None)
    args = ap.parse_args()
    w, h = (int(x) for x in args.size.split("x"))
    extra = {} if args.shadow_size is None else {"shadow_size": args.shadow_size}
    images = direct_images(args.scene, w, h, args.spp, **extra)
    row = {"scene": args.scene, "size": args.size, "spp": args.spp, "label": args.label, **extra,
           **compare(images["img"], images["ref"])}
    print(json.dumps(row))
    RESULTS.mkdir(exist_ok=True)
    out = RESULTS / "shadow_accuracy.json"
    rows = json.loads(out.read_text()) if out.is_file() else []
    rows = [r for r in rows if (r["scene"], r["label"]) != (args.scene, args.label)] + [row]
    out.write_text(json.dumps(rows, indent=1))
    lines = ["# Direct term against the path-traced one (0 bounces, sky off)", "",
             f"Ratios VCT / Mitsuba of the luminance mean; shadowed = reference below {SHADOWED:.0%} of the lit "
             "pixels' 90th percentile; arcade = the image rectangle ARCADE (x 9-31 %, y 17-67 % from the top left: the "
             "arch under Sponza's left arcade). `python bench/shadow_accuracy.py`.", "",
             "| scene | size | spp | design | image mean | arcade | shadowed region | shadowed px | RMSE / mean |",
             "|---|---|---:|---|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['size']} | {r['spp']} | {r['label']} | {r['mean_ratio']:.4f} | "
                     f"{r['arcade_ratio']:.3f} | {r['shadowed_ratio']:.3f} | {r['shadowed_fraction']:.1%} | "
                     f"{r['rmse_over_mean']:.3f} |")
    (RESULTS / "shadow_accuracy.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
