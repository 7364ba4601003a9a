"""Bounce sweep (issue 13 item 3): what each bounce in the voxels costs and buys (vbct/structures/bounces.py).

- Cornell, 64x64, dense 64^3, directional voxels (--face-model blend, the default, and mean): per bounce count N,
  the indirect term (N bounces minus the direct image) against Mitsuba with the same bounce count (max_depth
  N + 2, 256 spp, cached by vbct.reference): mean ratio and RMSE over the best constant ambient's
  (vbct/convergence.py); the bounce pass's ms on the build frame and the least of 3 full refreshes (every stage
  over the whole grid) timed after it.
- Sponza, 320x180, dense 64^3 (directional, blend): the same refresh times, and the bounce pass per frame while
  its objects move with --bounce-update every and with K = 4.

Writes bench/results/bounces/{bounces.json, bounces.md, bounces.png}. Timings are llvmpipe's on a shared host:
the JSON records the load average.

    PYTHONPATH=$PWD python3 bench/bounces.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from vbct.convergence import measure, reference
from vbct.gl import Gpu
from vbct.outputs import save_json
from vbct.renderer import Renderer, RenderSettings
from vbct.report_bounces import refresh_ms
from vbct.scene.builtin import cornell
from vbct.scenes import load_scene

SIZE, SPP, VOXELS = 64, 256, 64
def cornell_row(gpu: Gpu, ref: Any, bounces: int, face_model: str) -> dict[str, Any]:
    s = RenderSettings.create("dense", width=SIZE, height=SIZE, voxels=VOXELS, bounces=bounces,
                              face_model=face_model, terms=("direct", "diffuse"))
    with Renderer(cornell(), s, gpu=gpu) as r:
        frame = r.render()
        with_bounce = frame.hdr.astype(np.float64)
        refresh = refresh_ms(r)
        faces = int(r.structure.bounces.work.get("listed_faces", 0)) if bounces > 1 else 0
        r.configure(terms=("direct",))
        without = r.render().hdr.astype(np.float64)
    m = measure(with_bounce - without, ref)
    return {"scene": "cornell", "face_model": face_model, "bounces": bounces, **m.as_dict(),
            "bounce_ms": float(frame.passes.get("bounce", 0.0)), "refresh_ms": refresh,
            "faces": faces,
            "frame_ms": float(frame.frame_ms)}


def sponza_row(gpu: Gpu, bounces: int, update: str | int, frames: int) -> dict[str, Any]:
    scene = load_scene("sponza")
    s = RenderSettings.create("dense", width=320, height=180, voxels=VOXELS, bounces=bounces, bounce_update=update)
    moving = []
    with Renderer(scene, s, gpu=gpu) as r:
        first = r.render(time=0.0)
        for i in range(frames):
            f = r.render(time=0.25 * (i + 1))  # its movers move every frame
            moving.append(float(f.passes.get("bounce", 0.0)))
        work = r.structure.stats()["work"].get("bounce_voxels", 0)
        refresh = refresh_ms(r) if update == "every" else 0.0
    return {"scene": "sponza", "bounces": bounces, "bounce_update": update,
            "build_bounce_ms": float(first.passes.get("bounce", 0.0)), "build_frame_ms": float(first.frame_ms),
            "moving_bounce_ms_median": float(np.median(moving)) if moving else 0.0, "refresh_ms": refresh,
            "last_bounce_voxels": int(work)}


def per_bounce(ms: float, bounces: int) -> float:
    """A full refresh's ms over the bounces it gathers (N - 1 stages)."""
    return ms / (bounces - 1) if bounces > 1 else 0.0


