"""The ``vbct`` command: ``info``, ``render``, ``reference``, ``bench``.

Errors the user can cause (unknown scene, bad option value, missing file, a NaN in the image, a missing
GL feature) print one line ``vbct: error: ...`` to stderr and exit with status 2, never a traceback.
Output files are written atomically (a temporary file in the same folder, then ``os.replace``), so an
interrupted or failed run leaves no half-written image behind.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from vbct.argtypes import (
    finite_float,
    non_negative_int,
    positive_float,
    positive_int,
)
from vbct.command_options import add_scene_options
from vbct.errors import VbctError
from vbct.outputs import save_json, save_npy, save_png, write_atomic_path
from vbct.progress import cli_logging
from vbct.render_options import (
    DEFAULT_SIZE,
    add_render_options,
    add_settings_options,
    add_strict_option,
    render_settings,
    settings_given,
)

MIB = 1024 * 1024


# --------------------------------------------------------------------------------------------- helpers
class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error as one ``vbct: error:`` line (exit 2) instead of usage + error."""

    def error(self, message: str) -> NoReturn:
        where = self.prog.removeprefix("vbct").strip()
        hint = f" (see: vbct {where} --help)" if where else " (see: vbct --help)"
        sys.stderr.write(f"vbct: error: {message}{hint}\n")
        raise SystemExit(2)


def _bounces(text: str) -> int | str:
    if text == "many":
        return "many"
    try:
        return non_negative_int(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"bad bounces '{text}': use 0, 1, 2, ... or 'many'") from None


# ------------------------------------------------------------------------------------------------ info
def cmd_info(args: argparse.Namespace) -> int:
    from vbct.gl import Capabilities, PassClock, create_headless_context
    from vbct.gl_memory import default_budget, format_bytes
    from vbct.paths import asset_root, shader_dir
    from vbct.scenes import scene_names
    from vbct.structures import available_structures

    ctx = create_headless_context()
    try:
        caps = Capabilities.query(ctx)
        clock = PassClock(ctx, caps).name
        budget = default_budget(caps.renderer, set(ctx.extensions))
    finally:
        ctx.release()
    root = asset_root()
    info = {
        "renderer": caps.renderer, "vendor": caps.vendor, "version": caps.version,
        "glsl_version": caps.glsl_version, "clock": clock, "capabilities": caps.as_dict(),
        "missing": caps.missing(), "structures": ["none", *available_structures()],
        "scenes": scene_names(), "asset_root": str(root) if root else None, "shader_dir": str(shader_dir()),
        "memory_budget": {"bytes": budget.nbytes, "source": budget.source},
    }
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    rows = [("renderer", caps.renderer), ("vendor", caps.vendor), ("version", caps.version),
            ("GLSL", str(caps.glsl_version)), ("clock", clock),
            ("memory", f"budget {format_bytes(budget.nbytes)} ({budget.source})"),
            ("structures", ", ".join(info["structures"])), ("scenes", ", ".join(info["scenes"])),
            ("asset root", info["asset_root"] or "not found (--assets DIR or VBCT_ASSETS)"),
            ("missing", "; ".join(info["missing"]) or "nothing")]
    for k, v in rows:
        print(f"{k:<12} {v}")
    print("capabilities:")
    for k, v in caps.as_dict().items():
        if k not in ("renderer", "vendor", "version", "limits"):  # limits: in --json
            print(f"  {k:<30} {v}")
    return 0


