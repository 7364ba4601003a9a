"""Clipmap benchmark on Sponza: per-frame update cost of a one-voxel camera move (incremental, toroidal) against a
full rebuild every frame (the thesis), per-pass ms, frame ms and memory, beside the thesis's Table 5.4.

    python bench/clipmap_bench.py [--quick]

--quick: small sizes (64^3 and 32^3 levels, 160x90), a couple of minutes on llvmpipe. Without it: the thesis
configuration (1280x720, 128^3 and 256^3, 6 levels) and 320x180 -- long on llvmpipe. Writes
bench/results/clipmap_{quick,full}.{json,md}. Progress goes to stderr.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from vbct.renderer import Renderer, RenderSettings
from vbct.scenes import load_scene

STRUCTURE_PASSES = ("voxelize", "resolve", "inject", "filter", "borders")
THESIS = {"gpu": "GTX 960m", "size": "1280x720", "voxels": "128^3 (256^3 in Table 5.1)",
          "voxelization_ms": 22.0, "preprocessing_ms": 90.0, "cone_tracing_ms": 50.0, "sum_ms": 166.0,
          "frame_s_128": 0.125329, "frame_s_256": 0.6483, "memory_mb": 100}


def log(msg: str) -> None:
    print(f"[clipmap_bench {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def run_config(scene, width: int, height: int, voxels: int, levels: int, mode: str, moves: int) -> dict:
    """First frame (build), then ``moves`` frames each moving the camera one finest voxel along the path's
    direction (time frozen, so only the camera changes), then one still frame."""
    s = RenderSettings.create(width=width, height=height, structure="clipmap", voxels=voxels, levels=levels,
                       clipmap_update=mode)
    path = scene.camera_path
    cam = path.at(0.0, scene.camera) if path is not None else scene.camera
    later = path.at(1.0, scene.camera) if path is not None else scene.camera
    direction = np.asarray(later.eye, float) - np.asarray(cam.eye, float)
    direction = direction / (np.linalg.norm(direction) or 1.0)
    with Renderer(scene, s) as r:
        t0 = time.perf_counter()
        first = r.render(0.0, cam)
        log(f"  {mode} {voxels}^3 x{levels} {width}x{height}: first frame {first.frame_ms:.0f} ms "
            f"(wall {time.perf_counter() - t0:.1f} s)")
        voxel = r.structure.voxel_size()
        per_pass: dict[str, list[float]] = {}
        updates, frames, updated = [], [], []
        for i in range(moves):
            c = dataclasses.replace(cam, eye=tuple(np.asarray(cam.eye) + direction * voxel * (i + 1)))
            res = r.render(0.0, c)
            for name, ms in res.passes.items():
                per_pass.setdefault(name, []).append(ms)
            updates.append(sum(res.passes.get(p, 0.0) for p in STRUCTURE_PASSES))
            frames.append(res.frame_ms)
            updated.append(res.stats["clipmap"]["updated_voxels"])
        still = r.render(0.0, dataclasses.replace(cam, eye=tuple(np.asarray(cam.eye) + direction * voxel * moves)))
        return {"mode": mode, "voxels": voxels, "levels": levels, "size": f"{width}x{height}",
                "finest_voxel": voxel, "first_frame_ms": first.frame_ms, "first_frame_passes": first.passes,
                "update_ms_mean": float(np.mean(updates)), "frame_ms_mean": float(np.mean(frames)),
                "per_pass_ms_mean": {k: float(np.sum(v) / moves) for k, v in per_pass.items()},
                "updated_voxels_mean": float(np.mean(updated)),
                "still_frame_skipped": still.skipped, "memory_bytes": first.memory_bytes,
                "clipmap_mb": first.memory_bytes.get("clipmap", 0) / 2 ** 20}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, a couple of minutes")
    args = ap.parse_args()
    scene = load_scene("sponza", None)
    if args.quick:
        configs, moves = [(160, 90, 32, 6), (160, 90, 64, 6)], 4
    else:
        configs, moves = [(320, 180, 64, 6), (1280, 720, 128, 6), (1280, 720, 256, 6)], 4
    rows = []
    for w, h, n, levels in configs:
        for mode in ("incremental", "full"):
            log(f"{mode} {n}^3 x{levels} at {w}x{h} ...")
            rows.append(run_config(scene, w, h, n, levels, mode, moves))
    ratios = []
    for inc, full in zip(rows[0::2], rows[1::2], strict=True):
        ratios.append({"voxels": inc["voxels"], "size": inc["size"],
                       "incremental_update_ms": inc["update_ms_mean"], "full_update_ms": full["update_ms_mean"],
                       "ratio": inc["update_ms_mean"] / max(full["update_ms_mean"], 1e-9)})
    out = {"scene": "sponza", "moves_per_config": moves, "clock": "finish+perf_counter (llvmpipe)",
           "runs": rows, "update_ratio": ratios, "thesis_table_5_4": THESIS}
    results = Path(__file__).resolve().parent / "results"
    results.mkdir(exist_ok=True)
    stem = "clipmap_quick" if args.quick else "clipmap_full"
    (results / f"{stem}.json").write_text(json.dumps(out, indent=1))
    md = [f"# Clipmap benchmark ({'quick' if args.quick else 'full'}), Sponza, llvmpipe", "",
          "One-voxel camera move per frame (time frozen), mean over the moves. Update = voxelize + resolve + "
          "inject + filter + borders (the sampling atlas copy).", "",
          "| mode | N^3 x L | size | update ms | voxelize | resolve | inject | filter | borders | conetrace | "
          "frame ms | updated voxels | clipmap MB |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        p = r["per_pass_ms_mean"]
        md.append(f"| {r['mode']} | {r['voxels']}^3 x{r['levels']} | {r['size']} | {r['update_ms_mean']:.1f} | "
                  + " | ".join(f"{p.get(k, 0.0):.1f}" for k in (*STRUCTURE_PASSES, "conetrace"))
                  + f" | {r['frame_ms_mean']:.1f} | {r['updated_voxels_mean']:.0f} | {r['clipmap_mb']:.0f} |")
    md += ["", "| N^3 | size | incremental update ms | full rebuild ms | ratio (target <= 10 %) |",
           "|---|---|---|---|---|"]
    for q in ratios:
        md.append(f"| {q['voxels']}^3 | {q['size']} | {q['incremental_update_ms']:.1f} | {q['full_update_ms']:.1f} | "
                  f"{100 * q['ratio']:.1f} % |")
    md += ["", "Thesis Table 5.4 (GTX 960m, 1280x720, 128^3 clipmap, full re-voxelization every frame): voxelization "
           "22 ms, pre-processing 90 ms, cone tracing 50 ms, sum 166 ms; Table 5.1: 0.125 s/frame at 128^3, "
           "0.648 s at 256^3; Table 5.5: 100 MB.", ""]
    (results / f"{stem}.md").write_text("\n".join(md))
    log(f"wrote {results / stem}.json and .md")
    print("\n".join(md))


if __name__ == "__main__":
    main()
