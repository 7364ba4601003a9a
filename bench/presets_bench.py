"""Frame time of the presets, interleaved: every pose of the harness's scenario is rendered by each preset's
renderer in turn, so a machine whose load changes while it runs (llvmpipe shares its cores) slows every preset
alike. Same warm-up rule as vbct.harness (compile frame, build frame, warm-up frames, then timed frames).

    python bench/presets_bench.py [--scene sponza] [--size 640x360] [--voxels 64] [--frames 20]

Writes bench/results/presets_<scene>.{json,md}: median / p95 of frame_ms and of each pass, per preset.
"""

from __future__ import annotations

import argparse
import os
from contextlib import ExitStack
from pathlib import Path

from vbct.argtypes import image_size
from vbct.harness import Plan, Session, poses, summarize
from vbct.outputs import save_json, save_text
from vbct.scenes import load_scene
from vbct.settings import RenderSettings


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="sponza")
    ap.add_argument("--size", type=image_size, default=(640, 360))
    ap.add_argument("--voxels", type=int, default=64)
    ap.add_argument("--structure", default="dense")
    ap.add_argument("--presets", default="interactive,reference")
    ap.add_argument("--scenario", default="both")
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    scene = load_scene(args.scene)
    plan = Plan(args.scenario, args.frames, args.warmup)
    presets = args.presets.split(",")
    times: dict[str, list[dict[str, float]]] = {p: [] for p in presets}
    load = [os.getloadavg()[0]]
    with Session() as session, ExitStack() as stack:
        renderers = {}
        for p in presets:
            s = RenderSettings.create(args.structure, width=args.size[0], height=args.size[1], voxels=args.voxels,
                                      preset=p)
            renderers[p] = stack.enter_context(session.renderer(scene, s))[0]
        results: dict[str, list] = {p: [] for p in presets}
        for i, pose in enumerate(poses(scene, plan)):
            for p, r in renderers.items():
                res = r.render(pose.time, camera=pose.camera, readback=False)
                if i > plan.warmup:  # frame 0 builds, then the warm-up frames
                    results[p].append(res)
        session.gpu.clock.flush()  # a GPU clock's times arrive frames later (vbct.pass_clock)
        for p, done in results.items():
            times[p] = [{"frame": res.frame_ms, **res.passes} for res in done]
        load.append(os.getloadavg()[0])
        gl = session.gl["renderer"]
    rows = {}
    for p, frames in times.items():
        names = sorted({k for f in frames for k in f}, key=lambda k: (k != "frame", k))
        rows[p] = {k: summarize(f.get(k, 0.0) for f in frames) for k in names}
    md = [f"# Preset frame times: {scene.name} {args.size[0]}x{args.size[1]}, {args.structure} {args.voxels}^3, "
          f"scenario `{args.scenario}` ({gl})", "",
          f"{args.frames} timed frames per preset, interleaved pose by pose; 1-minute load average "
          f"{load[0]:.1f} at the start, {load[1]:.1f} at the end (2 cores shared). Median / p95 ms.", "",
          "| preset | frame ms (median / p95) | passes (median / p95 ms) |", "|---|---|---|"]
    for p, r in rows.items():
        passes = ", ".join(f"{k} {v['median']:.0f}/{v['p95']:.0f}" for k, v in r.items() if k != "frame")
        md.append(f"| {p} | {r['frame']['median']:.0f} / {r['frame']['p95']:.0f} | {passes} |")
    out = Path(args.out or f"bench/results/presets_{scene.name}")
    save_json(out.with_suffix(".json"), {"scene": scene.name, "gl": gl, "size": list(args.size),
                                         "load_average": load, "presets": rows})
    save_text(out.with_suffix(".md"), "\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
