"""SVO benchmark: the static build's pass breakdown beside the thesis' Table 5.2, and SVO vs dense cone-trace
pass times at the same leaf resolution (the three SVO traversals). Writes JSON (the measurement schema) + Markdown
into bench/results/.

    python bench/svo_bench.py            # sponza (if ../shared/scenes has it, else atrium) at 128^3 and 256^3
    python bench/svo_bench.py --quick    # atrium at 64^3, small image: a minute on llvmpipe

Measured by the harness (vbct.harness): shaders compiled by a compile frame first, so the build frame is the
build alone; trace times are the median (and p95) over the timed frames of a still camera. The clock is the
Gpu's (glFinish + perf_counter on llvmpipe, GL timer queries on GPUs).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vbct.argtypes import int_item, list_type, positive_int  # noqa: E402
from vbct.command_options import add_scene_options  # noqa: E402
from vbct.harness import Plan, Session  # noqa: E402
from vbct.measurement_schema import document  # noqa: E402
from vbct.outputs import save_json, save_text  # noqa: E402
from vbct.settings import RenderSettings  # noqa: E402
from vbct.structures.svo import THESIS_PASSES  # noqa: E402

# Thesis Table 5.2 (Sponza, 512^3, static pass, ms).
THESIS_MS = {"svo_voxel_list": 4.392, "svo_octree": 2367.21, "svo_neighbours": 26.67, "svo_inject": 3.05,
             "svo_radiance_filter": 10.1, "svo_mipmap_insert": 26.15, "svo_mipmap_filter": 71.1}
THESIS_TRACE_MS = 213.07  # "Render image", Table 5.3


def pick_scene(quick: bool, name: str | None) -> str:
    if name:
        return name
    if quick:
        return "atrium"
    from vbct.scenes import scene_names

    return "sponza" if "sponza" in scene_names() else "atrium"


def run_case(session: Session, scene: Any, voxels: int, size: tuple[int, int], frames: int) -> dict[str, Any]:
    out: dict[str, Any] = {"voxels": voxels, "runs": {}}
    trace: dict[str, float] = {}
    for structure, traversal in (("dense", "table"), ("svo", "table"), ("svo", "cached"), ("svo", "topdown")):
        extra = {"svo_traversal": traversal} if structure == "svo" else {}
        settings = RenderSettings.create(structure, width=size[0], height=size[1], voxels=voxels, **extra)
        m = session.run(scene, settings, Plan("still", frames))
        key = structure if structure == "dense" else f"svo_{traversal}"
        block = m.as_dict()
        out["runs"][key] = {"structure": structure, "svo_traversal": traversal, "measurement": block}
        trace[key] = block["passes"]["conetrace"]["median"]
        if key == "svo_table":
            out["build_ms"] = {k: block["build"]["passes"].get(k, 0.0) for k in THESIS_PASSES}
            st = m.last.stats["svo"]
            out["stats"] = {k: st[k] for k in ("depth", "occupied_per_level", "nodes_per_level", "node_count",
                                               "bricks", "fragments", "fragment_lists", "memory_bytes")}
        if key == "dense":
            out["dense_memory_bytes"] = block["structure_bytes"]
    out["conetrace_ms"] = trace
    out["svo_over_dense"] = {k: round(trace[k] / trace["dense"], 3) for k in ("svo_table", "svo_cached", "svo_topdown")}
    return out


def markdown(result: dict[str, Any]) -> str:
    lines = [f"# SVO benchmark ({result['scene']}, {result['size'][0]}x{result['size'][1]}, "
             f"{result['gl']['renderer']})", "",
             f"Clock: {result['clock']}. Build = the build frame (shaders compiled before it, vbct.harness); "
             "cone trace = median of the timed frames.", ""]
    for case in result["cases"]:
        n = case["voxels"]
        st = case["stats"]
        mem = st["memory_bytes"]
        lines += [f"## {n}^3 (depth {st['depth']})", "",
                  f"| pass | this ({n}^3) ms | thesis (512^3, GTX) ms |", "|---|---:|---:|"]
        for k, label in THESIS_PASSES.items():
            lines.append(f"| {label} (`{k}`) | {case['build_ms'][k]:.2f} | {THESIS_MS[k]} |")
        lines.append(f"| Sum | {sum(case['build_ms'].values()):.2f} | 2508.672 |")
        ct = case["conetrace_ms"]
        lines += ["", "| cone trace pass | ms | vs dense |", "|---|---:|---:|",
                  f"| dense {n}^3 | {ct['dense']} | 1.0 |",
                  f"| SVO table (default) | {ct['svo_table']} | {case['svo_over_dense']['svo_table']} |",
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
    add_scene_options(ap, size=(640, 360))
    ap.set_defaults(scene=None, size=None)  # chosen by --quick and the assets present
    ap.add_argument("--voxels", type=list_type("--voxels", int_item(8, 1024)), default=None, metavar="LIST")
    ap.add_argument("--frames", type=positive_int, default=None, metavar="N")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results"))
    args = ap.parse_args(argv)
    from vbct.progress import bar, configure_logging
    from vbct.scenes import load_scene

    configure_logging()
    scene = load_scene(pick_scene(args.quick, args.scene), args.assets)
    voxels = args.voxels or ([64] if args.quick else [128, 256])
    size = args.size or ((320, 180) if args.quick else (640, 360))
    frames = args.frames or (3 if args.quick else 5)
    with Session() as session:
        cases = [run_case(session, scene, n, size, frames) for n in bar(voxels, desc="svo bench", unit="size")]
        result = document("svo_bench", scene.name, session.gl, session.clock, size=list(size), quick=args.quick,
                          cases=cases, thesis_static_ms=THESIS_MS, thesis_render_ms=THESIS_TRACE_MS)
    out = Path(args.out)
    stem = "svo_bench_quick" if args.quick else "svo_bench"
    save_json(out / f"{stem}.json", result)
    md = markdown(result)
    save_text(out / f"{stem}.md", md)
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
