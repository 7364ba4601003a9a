"""``vbct bench``: the headless benchmark. Per structure and lattice size: build time (first frame), steady
per-pass ms over a scripted camera path (or a still camera), frame ms, GPU memory per group from the real
resources, and code size. Writes JSON + Markdown (and prints the table).

Timings are whatever clock the renderer uses (``finish+perf_counter`` on llvmpipe, 64-bit GL timer
queries on GPUs); the output says which.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from vbct.errors import VbctError
from vbct.outputs import save_text
from vbct.paths import shader_dir

MIB = 1024 * 1024
_PACKAGE = Path(__file__).resolve().parent
# Files every structure shares (voxelizer, injection, cone tracer) -- counted once, separately.
SHARED_CODE = ("vbct/passes/voxelize.py", "vbct/passes/conetrace.py", "vbct/structures/base.py",
               "shaders/voxelize.geom", "shaders/voxelize.frag", "shaders/voxel_resolve.comp",
               "shaders/voxel_inject.comp", "shaders/voxel_clear.comp", "shaders/conetrace.glsl",
               "shaders/conetrace.frag", "shaders/common/voxel_lattice.glsl",
               "shaders/common/voxel_accumulators.glsl")


def _lines(path: Path) -> tuple[int, int]:
    """(all lines, code lines: not blank, not only a comment)."""
    text = path.read_text().splitlines()
    comment = "#" if path.suffix == ".py" else "//"
    code = [ln for ln in text if ln.strip() and not ln.strip().startswith(comment)]
    return len(text), len(code)


def _display(path: Path) -> str:
    for root in (_PACKAGE.parent, shader_dir().parent):
        if path.is_relative_to(root):
            return str(path.relative_to(root))
    return path.name


def _resolve(rel: str) -> Path:
    if rel.startswith("shaders/"):
        return shader_dir() / rel.removeprefix("shaders/")
    return _PACKAGE.parent / rel


def structure_files(name: str) -> list[Path]:
    """The structure's own files, as its registry entry lists them."""
    from vbct.structures import spec

    return [f for f in spec(name).sources() if f.is_file()]


def code_size(name: str) -> dict[str, Any]:
    files = structure_files(name) if name != "shared" else [p for p in map(_resolve, SHARED_CODE) if p.is_file()]
    py = [_lines(f) for f in files if f.suffix == ".py"]
    glsl = [_lines(f) for f in files if f.suffix != ".py"]
    return {"files": [_display(f) for f in files],
            "python_lines": sum(a for a, _ in py), "python_code_lines": sum(b for _, b in py),
            "glsl_lines": sum(a for a, _ in glsl), "glsl_code_lines": sum(b for _, b in glsl)}


def _progress(msg: str) -> None:
    sys.stderr.write(msg + "\n")
    sys.stderr.flush()


def bench_one(scene: Any, structure: str, voxels: int, size: tuple[int, int], frames: int, follow_path: bool,
              extra: dict[str, Any]) -> dict[str, Any]:
    from vbct.renderer import Renderer, RenderSettings

    settings = RenderSettings.create(width=size[0], height=size[1], structure=structure, voxels=voxels, **extra)
    t0 = time.perf_counter()
    with Renderer(scene, settings) as r:
        setup_ms = (time.perf_counter() - t0) * 1000
        path = scene.camera_path if follow_path else None
        duration = path.duration if path is not None else 0.0

        def camera(i: int) -> tuple[float, Any]:
            if path is None:
                return 0.0, scene.camera
            t = path.keys[0].time + duration * i / max(frames, 1)
            return t, path.at(t, scene.camera)

        t, cam = camera(0)
        first = r.render(time=t, camera=cam)  # builds the structure (and JIT-compiles the shaders)
        results = []
        for i in range(frames):
            t, cam = camera(i)
            results.append(r.render(time=t, camera=cam))
        names = sorted({n for res in results for n in res.passes})
        passes = {n: statistics.median([res.passes.get(n, 0.0) for res in results]) for n in names}
        ran = {n: sum(n in res.passes for res in results) for n in names}
        return {"structure": structure, "voxels": voxels, "size": list(size), "frames": frames,
                "camera_path": path is not None, "clock": first.clock, "setup_ms": round(setup_ms, 2),
                "first_frame_ms": round(first.frame_ms, 2), "first_frame_passes": first.passes,
                "frame_ms_median": round(statistics.median(r_.frame_ms for r_ in results), 2),
                "frame_ms_mean": round(statistics.fmean(r_.frame_ms for r_ in results), 2),
                "passes_median_ms": {k: round(v, 3) for k, v in passes.items()}, "pass_ran_frames": ran,
                "memory_bytes": first.memory_bytes, "structure_memory_bytes": first.memory_bytes.get(structure, 0),
                "stats": results[-1].stats.get(structure, {})}


