"""Frame rate of `vbct view` as a user sees it: the real window under Xvfb, the HUD on, the camera playing the
scene's path and every object moving, after warm-up; one run per structure. Frame times are the intervals
between the viewer's frames (its --pose-log), so they include input, HUD, present and swap. The viewer's
scene clock advances by at most its --clock-cap (default 0.2 s) a frame; pass --clock-cap 0 for real time.

    xvfb-run -a -s '-screen 0 1280x720x24' python3 bench/viewer_fps.py --scene sponza --out bench/results/viewer_fps

Writes viewer_fps.json and viewer_fps.md into --out. Not a test: the numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from vbct.outputs import save_json, save_text


def run_one(scene: str, structure: str, frames: int, warmup: int, extra: list[str]) -> dict[str, Any]:
    load_before = os.getloadavg()[0]  # the machine is shared: a loaded one makes every frame slower
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "poses.jsonl"
        cmd = [sys.executable, "-m", "vbct.cli", "view", "--scene", scene, "--structure", structure, "--play",
               "--loop", "--no-paused", "--frames", str(frames + warmup + 1), "--pose-log", str(log),
               "--shots", tmp, *extra]
        subprocess.run(cmd, check=True, timeout=3600, env={**os.environ, "VBCT_LOG": "WARNING"})
        poses = [json.loads(line) for line in log.read_text().splitlines()]
    t = np.array([p["t"] for p in poses])
    ms = np.diff(t)[warmup:] * 1000.0  # interval after frame k = frame k+1's time; frame 0 is the build frame
    return {"structure": structure, "size": poses[-1]["size"], "frames": len(ms), "warmup": warmup,
            "frame_ms": {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)),
                         "min": float(ms.min()), "max": float(ms.max())},
            "fps_median": float(1000.0 / np.median(ms)), "hud": poses[-1]["hud"],
            "hud_ms_median": float(np.median([p.get("hud_ms", 0.0) for p in poses[warmup + 1:]])),
            "load_average_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)], "cpus": os.cpu_count()}


def markdown(scene: str, rows: list[dict[str, Any]], extra: list[str]) -> str:
    lines = [f"# vbct view --scene {scene} {' '.join(extra)} (llvmpipe, Xvfb, HUD on, path playing, objects moving)",
             "", "| structure | render size | frames | median ms | p95 ms | median fps | load avg before, after |",
             "|---|---|---:|---:|---:|---:|---|"]
    for r in rows:
        f, load = r["frame_ms"], r["load_average_1min"]
        lines.append(f"| {r['structure']} | {r['size'][0]}x{r['size'][1]} | {r['frames']} | {f['median']:.0f} | "
                     f"{f['p95']:.0f} | {r['fps_median']:.2f} | {load[0]}, {load[1]} ({r['cpus']} CPUs) |")
    return "\n".join(lines) + "\n"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="sponza")
    p.add_argument("--structures", default="dense,svo,clipmap")
    p.add_argument("--frames", type=int, default=6, help="timed frames per structure")
    p.add_argument("--warmup", type=int, default=2, help="frames after the build frame left out")
    p.add_argument("--out", default="bench/results/viewer_fps")
    args, extra = p.parse_known_args()  # anything else goes to `vbct view` (e.g. --size 640x360)
    rows = [run_one(args.scene, s, args.frames, args.warmup, extra) for s in args.structures.split(",")]
    out = Path(args.out)
    save_json(out / "viewer_fps.json", {"scene": args.scene, "view_options": extra, "results": rows})
    save_text(out / "viewer_fps.md", markdown(args.scene, rows, extra))
    print(markdown(args.scene, rows, extra))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