# ---------------------------------------------------------------------------------------------- render
def report_lines(scene_name: str, settings: Any, m: dict[str, Any], renderer: str) -> list[str]:
    """The human-readable summary of a measurement block: the build frame, per-pass median (and p95) ms of the
    timed frames, the clock, memory per group."""
    w, h = settings.width, settings.height
    out = [f"scene {scene_name}  {w}x{h}  structure {settings.structure}  on {renderer}"]
    passes = m["passes"]
    width = max([len("pass"), 12, *(len(n) for n in passes)])
    label = f"median of {m['frames']}" if m["frames"] > 1 else "ms"
    out.append(f"{'pass':<{width}} {label:>12} {'p95':>10}")
    out += [f"{name:<{width}} {p['median']:>12.2f} {p['p95']:>10.2f}" for name, p in passes.items()]
    out.append(f"{'frame':<{width}} {m['frame_ms']['median']:>12.2f} {m['frame_ms']['p95']:>10.2f}")
    out.append(f"{'build frame':<{width}} {m['build']['frame_ms']:>12.2f}")
    out.append(f"clock: {m['clock']}" + (f"; skipped (nothing to do): {', '.join(m['skipped_passes'])}"
                                         if m["skipped_passes"] else ""))
    mem = m["memory_bytes"]
    width = max([len("memory total"), *(len(g) for g in mem)])
    out.append(f"{'memory':<{width}} {'MiB':>10}")
    out += [f"{group:<{width}} {nbytes / MIB:>10.2f}" for group, nbytes in mem.items()]
    out.append(f"{'memory total':<{width}} {m['memory_total_bytes'] / MIB:>10.2f}")
    return out


def cmd_render(args: argparse.Namespace) -> int:
    """One still image, measured by the harness: the build frame, then ``--frames`` timed frames; the image
    is the last frame's. With --bounces many the frames its bounces take to settle come between, untimed
    (warm-up): the image shows the unlimited bounces, the timed frames a settled still scene."""
    from vbct.harness import Plan, Session, measure
    from vbct.measurement_schema import document
    from vbct.scenes import load_scene
    from vbct.structures.bounces import settle_frames

    checked = render_settings(args)  # bad options fail before any GL work
    scene = load_scene(args.scene, args.assets, strict=args.strict, cornell_light=args.cornell_light)
    plan = Plan("still", args.frames, warmup=settle_frames(checked.bounces) - 1, time=args.time)
    with Session() as session:
        settings = render_settings(args, session.gpu.caps)  # the default preset depends on the renderer
        with session.renderer(scene, settings) as (r, setup_ms, compile_ms):
            m = measure(r, plan, setup_ms=setup_ms, compile_ms=compile_ms)
        block = m.as_dict()
        report = document("render", scene.name, session.gl, session.clock, size=[settings.width, settings.height],
                          time=args.time, settings=settings.summary(), measurement=block)
    hdr = m.last.hdr
    outputs = []
    if args.out:
        save_png(Path(args.out), hdr, settings.exposure)
        outputs.append(args.out)
    if args.hdr:
        save_npy(Path(args.hdr), hdr)
        outputs.append(args.hdr)
    if args.json:
        save_json(args.json, report)
        if args.json != "-":
            outputs.append(args.json)
    lines = report_lines(scene.name, settings, block, report["gl"]["renderer"])
    if outputs:
        lines.append("wrote " + ", ".join(outputs))
    # With --json - stdout carries only the JSON; the table goes to stderr then.
    stream = sys.stderr if args.json == "-" else sys.stdout
    stream.write("\n".join(lines) + "\n")
    return 0


# ------------------------------------------------------------------------------------------- reference
def cmd_reference(args: argparse.Namespace) -> int:
    if importlib.util.find_spec("mitsuba") is None:
        raise VbctError("the path-traced reference needs Mitsuba 3, which is not installed: "
                        "pip install 'vbct[reference]'")
    from vbct.reference import render_reference_info, save_hdr
    from vbct.scenes import load_scene

    out = Path(args.out)
    if out.suffix.lower() not in (".npy", ".exr"):
        raise VbctError(f"--out {out}: use a .npy or .exr file name")
    scene = load_scene(args.scene, args.assets, strict=args.strict, cornell_light=args.cornell_light)
    w, h = args.size
    t0 = time.perf_counter()
    img, meta = render_reference_info(scene, w, h, args.spp, args.bounces, seed=args.seed, time=args.time,
                                      cache_dir=Path(args.cache_dir) if args.cache_dir else None,
                                      use_cache=not args.no_cache, **settings_given(args, only=("materials",)))
    seconds = time.perf_counter() - t0
    write_atomic_path(out, lambda tmp: save_hdr(tmp, img))
    outputs = [str(out)]
    if args.png:
        save_png(Path(args.png), img, args.exposure)
        outputs.append(args.png)
    src = "cache" if meta.get("cache_hit") else f"{meta.get('variant')}, {meta.get('integrator')}"
    print(f"reference {scene.name} {w}x{h} spp {args.spp} bounces {args.bounces}: {seconds:.1f} s ({src})")
    print("wrote " + ", ".join(outputs))
    return 0


