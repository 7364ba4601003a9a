"""Clipmap benchmark on Sponza: per-frame update cost of a one-voxel camera move (incremental, toroidal) against a
full rebuild every frame (the thesis), per-pass ms, frame ms and memory, beside the thesis's Table 5.4.

    python bench/clipmap_bench.py [--quick]

--quick: small sizes (64^3 and 32^3 levels, 160x90), a couple of minutes on llvmpipe. Without it: the thesis
configuration (1280x720, 128^3 and 256^3, 6 levels) and 320x180 -- long on llvmpipe. Writes
bench/results/clipmap_{quick,full}.{json,md} (the measurement schema). Measured by the harness
(vbct.harness): compile frame, build frame, one warm-up move, then the timed moves; the clock is the Gpu's.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
from pathlib import Path
from typing import Any

import numpy as np

from vbct.command_options import add_scene_options
from vbct.harness import Plan, Pose, Session, measure
from vbct.scenes import load_scene
from vbct.settings import RenderSettings

log = logging.getLogger("vbct.bench.clipmap")
STRUCTURE_PASSES = ("voxelize", "resolve", "inject", "filter", "borders")
THESIS = {"gpu": "GTX 960m", "size": "1280x720", "voxels": "128^3 (256^3 in Table 5.1)",
          "voxelization_ms": 22.0, "preprocessing_ms": 90.0, "cone_tracing_ms": 50.0, "sum_ms": 166.0,
          "frame_s_128": 0.125329, "frame_s_256": 0.6483, "memory_mb": 100}


def run_config(session: Session, scene: Any, width: int, height: int, voxels: int, levels: int, mode: str,
               moves: int) -> dict[str, Any]:
    """Frame i moves the camera i finest voxels along the path's direction (time frozen, so only the camera
    changes): the build frame, one warm-up move, ``moves`` timed moves; then one still frame."""
    s = RenderSettings.create("clipmap", width=width, height=height, voxels=voxels, levels=levels,
                              clipmap_update=mode)
    path = scene.camera_path
    cam = path.at(0.0, scene.camera) if path is not None else scene.camera
    later = path.at(1.0, scene.camera) if path is not None else scene.camera
    direction = np.asarray(later.eye, float) - np.asarray(cam.eye, float)
    direction = direction / (np.linalg.norm(direction) or 1.0)
    with session.renderer(scene, s) as (r, setup_ms, compile_ms):
        voxel = r.structure.voxel_size()

        def moved(i: int) -> Pose:
            return Pose(0.0, dataclasses.replace(cam, eye=tuple(np.asarray(cam.eye) + direction * voxel * i)))

        plan = Plan("camera" if path is not None else "still", frames=moves, warmup=1)
        m = measure(r, plan, pose=moved, setup_ms=setup_ms, compile_ms=compile_ms)
        still = r.render(moved(plan.total - 1).time, moved(plan.total - 1).camera)  # no move: nothing to update
    timed = list(m.timed.results)
    updates = [sum(res.passes.get(p, 0.0) for p in STRUCTURE_PASSES) for res in timed]
    block = m.as_dict()
    return {"mode": mode, "voxels": voxels, "levels": levels, "size": f"{width}x{height}", "finest_voxel": voxel,
            "measurement": block, "update_ms_mean": float(np.mean(updates)),
            "update_ms_p95": float(np.percentile(updates, 95.0)),
            "updated_voxels_mean": float(np.mean([res.stats["clipmap"]["updated_voxels"] for res in timed])),
            "still_frame_skipped": still.skipped, "clipmap_mb": block["structure_bytes"] / 2 ** 20}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, a couple of minutes")
    add_scene_options(ap)
    ap.set_defaults(scene="sponza", size=None)  # --size: one image size for every configuration
    args = ap.parse_args()
    from vbct.measurement_schema import document
    from vbct.outputs import save_json, save_text
    from vbct.progress import bar, configure_logging

    configure_logging()
    scene = load_scene(args.scene, args.assets)
    if args.quick:
        configs, moves = [(160, 90, 32, 6), (160, 90, 64, 6)], 4
    else:
        configs, moves = [(320, 180, 64, 6), (1280, 720, 128, 6), (1280, 720, 256, 6)], 4
    if args.size is not None:
        configs = [(*args.size, n, levels) for _w, _h, n, levels in configs]
    rows = []
    with Session() as session:
        for w, h, n, levels, mode in bar([(*c, m) for c in configs for m in ("incremental", "full")],
                                         desc="clipmap bench", unit="config"):
            rows.append(run_config(session, scene, w, h, n, levels, mode, moves))
        gl, clock = session.gl, session.clock
    ratios = []
    for inc, full in zip(rows[0::2], rows[1::2], strict=True):
        ratios.append({"voxels": inc["voxels"], "size": inc["size"],
                       "incremental_update_ms": inc["update_ms_mean"], "full_update_ms": full["update_ms_mean"],
                       "ratio": inc["update_ms_mean"] / max(full["update_ms_mean"], 1e-9)})
    out = document("clipmap_bench", scene.name, gl, clock, moves_per_config=moves, runs=rows, update_ratio=ratios,
                   thesis_table_5_4=THESIS)
    results = Path(__file__).resolve().parent / "results"
    stem = "clipmap_quick" if args.quick else "clipmap_full"
    save_json(results / f"{stem}.json", out)
    md = [f"# Clipmap benchmark ({'quick' if args.quick else 'full'}), {scene.name}, {gl['renderer']}", "",
          f"Clock: {clock}.", "",
          "One-voxel camera move per frame (time frozen), mean over the moves. Update = voxelize + resolve + "
          "inject + filter + borders (the sampling atlas copy).", "",
          "| mode | N^3 x L | size | update ms | voxelize | resolve | inject | filter | borders | conetrace | "
          "frame ms | updated voxels | clipmap MB |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        p, m = r["measurement"]["passes"], r["measurement"]
        md.append(f"| {r['mode']} | {r['voxels']}^3 x{r['levels']} | {r['size']} | {r['update_ms_mean']:.1f} | "
                  + " | ".join(f"{p[k]['mean'] if k in p else 0.0:.1f}" for k in (*STRUCTURE_PASSES, "conetrace"))
                  + f" | {m['frame_ms']['mean']:.1f} | {r['updated_voxels_mean']:.0f} | {r['clipmap_mb']:.0f} |")
    md += ["", "| N^3 | size | incremental update ms | full rebuild ms | ratio (target <= 10 %) |",
           "|---|---|---|---|---|"]
    for q in ratios:
        md.append(f"| {q['voxels']}^3 | {q['size']} | {q['incremental_update_ms']:.1f} | {q['full_update_ms']:.1f} | "
                  f"{100 * q['ratio']:.1f} % |")
    md += ["", "Thesis Table 5.4 (GTX 960m, 1280x720, 128^3 clipmap, full re-voxelization every frame): voxelization "
           "22 ms, pre-processing 90 ms, cone tracing 50 ms, sum 166 ms; Table 5.1: 0.125 s/frame at 128^3, "
           "0.648 s at 256^3; Table 5.5: 100 MB.", ""]
    save_text(results / f"{stem}.md", "\n".join(md))
    log.info("wrote %s.json and .md", results / stem)
    print("\n".join(md))


if __name__ == "__main__":
    main()
