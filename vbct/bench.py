"""``vbct bench``: the headless benchmark. Per structure and lattice size, measured by the one harness
(vbct.harness: compile frame, build frame reported as ``build``, warm-up frames, timed frames) under a
scenario (still, camera, objects, both): build frame ms, per-pass and frame median and p95 ms, GPU memory
per group from the real resources, and code size. Writes ``bench.json`` (the measurement schema) and
``bench.md``.

Timings are whatever clock the ``Gpu`` uses (``finish+perf_counter`` on llvmpipe, double-buffered 64-bit GL
timer queries on GPUs: vbct.pass_clock); the output says which. Beside the runs: the thesis's tables with ours
(vbct.thesis), the interactive preset's frame budget and the issue's targets (vbct.bench_budget); bench.md:
vbct.bench_md. ``--configs svo:512,clipmap:128`` names configurations one by one (bench/gpu.sh); a
configuration over the memory budget is listed as skipped and the others still run.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from vbct.errors import MemoryBudgetError, VbctError
from vbct.outputs import save_json, save_text
from vbct.paths import shader_dir

log = logging.getLogger(__name__)
MIB = 1024 * 1024
_PACKAGE = Path(__file__).resolve().parent
# Files every structure shares (voxelizer, injection, cone tracer) -- counted once, separately.
SHARED_CODE = ("vbct/passes/voxelize.py", "vbct/passes/conetrace.py", "vbct/structures/base.py",
               "vbct/structures/lattice.py", "shaders/common/voxel_weight.glsl",
               "shaders/voxelize.geom", "shaders/voxelize.frag", "shaders/voxel_resolve.comp",
               "shaders/voxel_inject.comp", "shaders/conetrace.glsl",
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
                         "cones": settings.trace.cones, "voxel": settings.summary().get("voxel"),
                         "bounces": settings.bounces, "bounce_update": settings.bounce_update,
                         "sky_update": settings.sky_update},
            "measurement": m.as_dict()}


def tables(runs: list[dict[str, Any]], scene: str, sizes: dict[str, Any]) -> dict[str, Any]:
    """bench.json's comparison blocks: the thesis's tables beside ours, the interactive budget, the targets."""
    from vbct import thesis
    from vbct.bench_budget import budget, targets

    measured = [r for r in runs if "measurement" in r]
    return {"thesis": thesis.comparison(measured, sizes),
            "budget": [budget(r) for r in measured if r.get("preset") == "interactive"],
            "targets": targets(measured, scene)}


def markdown(report: dict[str, Any]) -> str:
    from vbct.bench_md import markdown as bench_markdown

    return bench_markdown(report)


def add_bench_parser(sub: Any) -> None:
    from vbct.argtypes import (
        add_memory_budget_option,
        choice_item,
        int_item,
        list_type,
    )
    from vbct.command_options import (
        add_measure_options,
        add_preset_option,
        add_scene_options,
        add_shadow_size_option,
    )

    b = sub.add_parser("bench", help="headless benchmark: per-pass ms, memory and code size per structure")
    add_scene_options(b, size=(640, 360))
    b.add_argument("--structures", type=list_type("--structures", choice_item(structure_names(), "structure")),
                   default=None, metavar="LIST", help="comma list (default: every registered structure)")
    b.add_argument("--voxels", type=list_type("--voxels", int_item(8, 1024)), default=None, metavar="LIST",
                   help="comma list of lattice sizes (default 64,128)")
    b.add_argument("--configs", type=list_type("--configs", _config_item), default=None, metavar="LIST",
                   help="comma list of STRUCTURE:VOXELS pairs, e.g. clipmap:128,svo:512 (instead of "
                        "--structures x --voxels)")
    add_measure_options(b, frames=5, warmup=1, scenario="both")
    b.add_argument("--quick", action="store_true",
                   help=f"a small sweep in under a minute: {QUICK['size'][0]}x{QUICK['size'][1]}, voxels "
                        f"{QUICK['voxels'][0]}, {QUICK['frames']} frames (options given explicitly still apply)")
    b.add_argument("--out", default="bench/results/bench", metavar="DIR", help="folder for bench.json / bench.md")
    add_memory_budget_option(b)
    from vbct.render_options import add_settings_options

    add_settings_options(b)  # --materials, --ssaa: what a faithful comparison renders, timed here too
    add_preset_option(b)
    add_shadow_size_option(b)
    b.set_defaults(func=run_bench, size=None, frames=None, warmup=None)  # resolved by --quick or DEFAULTS


DEFAULTS = {"size": (640, 360), "voxels": [64, 128], "frames": 5, "warmup": 1}


def _config_item(text: str) -> tuple[str, int]:
    """``svo:512`` -> ("svo", 512)."""
    from vbct.argtypes import choice_item, int_item

    name, sep, n = text.partition(":")
    if not sep:
        raise ValueError(f"'{text}' is not STRUCTURE:VOXELS (e.g. svo:512)")
    return choice_item(structure_names(), "structure")(name.strip()), int_item(8, 1024)(n.strip())


def _configs(args: argparse.Namespace) -> list[tuple[str, int]]:
    if args.configs is not None:
        if args.structures is not None or args.voxels is not None:
            raise VbctError("--configs names structure and voxels together; leave out --structures/--voxels")
        return list(args.configs)
    _apply_quick(args)
    return [(s, n) for s in args.structures or structure_names() for n in args.voxels]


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

    configs = _configs(args)
    _apply_quick(args)
    structures = list(dict.fromkeys(s for s, _ in configs))
    built = set(available_structures())
    if not built & set(structures):
        raise VbctError(f"--structures {','.join(structures)}: none of them is built in this version")
    scene = load_scene(args.scene, args.assets, cornell_light=args.cornell_light)
    plan = Plan(args.scenario, args.frames, args.warmup, frame_step=args.frame_step)
    motion(scene, plan.scenario)  # a scenario the scene cannot play is an error before any work
    from vbct.command_options import shadow_size_given
    from vbct.render_options import settings_given
    from vbct.settings import RenderSettings

    changes = {**settings_given(args), **shadow_size_given(args)}
    RenderSettings.create(width=args.size[0], height=args.size[1], **changes)  # refused before any work
    runs = []
    with Session() as session:
        preset = args.preset or default_preset(session.gpu.caps)
        for structure, n in bar(configs, desc="bench", unit="config"):
            if structure not in built:
                runs.append({"structure": structure, "voxels": n, "absent": "not built in this version"})
                continue
            try:
                run = bench_one(session, scene, structure, n, tuple(args.size), plan, args.memory_budget, preset,
                                **changes)
            except MemoryBudgetError as e:  # e.g. the dense oracle at 512^3: listed, the others still run
                log.warning("%s %d^3 skipped: %s", structure, n, e)
                runs.append({"structure": structure, "voxels": n, "skipped": f"over the memory budget: {e}"})
                continue
            m = run["measurement"]
            log.info("%s %d^3: build frame %.0f ms, frame %.0f ms (p95 %.0f), %.1f MiB", structure, n,
                     m["build"]["frame_ms"], m["frame_ms"]["median"], m["frame_ms"]["p95"],
                     m["structure_bytes"] / MIB)
            runs.append(run)
        sizes = {name: code_size(name) for name in [*structures, "shared"]}
        report = document("bench", scene.name, session.gl, session.clock, size=list(args.size),
                          quick=bool(args.quick), runs=runs, code_size=sizes, **tables(runs, scene.name, sizes))
    out = Path(args.out)
    md = markdown(report)
    save_json(out / "bench.json", report)
    save_text(out / "bench.md", md)
    print(md)
    print(f"wrote {out / 'bench.json'}, {out / 'bench.md'}")
    return 0
