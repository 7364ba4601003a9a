"""``vbct bench``: the headless benchmark. Per structure and lattice size, measured by the one harness
(vbct.harness: compile frame, build frame reported as ``build``, warm-up frames, timed frames) under a
scenario (still, camera, objects, both): build frame ms, per-pass and frame median and p95 ms, GPU memory
per group from the real resources, and code size. Writes ``bench.json`` (the measurement schema) and
``bench.md``.

Timings are whatever clock the ``Gpu`` uses (``finish+perf_counter`` on llvmpipe, 64-bit GL timer queries
on GPUs); the output says which.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from vbct.errors import VbctError
from vbct.outputs import save_json, save_text
from vbct.paths import shader_dir

log = logging.getLogger(__name__)
MIB = 1024 * 1024
_PACKAGE = Path(__file__).resolve().parent
# Files every structure shares (voxelizer, injection, cone tracer) -- counted once, separately.
SHARED_CODE = ("vbct/passes/voxelize.py", "vbct/passes/conetrace.py", "vbct/structures/base.py",
               "vbct/structures/lattice.py", "shaders/common/voxel_weight.glsl",
               "shaders/voxelize.geom", "shaders/voxelize.frag", "shaders/voxel_resolve.comp",
               "shaders/voxel_inject.comp", "shaders/voxel_clear.comp", "shaders/conetrace.glsl",
               "shaders/conetrace.frag", "shaders/common/voxel_lattice.glsl",
               "shaders/common/voxel_accumulators.glsl")
# --quick: a small sweep in well under a minute on llvmpipe.
QUICK = {"size": (160, 90), "voxels": [32], "frames": 3, "warmup": 1}


def structure_names() -> list[str]:
    """Every registered structure (built or not)."""
    from vbct.structures import names

    return names()


def structure_files(name: str) -> list[Path]:
    """The structure's own Python and GLSL files, as its registry entry lists them."""
    from vbct.structures import spec

    return [f for f in spec(name).sources() if f.is_file()]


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


def code_size(name: str) -> dict[str, Any]:
    files = structure_files(name) if name != "shared" else [p for p in map(_resolve, SHARED_CODE) if p.is_file()]
    py = [_lines(f) for f in files if f.suffix == ".py"]
    glsl = [_lines(f) for f in files if f.suffix != ".py"]
    return {"files": [_display(f) for f in files],
            "python_lines": sum(a for a, _ in py), "python_code_lines": sum(b for _, b in py),
            "glsl_lines": sum(a for a, _ in glsl), "glsl_code_lines": sum(b for _, b in glsl)}


def bench_one(session: Any, scene: Any, structure: str, voxels: int, size: tuple[int, int], plan: Any,
              memory_budget: int | None = None, preset: str = "reference", **changes: Any) -> dict:
    """One configuration through the harness: its row of bench.json (``changes``: further RenderSettings,
    e.g. ``materials``, ``ssaa``)."""
    from vbct.settings import RenderSettings

    settings = RenderSettings.create(structure, width=size[0], height=size[1], voxels=voxels,
                                     memory_budget=memory_budget, preset=preset, **changes)
    m = session.run(scene, settings, plan)
    return {"structure": structure, "voxels": voxels, "size": list(size), **changes, "preset": preset,
            "settings": {"gi_scale": settings.trace.gi_scale, "temporal": settings.trace.temporal,
                         "cones": settings.trace.cones}, "measurement": m.as_dict()}


def _pass_cell(passes: dict[str, dict[str, float]]) -> str:
    return ", ".join(f"{k} {v['median']:.1f}/{v['p95']:.1f}" for k, v in passes.items())


def markdown(report: dict[str, Any]) -> str:
    m0 = next((r["measurement"] for r in report["runs"] if "measurement" in r), None)
    how = (f"{m0['frames']} timed frames, scenario `{m0['scenario']}` (camera moves: {m0['camera_moves']}, "
           f"objects move: {m0['objects_move']}), after a compile frame, the build frame and {m0['warmup']} "
           "warm-up frame(s)" if m0 else "no configuration ran")
    out = [f"# vbct bench: {report['scene']} ({report['gl']['renderer']})", "",
           f"Clock: `{report['clock']}`. {how} (vbct.harness). Frame and pass times: median / p95 ms.", "",
           "| structure | voxels | preset | build frame ms | frame ms (median / p95) | structure MiB | total MiB | "
           "passes (median / p95 ms) |", "|---|---|---|---|---|---|---|---|"]
    for r in report["runs"]:
        if "measurement" not in r:
            out.append(f"| {r['structure']} | {r['voxels']} | | absent | | | | {r['absent']} |")
            continue
        m = r["measurement"]
        out.append(f"| {r['structure']} | {r['voxels']} | {r.get('preset', '')} | {m['build']['frame_ms']:.1f} | "
                   f"{m['frame_ms']['median']:.1f} / {m['frame_ms']['p95']:.1f} | {m['structure_bytes'] / MIB:.1f} | "
                   f"{m['memory_total_bytes'] / MIB:.1f} | {_pass_cell(m['passes'])} |")
    out += ["", "## Code size (lines; code lines exclude blanks and comments)", "",
            "| part | Python | GLSL | files |", "|---|---|---|---|"]
    for name, c in report["code_size"].items():
        out.append(f"| {name} | {c['python_lines']} ({c['python_code_lines']}) | {c['glsl_lines']} "
                   f"({c['glsl_code_lines']}) | {', '.join(c['files'])} |")
    return "\n".join(out) + "\n"