# ---------------------------------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="vbct", description="Voxel-based cone tracing test-bed: dense grid, 3D clipmap and sparse "
                                         "voxel octree compared.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    info = sub.add_parser("info", help="OpenGL renderer, capabilities, timing clock and available structures")
    info.add_argument("--json", action="store_true", help="print JSON instead of text")
    info.set_defaults(func=cmd_info)

    r = sub.add_parser("render", help="render one image and print per-pass timings and GPU memory")
    add_render_options(r)
    r.add_argument("--out", default="render.png", metavar="PNG", help="tone-mapped image (default render.png; "
                   "'' to skip)")
    r.add_argument("--hdr", metavar="NPY", help="also save the linear HDR image as float32 .npy")
    r.add_argument("--json", metavar="PATH", help="write timings, memory, settings and stats as JSON ('-': stdout)")
    r.set_defaults(func=cmd_render)

    ref = sub.add_parser("reference", help="path-traced reference image (Mitsuba 3; pip install 'vbct[reference]')")
    add_scene_options(ref, DEFAULT_SIZE)
    ref.add_argument("--spp", type=positive_int, default=256, metavar="N", help="samples per pixel (default 256)")
    ref.add_argument("--bounces", type=_bounces, default="many", help="0 (direct only), 1, 2, ... or many (default)")
    ref.add_argument("--seed", type=non_negative_int, default=0)
    ref.add_argument("--time", type=finite_float, default=0.0, metavar="T", help="scene time in seconds")
    ref.add_argument("--out", required=True, metavar="FILE", help="linear HDR output (.npy or .exr)")
    ref.add_argument("--png", metavar="PNG", help="also save a tone-mapped PNG")
    ref.add_argument("--exposure", type=positive_float, default=1.0, metavar="E", help="exposure of the PNG")
    ref.add_argument("--cache-dir", metavar="DIR", help="reference cache (default $VBCT_CACHE/reference or "
                     "~/.cache/vbct/reference)")
    ref.add_argument("--no-cache", action="store_true", help="always render, do not read or write the cache")
    add_settings_options(ref, only=("materials",))  # the same materials as `vbct render --materials`
    add_strict_option(ref)
    ref.set_defaults(func=cmd_reference)

    from vbct.bench import add_bench_parser

    add_bench_parser(sub)
    from vbct.viewer import add_view_parser

    add_view_parser(sub, add_render_options)
    from vbct.report import add_report_parser

    add_report_parser(sub)
    return p


def _run(argv: Sequence[str] | None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except SystemExit as e:  # argparse (usage errors: 2, --help: 0)
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    except VbctError as e:
        # One line: multi-line messages (GLSL compiler logs) are joined, banner lines of = or - dropped.
        lines = [ln.strip() for ln in str(e).splitlines() if ln.strip() and set(ln.strip()) - set("=-")]
        message = " | ".join(lines) or type(e).__name__
        print(f"vbct: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vbct: interrupted", file=sys.stderr)
        return 130


def main(argv: Sequence[str] | None = None) -> int:
    try:
        with cli_logging():
            rc = _run(argv)
        sys.stdout.flush()  # inside the try: a closed pipe shows here, not in the interpreter's exit
        return rc
    except BrokenPipeError:
        # The reader went away (`vbct info --json | head -1`): stop quietly. Point stdout at /dev/null so
        # the interpreter's final flush does not raise a second time.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, what a shell reports for a command killed by a closed pipe


if __name__ == "__main__":
    sys.exit(main())
