"""Surface-aware cone footprint study (shaders/conetrace.glsl): the rule that keeps a cone's filter off the
surface it starts on, per candidate, on the checks it trades between.

The candidates are values of the one tracer's compile-time cap (CONE_CAP_DIV), added to every program this
process compiles, so the product's code path is the one measured:
- ``cap3`` (today's default): diameter <= height / 3 above the start surface's tangent plane;
- ``cap2``, ``cap1.5``, ``cap1``, ``nocap``: the same cap, height / 2, / 1.5, / 1, none.
The other rules of bench/results/cone_footprint.md (lifted samples, split light/opacity, the plane-texel bound,
a relaxed cap, origin offsets) were switches of shaders/conetrace.glsl at commit c25e502; none passed today's
tests, so they were taken out of the shared tracer after the study (check that commit out to rerun them).

Per candidate (the tests' own helpers, so the numbers are the tests' quantities): open-plane and closed-box AO
(tests/test_directional.py), thin-wall and sealed-room leaks, the open-floor / canyon sky against Mitsuba
(tests/test_sky_reference.py), Cornell indirect mean and RMSE / ambient at 64^3 and 128^3 per face model
(vbct/convergence.py), the furnace's one-gather capture (tests/test_bounces.py), and AO of a corner against
--aperture 30 / 60 / 90.

    PYTHONPATH=$PWD python3 bench/cone_footprint.py --rule cap2 [--only ao,leaks,sky,cornell,furnace,aperture]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from vbct import shaders  # noqa: E402

RULES: dict[str, dict[str, object]] = {
    "cap3": {},
    "cap2": {"CONE_CAP_DIV": 2.0},
    "cap1.5": {"CONE_CAP_DIV": 1.5},
    "cap1": {"CONE_CAP_DIV": 1.0},
    "nocap": {"CONE_CAP_DIV": 1e-6},  # the full aperture everywhere
}
OUT = ROOT / "bench" / "results" / "cone_footprint"


def use_rule(extra: dict[str, object]) -> None:
    """Add ``extra`` to the defines of every program and compute shader compiled from now on."""
    program, compute = shaders.ShaderLibrary.program, shaders.ShaderLibrary.compute

    def with_program(self, vertex, fragment=None, geometry=None, defines=None, aliases=None):  # type: ignore[no-untyped-def]
        return program(self, vertex, fragment, geometry, {**(defines or {}), **extra}, aliases)

    def with_compute(self, name, defines=None, aliases=None):  # type: ignore[no-untyped-def]
        return compute(self, name, {**(defines or {}), **extra}, aliases)

    shaders.ShaderLibrary.program = with_program  # type: ignore[method-assign]
    shaders.ShaderLibrary.compute = with_compute  # type: ignore[method-assign]


def ao_checks(gpu: Any) -> dict[str, float]:
    from test_directional import _ao

    from vbct.scene.builtin import closed_box, plane
    p, b = _ao(gpu, plane()), _ao(gpu, closed_box())
    return {"plane_ao_min": float(p.min()), "plane_ao_max": float(p.max()),
            "box_ao_mean": float(b.mean()), "box_ao_max": float(b.max())}


def leak_checks(gpu: Any) -> dict[str, float]:
    from test_directional import room_leak, wall_leak
    out = {f"wall_{k}_{int(y)}": wall_leak(gpu, k, y) for k in ("slab", "quad") for y in (0.0, 45.0)}
    out |= {f"room_{int(y)}": room_leak(gpu, y) for y in (0.0, 45.0)}
    return out


def sky_checks(gpu: Any) -> dict[str, Any]:
    from sky_scenes import canyon, open_floor
    from test_sky_reference import CONSTANT, GRADIENT, _compare
    cases = {"open_constant_6": (open_floor(CONSTANT), 6), "open_gradient_6": (open_floor(GRADIENT), 6),
             "canyon_constant_16": (canyon(CONSTANT), 16), "canyon_gradient_16": (canyon(GRADIENT), 16),
             "canyon_constant_6": (canyon(CONSTANT), 6)}
    return {k: [round(float(x), 4) for x in _compare(s, c)[0]] for k, (s, c) in cases.items()}


def cornell_checks(gpu: Any, sizes: tuple[int, ...] = (64, 128)) -> dict[str, Any]:
    from vbct.convergence import measure, reference, vct_indirect
    from vbct.scene.builtin import cornell
    ref = reference(cornell(), 64, 256, gpu)
    out: dict[str, Any] = {}
    for fm in ("blend", "mean", "projected"):
        for n in sizes:
            m = measure(vct_indirect(cornell(), 64, gpu, structure="dense", voxels=n, face_model=fm), ref)
            out[f"{fm}_{n}"] = {"mean": round(m.mean_ratio, 4), "rmse_amb": round(m.rmse_over_ambient, 4)}
    return out


def furnace_checks(gpu: Any) -> dict[str, float]:
    from test_bounces import LE, RHO, furnace_mean
    return {"capture": (furnace_mean(gpu, 1) / LE - 1.0) / RHO}


def aperture_checks(gpu: Any) -> dict[str, Any]:
    """Mean AO over the open plane's and the closed box's centre pixels per aperture (deg)."""
    from test_directional import SIZE, _raw

    from vbct.renderer import Renderer, RenderSettings
    from vbct.scene.builtin import cornell
    out = {}
    for ap in (30.0, 60.0, 90.0):
        s = RenderSettings.create(width=SIZE, height=SIZE, structure="dense", voxels=32, aperture_deg=ap,
                                  terms=("ao",))
        with Renderer(cornell(), s, gpu=gpu) as r:
            r.render(0.0)
            ao = _raw(next(p for p in r.passes if p.name == "conetrace").indirect)[..., 3]
        out[f"cornell_ao_mean_{int(ap)}"] = round(float(ao.mean()), 4)
    return out


CHECKS = {"ao": ao_checks, "leaks": leak_checks, "sky": sky_checks, "cornell": cornell_checks,
          "furnace": furnace_checks, "aperture": aperture_checks}


COLUMNS = (("ao", "plane_ao_min"), ("ao", "box_ao_mean"), ("ao", "box_ao_max"), ("leaks", "wall_slab_0"),
           ("leaks", "wall_slab_45"), ("leaks", "wall_quad_0"), ("leaks", "wall_quad_45"), ("leaks", "room_0"),
           ("leaks", "room_45"), ("sky", "open_constant_6"), ("sky", "canyon_constant_16"),
           ("sky", "canyon_gradient_16"), ("sky", "canyon_constant_6"), ("furnace", "capture"))


def _cell(value: Any) -> str:
    if isinstance(value, list):  # per channel: the worst one
        value = max(value, key=lambda v: abs(v - 1.0))
    return f"{value:.3f}" if isinstance(value, float) else "-"


def table() -> str:
    """The Markdown tables of every candidate's JSON in OUT (the checks, then Cornell and the aperture)."""
    runs = {p.stem: json.loads(p.read_text()) for p in sorted(OUT.glob("*.json"))}
    head = "| rule | " + " | ".join(k for _, k in COLUMNS) + " |"
    rows = [head, "|---|" + "---:|" * len(COLUMNS)]
    rows += [f"| {r} | " + " | ".join(_cell(d.get(g, {}).get(k)) for g, k in COLUMNS) + " |" for r, d in runs.items()]
    keys = [f"{fm}_{n}" for fm in ("blend", "mean", "projected") for n in (64, 128)]
    rows += ["", "| rule | " + " | ".join(f"{k} mean / rmse" for k in keys) + " | AO 30 / 60 / 90 |",
             "|---|" + "---:|" * (len(keys) + 1)]
    for r, d in runs.items():
        c, a = d.get("cornell", {}), d.get("aperture", {})
        cells = [f"{c[k]['mean']:.3f} / {c[k]['rmse_amb']:.3f}" if k in c else "-" for k in keys]
        ao = " / ".join(f"{a[f'cornell_ao_mean_{x}']:.4f}" for x in (30, 60, 90)) if a else "-"
        rows.append(f"| {r} | " + " | ".join(cells) + f" | {ao} |")
    return "\n".join(rows) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rule", choices=sorted(RULES), default="cap3")
    ap.add_argument("--only", default=",".join(CHECKS))
    ap.add_argument("--cli", help="instead of the checks: run `vbct ARGS` under the rule (e.g. the benchmark)")
    ap.add_argument("--table", action="store_true", help="print the tables of the stored results")
    args = ap.parse_args()
    if args.table:
        print(table(), end="")
        return
    use_rule(RULES[args.rule])
    if args.cli:
        from vbct.cli import main as cli
        sys.exit(cli(args.cli.split()))
    from vbct.gl import Gpu
    gpu = Gpu.create()
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / f"{args.rule}.json"
    results = json.loads(path.read_text()) if path.exists() else {}
    for name in args.only.split(","):
        t0 = time.perf_counter()
        results[name] = CHECKS[name](gpu)
        print(args.rule, name, f"{time.perf_counter() - t0:.0f}s", json.dumps(results[name]), flush=True)
        path.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