def markdown(doc: dict[str, Any]) -> str:
    lines = ["# Bounces in the voxels (bench/bounces.py)", "",
             f"llvmpipe, load average {doc['loadavg']}. Cornell {SIZE}x{SIZE}, dense {VOXELS}^3 directional; "
             f"reference: Mitsuba, same bounce count (max_depth N + 2), {SPP} spp.", "",
             "| face model | N | indirect mean / ref | RMSE / ambient | build frame: bounce pass ms | "
             "full refresh ms (least of 3) | ms per bounce | faces gathering |", "|---|---|---|---|---|---|---|---|"]
    for row in doc["cornell"]:
        lines.append(f"| {row['face_model']} | {row['bounces']} | {row['mean_ratio']:.3f} | "
                     f"{row['rmse_over_ambient']:.3f} | {row['bounce_ms']:.0f} | {row['refresh_ms']:.0f} | "
                     f"{per_bounce(row['refresh_ms'], row['bounces']):.0f} | {row['faces']} |")
    lines += ["", "Sponza 320x180, dense 64^3 directional (blend), objects moving:", "",
              "| N | update | build frame: bounce pass ms | full refresh ms (least of 3) | ms per bounce | "
              "moving: bounce pass ms (median) |", "|---|---|---|---|---|---|"]
    for row in doc["sponza"]:
        lines.append(f"| {row['bounces']} | {row['bounce_update']} | {row['build_bounce_ms']:.0f} | "
                     f"{row['refresh_ms']:.0f} | {per_bounce(row['refresh_ms'], row['bounces']):.0f} | "
                     f"{row['moving_bounce_ms_median']:.0f} |")
    return "\n".join(lines) + "\n"


def plot(doc: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for fm in sorted({r["face_model"] for r in doc["cornell"]}):
        rows = [r for r in doc["cornell"] if r["face_model"] == fm]
        a.plot([r["bounces"] for r in rows], [r["mean_ratio"] for r in rows], "o-", label=f"mean ratio ({fm})")
        a.plot([r["bounces"] for r in rows], [r["rmse_over_ambient"] for r in rows], "s--",
               label=f"RMSE / ambient ({fm})")
        b.plot([r["bounces"] for r in rows], [r["refresh_ms"] for r in rows], "o-", label=f"Cornell ({fm})")
    rows = [r for r in doc["sponza"] if r["bounce_update"] == "every"]
    b.plot([r["bounces"] for r in rows], [r["refresh_ms"] for r in rows], "o-", label="Sponza (blend)")
    a.axhspan(0.85, 1.15, color="tab:green", alpha=0.15, label="mean target +-15 %")
    a.axhline(0.5, color="tab:red", lw=0.8, label="RMSE target 0.5")
    a.set_xlabel("bounces N")
    a.set_title("Cornell indirect vs Mitsuba (same N)")
    b.set_xlabel("bounces N")
    b.set_ylabel("bounce pass ms (full refresh)")
    b.set_title("cost, dense 64^3, llvmpipe")
    for ax in (a, b):
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="N = 1..3, mean faces only, one Sponza moving frame")
    p.add_argument("--out", default="bench/results/bounces", help="output folder")
    args = p.parse_args()
    counts = (1, 2, 3) if args.quick else (1, 2, 3, 4)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    gpu = Gpu.create()
    t0 = time.time()
    refs = {n: reference(cornell(), SIZE, SPP, gpu, bounces=n) for n in counts}
    models = ("mean",) if args.quick else ("blend", "mean")
    doc: dict[str, Any] = {"loadavg": " ".join(f"{x:.2f}" for x in os.getloadavg()),
                           "cornell": [cornell_row(gpu, refs[n], n, fm) for fm in models for n in counts],
                           "sponza": [sponza_row(gpu, n, "every", 1 if args.quick else 2) for n in (1, 2, 3)]}
    doc["sponza"].append(sponza_row(gpu, 2, 4, 1 if args.quick else 2))
    doc["seconds"] = time.time() - t0
    save_json(out / "bounces.json", doc)
    (out / "bounces.md").write_text(markdown(doc))
    plot(doc, out / "bounces.png")
    print(markdown(doc))


if __name__ == "__main__":
    main()
