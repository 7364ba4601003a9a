"""Cone-trace cost of the dense voxel models (issue 11: directional / isotropic <= 1.6 at the same N): Sponza
640x360, dense 128^3, the same tracer settings (step, LOD rule, cones) for every model, still camera; the
models are timed in turn, ``--rounds`` times over, so load on a shared machine hits all of them alike.

    python bench/voxel_model_cost.py [--scene sponza] [--voxels 128] [--size 640x360] [--rounds 2]

Prints, per model, the median conetrace pass ms of each round and the ratio to isotropic (the harness:
compile frame, build frame, one warm-up frame, then the timed frames; the clock is the Gpu's).
``--interleave``: all models' renderers built side by side on one Gpu (each compiled and built first), then
``--frames`` still frames rendered model after model, so each frame's ratio compares timings seconds apart:
the median of the per-frame ratios (a shared machine's load changes by 2x within minutes).
"""

from __future__ import annotations

import argparse
import contextlib
import statistics

from vbct.harness import Plan, Session
from vbct.scenes import load_scene
from vbct.settings import RenderSettings

MODELS = ("isotropic", "crassin", "directional")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="sponza")
    p.add_argument("--voxels", type=int, default=128)
    p.add_argument("--size", default="640x360")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--frames", type=int, default=3)
    p.add_argument("--models", default=",".join(MODELS), help="comma list (crassin is ~6x slower)")
    p.add_argument("--interleave", action="store_true")
    args = p.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    scene = load_scene(args.scene)
    session = Session()
    models = args.models.split(",")
    if args.interleave:
        interleaved(session, scene, models, width, height, args.voxels, args.frames)
        return
    times: dict[str, list[float]] = {m: [] for m in models}
    for _ in range(args.rounds):
        for model in models:
            s = RenderSettings.create("dense", width=width, height=height, voxels=args.voxels, voxel_model=model)
            m = session.run(scene, s, Plan(scenario="still", frames=args.frames, warmup=1))
            times[model].append(m.timed.passes()["conetrace"]["median"])
            print(f"{model:12s} conetrace {times[model][-1]:9.1f} ms  frame {m.frame_ms:9.1f} ms", flush=True)
    base = statistics.median(times["isotropic"]) if "isotropic" in times else float("nan")
    print(f"{args.scene} {width}x{height} dense {args.voxels}^3 on {session.gl['renderer']}, clock {session.clock}")
    for model in models:
        t = statistics.median(times[model])
        print(f"  {model:12s} conetrace median {t:9.1f} ms  ratio to isotropic {t / base:5.2f}")
    session.release()



def interleaved(session: Session, scene: object, models: list[str], width: int, height: int, voxels: int,
                frames: int) -> None:
    with contextlib.ExitStack() as stack:
        renderers = {}
        for model in models:
            s = RenderSettings.create("dense", width=width, height=height, voxels=voxels, voxel_model=model)
            r, _, _ = stack.enter_context(session.renderer(scene, s))
            r.render(0.0)  # build frame
            r.render(0.0)  # warm-up
            renderers[model] = r
        times: dict[str, list[float]] = {m: [] for m in models}
        for _ in range(frames):
            results = {model: r.render(0.0) for model, r in renderers.items()}
            session.gpu.clock.flush()  # a GPU clock's times arrive frames later (vbct.pass_clock)
            for model, res in results.items():
                times[model].append(res.passes["conetrace"])
            print("  ".join(f"{m} {times[m][-1]:8.1f} ms" for m in models), flush=True)
        for model in models:
            ratios = [t / b for t, b in zip(times[model], times[models[0]], strict=True)]
            print(f"  {model:12s} conetrace median {statistics.median(times[model]):9.1f} ms  per-frame ratio to "
                  f"{models[0]}: median {statistics.median(ratios):5.2f} "
                  f"(min {min(ratios):.2f}, max {max(ratios):.2f})")
    session.release()


if __name__ == "__main__":
    main()