def markdown(report: dict[str, Any]) -> str:
    rows = report["runs"]
    out = [f"# vbct bench: {report['scene']} ({report['gl']['renderer']})", "",
           f"Clock: `{report['clock']}`. Frame and pass times are medians over {report['frames']} frames "
           f"{'along the camera path' if report['camera_path'] else 'with a still camera'}, after one build frame.",
           "", "| structure | voxels | build frame ms | frame ms | structure MiB | total MiB | passes (median ms) |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        if r.get("absent"):
            out.append(f"| {r['structure']} | {r['voxels']} | absent | | | | {r['absent']} |")
            continue
        passes = ", ".join(f"{k} {v:.1f}" for k, v in r["passes_median_ms"].items())
        total = sum(r["memory_bytes"].values()) / MIB
        out.append(f"| {r['structure']} | {r['voxels']} | {r['first_frame_ms']:.1f} | {r['frame_ms_median']:.1f} | "
                   f"{r['structure_memory_bytes'] / MIB:.1f} | {total:.1f} | {passes} |")
    out += ["", "## Code size (lines; code lines exclude blanks and comments)", "",
            "| part | Python | GLSL | files |", "|---|---|---|---|"]
    for name, c in report["code_size"].items():
        out.append(f"| {name} | {c['python_lines']} ({c['python_code_lines']}) | {c['glsl_lines']} "
                   f"({c['glsl_code_lines']}) | {', '.join(c['files'])} |")
    return "\n".join(out) + "\n"


def add_bench_parser(sub: Any, scene_default: str) -> None:
    from vbct.argtypes import add_memory_budget_option, image_size, positive_int

    b = sub.add_parser("bench", help="headless benchmark: per-pass ms, memory and code size per structure")
    b.add_argument("--scene", default=scene_default)
    b.add_argument("--assets", metavar="DIR")
    b.add_argument("--structures", default="dense,clipmap,svo", metavar="LIST")
    b.add_argument("--voxels", default="64,128", metavar="LIST")
    b.add_argument("--size", type=image_size, default=(640, 360), metavar="WxH")
    b.add_argument("--frames", type=positive_int, default=5, metavar="N", help="timed frames after the build frame")
    b.add_argument("--still", action="store_true", help="keep the camera still (default: follow the scene's path)")
    b.add_argument("--out", default="bench/results/bench", metavar="DIR", help="folder for bench.json / bench.md")
    add_memory_budget_option(b)
    b.set_defaults(func=run_bench)


def run_bench(args: argparse.Namespace) -> int:
    from vbct.gl import Gpu
    from vbct.scenes import load_scene
    from vbct.structures import available_structures, names

    structures = [s.strip() for s in args.structures.split(",") if s.strip()]
    unknown = [s for s in structures if s not in names()]
    if unknown:
        raise VbctError(f"--structures: unknown {', '.join(unknown)} (choose from {', '.join(names())})")
    try:
        voxel_sizes = [int(v) for v in args.voxels.split(",")]
    except ValueError:
        raise VbctError(f"--voxels {args.voxels}: use a comma list of whole numbers, e.g. 64,128") from None
    if args.frames < 1:
        raise VbctError("--frames must be >= 1")
    scene = load_scene(args.scene, args.assets)
    budget = args.memory_budget  # AUTO_BUDGET (driver default) is resolved by each Renderer
    built = available_structures()
    follow = not args.still and scene.camera_path is not None
    runs = []
    total = len(structures) * len(voxel_sizes)
    for k, (structure, n) in enumerate([(s, n) for s in structures for n in voxel_sizes], start=1):
        _progress(f"[{k}/{total}] {structure} {n}^3 at {args.size[0]}x{args.size[1]} ...")
        if structure not in built:
            runs.append({"structure": structure, "voxels": n, "absent": "not built in this version"})
            continue
        run = bench_one(scene, structure, n, tuple(args.size), args.frames, follow, {"memory_budget": budget})
        _progress(f"    build frame {run['first_frame_ms']:.0f} ms, frame {run['frame_ms_median']:.0f} ms, "
                  f"{run['structure_memory_bytes'] / MIB:.1f} MiB")
        runs.append(run)
    gpu = Gpu.create()
    caps = gpu.caps
    gpu.release()
    gpu.ctx.release()
    report = {"scene": scene.name, "gl": {"renderer": caps.renderer, "version": caps.version},
              "clock": next((r["clock"] for r in runs if "clock" in r), "finish+perf_counter"),
              "frames": args.frames, "camera_path": follow, "runs": runs,
              "code_size": {name: code_size(name) for name in [*structures, "shared"]}}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    md = markdown(report)
    save_text(out / "bench.json", json.dumps(report, indent=2))
    save_text(out / "bench.md", md)
    print(md)
    print(f"wrote {out / 'bench.json'}, {out / 'bench.md'}")
    return 0
