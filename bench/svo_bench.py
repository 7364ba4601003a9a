"""SVO benchmark: the static build's pass breakdown beside the thesis' Table 5.2, and SVO vs dense cone-trace
pass times at the same leaf resolution (both SVO traversals). Writes JSON + Markdown into bench/results/.

    python bench/svo_bench.py            # sponza (if ../shared/scenes has it, else atrium) at 128^3 and 256^3
    python bench/svo_bench.py --quick    # atrium at 64^3, small image: a minute on llvmpipe

Build times are those of a second, warm build on the same renderer (llvmpipe JIT-compiles every shader at
its first dispatch, which would otherwise dominate); trace times are medians over steady frames. The clock is
the renderer's (glFinish + perf_counter on llvmpipe, GL timer queries on GPUs).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vbct.renderer import Renderer, RenderSettings  # noqa: E402
from vbct.structures.svo import THESIS_PASSES  # noqa: E402

# Thesis Table 5.2 (Sponza, 512^3, static pass, ms).
THESIS_MS = {"svo_voxel_list": 4.392, "svo_octree": 2367.21, "svo_neighbours": 26.67, "svo_inject": 3.05,
             "svo_radiance_filter": 10.1, "svo_mipmap_insert": 26.15, "svo_mipmap_filter": 71.1}
THESIS_TRACE_MS = 213.07  # "Render image", Table 5.3


def load(name: str) -> Any:
    from vbct.scenes import load_scene

    return load_scene(name)


def pick_scene(quick: bool, name: str | None) -> str:
    if name:
        return name
    if quick:
        return "atrium"
    from vbct.scenes import scene_names

    return "sponza" if "sponza" in scene_names() else "atrium"


def run_case(scene_name: str, voxels: int, size: tuple[int, int], frames: int) -> dict[str, Any]:
    out: dict[str, Any] = {"voxels": voxels}
    scene = load(scene_name)
    trace: dict[str, float] = {}
    for structure, traversal in (("dense", "cached"), ("svo", "cached"), ("svo", "topdown")):
        settings = RenderSettings.create(width=size[0], height=size[1], structure=structure, voxels=voxels,
                                  svo_traversal=traversal)
        with Renderer(scene, settings) as r:
            first = r.render(0.0)
            if structure == "svo" and traversal == "cached":
                r.structure.built_time = None  # a second, warm build: compile time excluded
                rebuilt = r.render(0.0)
                out["build_ms"] = {k: round(rebuilt.passes.get(k, 0.0), 2) for k in THESIS_PASSES}
                out["first_build_ms"] = {k: round(first.passes.get(k, 0.0), 2) for k in THESIS_PASSES}
                st = rebuilt.stats["svo"]
                out["stats"] = {k: st[k] for k in ("depth", "occupied_per_level", "nodes_per_level", "node_count",
                                                   "bricks", "fragments", "fragment_lists", "memory_bytes")}
                out["clock"] = rebuilt.clock
            if structure == "dense":
                out["dense_memory_bytes"] = first.memory_bytes.get("dense", 0)
            times = [r.render(0.0).passes["conetrace"] for _ in range(frames)]
            key = structure if structure == "dense" else f"svo_{traversal}"
            trace[key] = round(statistics.median(times), 2)
    out["conetrace_ms"] = trace
    out["svo_over_dense"] = {k: round(trace[k] / trace["dense"], 3) for k in ("svo_cached", "svo_topdown")}
    return out


def markdown(result: dict[str, Any]) -> str:
    lines = [f"# SVO benchmark ({result['scene']}, {result['size'][0]}x{result['size'][1]}, {result['renderer']})",
             "", f"Clock: {result['cases'][0].get('clock', '?')}. Build = second (warm) static build; the first "
             "includes llvmpipe's shader JIT.", ""]
    for case in result["cases"]:
        n = case["voxels"]
        st = case["stats"]
        mem = st["memory_bytes"]
        lines += [f"## {n}^3 (depth {st['depth']})", "",
                  f"| pass | this ({n}^3) ms | first build ms | thesis (512^3, GTX) ms |", "|---|---:|---:|---:|"]
        for k, label in THESIS_PASSES.items():
            lines.append(f"| {label} (`{k}`) | {case['build_ms'][k]} | {case['first_build_ms'][k]} | {THESIS_MS[k]} |")
        total = round(sum(case["build_ms"].values()), 2)
        lines.append(f"| Sum | {total} | {round(sum(case['first_build_ms'].values()), 2)} | 2508.672 |")
        ct = case["conetrace_ms"]
        lines += ["", "| cone trace pass | ms | vs dense |", "|---|---:|---:|",
                  f"| dense {n}^3 | {ct['dense']} | 1.0 |",
                  f"| SVO cached | {ct['svo_cached']} | {case['svo_over_dense']['svo_cached']} |",
                  f"| SVO topdown (thesis) | {ct['svo_topdown']} | {case['svo_over_dense']['svo_topdown']} |",
                  f"| thesis render image (512^3) | {THESIS_TRACE_MS} | |", "",
                  f"Nodes {st['node_count']:,} (occupied per level {st['occupied_per_level']}), bricks "
                  f"{st['bricks']:,}, fragments {st['fragments']:,} in {st['fragment_lists']} list(s).", "",
                  f"Memory: node pool {mem['node_pool'] / 2**20:.2f} MiB, brick pool {mem['brick_pool'] / 2**20:.2f} "
                  f"MiB, fragment list {mem['fragment_list'] / 2**20:.2f} MiB, other {mem['other'] / 2**20:.2f} MiB "
                  f"(dense {n}^3 total: {case['dense_memory_bytes'] / 2**20:.2f} MiB).", ""]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="atrium, 64^3, 320x180, 3 frames")
    ap.add_argument("--scene", default=None)
    ap.add_argument("--voxels", type=int, nargs="*", default=None)
    ap.add_argument("--size", default=None, help="WxH")
    ap.add_argument("--frames", type=int, default=None)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results"))
    args = ap.parse_args(argv)
    scene = pick_scene(args.quick, args.scene)
    voxels = args.voxels or ([64] if args.quick else [128, 256])
    size = tuple(int(x) for x in (args.size or ("320x180" if args.quick else "640x360")).split("x"))
    frames = args.frames or (3 if args.quick else 5)
    from vbct.gl import Gpu

    gpu = Gpu.create()
    renderer = gpu.caps.renderer
    gpu.release()
    gpu.ctx.release()
    cases = [run_case(scene, n, size, frames) for n in voxels]  # type: ignore[arg-type]
    result = {"scene": scene, "size": list(size), "renderer": renderer, "quick": args.quick, "cases": cases,
              "thesis_static_ms": THESIS_MS, "thesis_render_ms": THESIS_TRACE_MS}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = "svo_bench_quick" if args.quick else "svo_bench"
    (out / f"{stem}.json").write_text(json.dumps(result, indent=2) + "\n")
    md = markdown(result)
    (out / f"{stem}.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
