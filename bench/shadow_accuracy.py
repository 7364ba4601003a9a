"""The camera view's direct term against a path-traced one (Mitsuba, 0 bounces, no sky): how much sun light the
shadow maps leak. Image mean, and the mean over the shadowed region (reference pixels below ``SHADOWED`` of the
lit level: under Sponza's arcades, the galleries, the court's shadowed half), as ratios VCT / reference.
The reference preset by default; `--shadow-mode` and `--shadow-size` give the other presets' cascades (vbct/presets.py).
Writes bench/results/shadow_accuracy.{json,md}.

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


def direct_images(scene_name: str, width: int, height: int, spp: int, ssaa: int = 1,
                  **settings: Any) -> dict[str, Any]:
    """The reference's and VCT's direct term; VCT with ``--ssaa`` (box-filtered like the reference's pixels: 1
    sample per pixel puts every edge pixel wholly on one side)."""
    from vbct.reference import render_reference
    from vbct.renderer import Renderer, RenderSettings
    from vbct.scenes import load_scene

    scene = dataclasses.replace(load_scene(scene_name), ambient=(0.0, 0.0, 0.0))  # the sun's term alone
    ref = render_reference(scene, width, height, spp, 0).astype(np.float64)
    s = RenderSettings.create(width=width, height=height, ssaa=ssaa, terms=("direct",), view="direct",
                              preset="reference", **settings)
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
    a, ar = y[box], yr[box]
    dark = ar < SHADOWED * float(np.percentile(ar, 99))  # the arcade's shadowed pixels in the reference
    return {"mean_ratio": float(y.mean() / yr.mean()), "arcade_ratio": float(a.mean() / ar.mean()),
            # light where the reference has (almost) none: the shadow maps' leak, as a fraction of the region
            "arcade_leak": float((a[dark].sum() - ar[dark].sum()) / ar.sum()),
            # and on the lit pixels: shadow edges plus whatever the shading model does differently
            "arcade_lit_ratio": float(a[~dark].sum() / ar[~dark].sum()),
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
    ap.add_argument("--shadow-mode", choices=("exact", "cached"), default=None,
                    help="the cascades' fitting (vbct/cascade_keeper.py); default the reference preset's")
    ap.add_argument("--ssaa", type=int, default=1, help="VCT samples per pixel side (the renderer's --ssaa)")
    args = ap.parse_args()
    w, h = (int(x) for x in args.size.split("x"))
    extra = {k: v for k, v in (("shadow_size", args.shadow_size), ("shadow_mode", args.shadow_mode)) if v is not None}
    images = direct_images(args.scene, w, h, args.spp, args.ssaa, **extra)
    row = {"scene": args.scene, "size": args.size, "spp": args.spp, "label": args.label, "ssaa": args.ssaa, **extra,
           **compare(images["img"], images["ref"])}
    print(json.dumps(row))
    RESULTS.mkdir(exist_ok=True)
    out = RESULTS / "shadow_accuracy.json"
    rows = json.loads(out.read_text()) if out.is_file() else []
    key = (args.scene, args.size, args.label, args.ssaa)
    rows = [r for r in rows if (r["scene"], r["size"], r["label"], r.get("ssaa", 1)) != key] + [row]
    out.write_text(json.dumps(rows, indent=1))
    lines = ["# Direct term against the path-traced one (0 bounces, sky off)", "",
             f"Ratios VCT / Mitsuba of the luminance mean; shadowed = reference below {SHADOWED:.0%} of the lit "
             "pixels' 90th percentile; arcade = the image rectangle ARCADE (x 9-31 %, y 17-67 % from the top left: the "
             "arch under Sponza's left arcade). `python bench/shadow_accuracy.py`.", "",
             "| scene | size | spp | design | ssaa | image mean | arcade | arcade leak | arcade lit | "
             "shadowed region | shadowed px | RMSE / mean |",
             "|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        cells = [r["scene"], r["size"], r["spp"], r["label"], r.get("ssaa", 1), f"{r['mean_ratio']:.4f}",
                 f"{r['arcade_ratio']:.3f}", f"{r['arcade_leak']:+.3f}", f"{r['arcade_lit_ratio']:.3f}",
                 f"{r['shadowed_ratio']:.3f}",
                 f"{r['shadowed_fraction']:.1%}", f"{r['rmse_over_mean']:.3f}"]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    (RESULTS / "shadow_accuracy.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