def add_bench_parser(sub: Any) -> None:
    from vbct.argtypes import (
        add_memory_budget_option,
        choice_item,
        int_item,
        list_type,
    )
    from vbct.command_options import add_measure_options, add_preset_option, add_scene_options

    b = sub.add_parser("bench", help="headless benchmark: per-pass ms, memory and code size per structure")
    add_scene_options(b, size=(640, 360))
    b.add_argument("--structures", type=list_type("--structures", choice_item(structure_names(), "structure")),
                   default=None, metavar="LIST", help="comma list (default: every registered structure)")
    b.add_argument("--voxels", type=list_type("--voxels", int_item(8, 1024)), default=None, metavar="LIST",
                   help="comma list of lattice sizes (default 64,128)")
    add_measure_options(b, frames=5, warmup=1, scenario="both")
    b.add_argument("--quick", action="store_true",
                   help=f"a small sweep in under a minute: {QUICK['size'][0]}x{QUICK['size'][1]}, voxels "
                        f"{QUICK['voxels'][0]}, {QUICK['frames']} frames (options given explicitly still apply)")
    b.add_argument("--out", default="bench/results/bench", metavar="DIR", help="folder for bench.json / bench.md")
    add_memory_budget_option(b)
    from vbct.render_options import add_settings_options

    add_settings_options(b)  # --materials, --ssaa: what a faithful comparison renders, timed here too
    add_preset_option(b)
    b.set_defaults(func=run_bench, size=None, frames=None, warmup=None)  # resolved by --quick or DEFAULTS


DEFAULTS = {"size": (640, 360), "voxels": [64, 128], "frames": 5, "warmup": 1}


def _apply_quick(args: argparse.Namespace) -> None:
    """Options not given take --quick's values, else the defaults."""
    for key, value in (QUICK if args.quick else DEFAULTS).items():
        if getattr(args, key, None) is None:
            setattr(args, key, value)


def run_bench(args: argparse.Namespace) -> int:
    from vbct.harness import Plan, Session, motion
    from vbct.measurement_schema import document
    from vbct.presets import default_preset
    from vbct.progress import bar
    from vbct.scenes import load_scene
    from vbct.structures import available_structures

    _apply_quick(args)
    structures = args.structures or structure_names()
    built = set(available_structures())
    if not built & set(structures):
        raise VbctError(f"--structures {','.join(structures)}: none of them is built in this version")
    scene = load_scene(args.scene, args.assets)
    plan = Plan(args.scenario, args.frames, args.warmup)
    motion(scene, plan.scenario)  # a scenario the scene cannot play is an error before any work
    configs = [(s, n) for s in structures for n in args.voxels]
    from vbct.render_options import settings_given
    from vbct.settings import RenderSettings

    changes = settings_given(args)
    RenderSettings.create(width=args.size[0], height=args.size[1], **changes)  # refused before any work
    runs = []
    with Session() as session:
        preset = args.preset or default_preset(session.gpu.caps)
        for structure, n in bar(configs, desc="bench", unit="config"):
            if structure not in built:
                runs.append({"structure": structure, "voxels": n, "absent": "not built in this version"})
                continue
            run = bench_one(session, scene, structure, n, tuple(args.size), plan, args.memory_budget, preset,
                            **changes)
            m = run["measurement"]
            log.info("%s %d^3: build frame %.0f ms, frame %.0f ms (p95 %.0f), %.1f MiB", structure, n,
                     m["build"]["frame_ms"], m["frame_ms"]["median"], m["frame_ms"]["p95"],
                     m["structure_bytes"] / MIB)
            runs.append(run)
        report = document("bench", scene.name, session.gl, session.clock, size=list(args.size),
                          quick=bool(args.quick), runs=runs,
                          code_size={name: code_size(name) for name in [*structures, "shared"]})
    out = Path(args.out)
    md = markdown(report)
    save_json(out / "bench.json", report)
    save_text(out / "bench.md", md)
    print(md)
    print(f"wrote {out / 'bench.json'}, {out / 'bench.md'}")
    return 0
