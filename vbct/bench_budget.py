"""``vbct bench``'s frame budget and targets (issue 12 item 4).

**Targets**, checked in one bench run (Sponza 640x360, scenario ``both`` -- camera on its path, every object
moving --, interactive preset, directional voxels): dense 64^3 and SVO 128^3 median <= 200 ms and p95 <= 300 ms;
clipmap 64^3 x 6 median <= 250 ms; the SVO's dynamic update <= 15 % of its frame; the SVO's cone trace <= 1.5x
dense's at the same leaf resolution. A run in another configuration is listed with what differs, never checked
against a target it was not run for. Met means the exact measured value (1 us resolution) is within the
target: a miss is never rounded into a pass.

**Budget**: the interactive preset's frame target split over what a frame does. The split is a plan (where
the time should go for the target to hold), not a measurement: the cone trace is fetch-bound (issue 12), so it
gets the largest share. Passes are put in a category by ownership (the graph's structure passes) and name
fragments, so a new or renamed pass lands in a category (at worst "other"), never outside the table.
"""

from __future__ import annotations

from typing import Any

TARGET_SETUP = {"scene": "sponza", "size": [640, 360], "scenario": "both", "preset": "interactive",
                "voxel_model": "directional"}
# (structure, voxels, clipmap levels or None) -> (median ms, p95 ms or None)
FRAME_TARGETS: dict[tuple[str, int, int | None], tuple[float, float | None]] = {
    ("dense", 64, None): (200.0, 300.0), ("svo", 128, None): (200.0, 300.0), ("clipmap", 64, 6): (250.0, None)}
SVO_UPDATE_SHARE = 0.15
SVO_CONE_RATIO = 1.5
# Category -> share of the frame target. Sums to 1.
BUDGET_SHARES: dict[str, float] = {"structure update": 0.20, "shadows": 0.10, "G-buffer": 0.10,
                                   "direct light": 0.075, "indirect (cone trace, GI resolve)": 0.45,
                                   "other (motion, composite, ...)": 0.075}
_NAMED = (("shadows", ("shadow", "cascade")), ("G-buffer", ("gbuffer",)), ("direct light", ("direct",)),
          ("indirect (cone trace, GI resolve)", ("conetrace", "gi_")))


def category(name: str, structure_passes: list[str]) -> str:
    if name in structure_passes:
        return "structure update"
    return next((cat for cat, keys in _NAMED if any(k in name for k in keys)), "other (motion, composite, ...)")


def frame_target(structure: str, voxels: int, levels: int | None) -> tuple[float, float | None] | None:
    return FRAME_TARGETS.get((structure, voxels, levels if structure == "clipmap" else None))


def _levels(run: dict[str, Any]) -> int | None:
    return (run.get("settings", {}).get("voxel") or {}).get("levels")


def differences(run: dict[str, Any], scene: str) -> list[str]:
    """How a run's configuration differs from the targets' (empty: it is the target configuration)."""
    m, voxel = run["measurement"], run.get("settings", {}).get("voxel") or {}
    have = {"scene": scene, "size": list(run["size"]), "scenario": m["scenario"], "preset": run.get("preset"),
            "voxel_model": voxel.get("voxel_model", f"none ({run['structure']} has no voxel-model setting)")}
    return [f"{k} {have[k]} (target: {v})" for k, v in TARGET_SETUP.items() if have[k] != v]


def budget(run: dict[str, Any]) -> dict[str, Any]:
    """The per-pass budget table of one run: each pass's median and share of the frame target, and per
    category the budget, the measured sum of its passes' medians and how far over (+) or under (-) it is."""
    m = run["measurement"]
    generic = 250.0 if run["structure"] == "clipmap" else 200.0  # the targets' frame time at other sizes
    target = (frame_target(run["structure"], run["voxels"], _levels(run)) or (generic, None))[0]
    passes = [{"pass": n, "category": category(n, m["structure_passes"]), "median_ms": p["median"],
               "p95_ms": p["p95"], "share_of_target": p["median"] / target} for n, p in m["passes"].items()]
    cats = []
    for cat, share in BUDGET_SHARES.items():
        measured = sum(p["median_ms"] for p in passes if p["category"] == cat)
        cats.append({"category": cat, "budget_ms": share * target, "measured_ms": measured,
                     "over_ms": measured - share * target, "over": measured > share * target})
    return {"structure": run["structure"], "voxels": run["voxels"], "target_ms": target, "passes": passes,
            "categories": cats, "frame_median_ms": m["frame_ms"]["median"]}


def _check(what: str, value: float, limit: float, unit: str) -> dict[str, Any]:
    return {"target": what, "measured": value, "limit": limit, "unit": unit, "met": value <= limit}


def _cone_ms(m: dict[str, Any]) -> float:
    """Mean ms of the cone-tracing passes (means add up exactly over passes; medians do not)."""
    return sum(p["mean"] for n, p in m["passes"].items() if "conetrace" in n)


def targets(runs: list[dict[str, Any]], scene: str) -> list[dict[str, Any]]:
    """Every target of issue 12 item 4 that this run has the configuration for, met or missed."""
    out: list[dict[str, Any]] = []
    measured = [r for r in runs if "measurement" in r]
    for r in measured:
        t = frame_target(r["structure"], r["voxels"], _levels(r))
        if t is None:
            continue
        label = f"{r['structure']} {r['voxels']}^3" + (f" x {_levels(r)}" if r["structure"] == "clipmap" else "")
        base = {"configuration": label, "differs": differences(r, scene)}
        f = r["measurement"]["frame_ms"]
        out.append({**base, **_check("frame median", f["median"], t[0], "ms")})
        if t[1] is not None:
            out.append({**base, **_check("frame p95", f["p95"], t[1], "ms")})
        if r["structure"] == "svo":
            m = r["measurement"]
            update = sum(m["passes"][n]["mean"] for n in m["structure_passes"] if n in m["passes"])
            out.append({**base, **_check("dynamic update / frame (means)", update / m["frame_ms"]["mean"],
                                         SVO_UPDATE_SHARE, "fraction")})
            dense = next((d for d in measured if d["structure"] == "dense" and d["voxels"] == r["voxels"]), None)
            what = f"cone trace / dense {r['voxels']}^3 (means)"
            if dense is not None and _cone_ms(dense["measurement"]) > 0:
                ratio = _cone_ms(m) / _cone_ms(dense["measurement"])
                out.append({**base, "differs": base["differs"] + differences(dense, scene),
                            **_check(what, ratio, SVO_CONE_RATIO, "x")})
            else:  # said, not left out: the target exists and this bench cannot check it
                out.append({**base, "target": what, "measured": None, "limit": SVO_CONE_RATIO, "unit": "x",
                            "met": None, "why": f"no dense {r['voxels']}^3 run in this bench"})
    return out


# ------------------------------------------------------------------------------------------------ markdown
def _value(v: float, unit: str) -> str:
    return f"{v:.3f} ms" if unit == "ms" else f"{v:.4f}{'x' if unit == 'x' else ''}"


def targets_md(checks: list[dict[str, Any]]) -> list[str]:
    out = ["", "## Targets (issue 12 item 4)", "",
           f"Target configuration: {', '.join(f'{k} {v}' for k, v in TARGET_SETUP.items())}. Met = the measured "
           "value is within the limit (no rounding). Error targets (interactive vs reference RMSE) are not "
           "measured by `vbct bench` (bench/stability.py).", ""]
    if not checks:
        return [*out, "No run of this bench has a targeted structure and lattice size (dense 64, SVO 128, "
                      "clipmap 64 x 6)."]
    out += ["| configuration | target | measured | limit | result | configuration differs |",
            "|---|---|---:|---:|---|---|"]
    for c in checks:
        note = "; ".join(c["differs"]) or "no (target configuration)"
        if c["met"] is None:
            out.append(f"| {c['configuration']} | {c['target']} | - | {_value(c['limit'], c['unit'])} | "
                       f"not measured: {c['why']} | {note} |")
            continue
        result = "met" if c["met"] else "**missed**"
        out.append(f"| {c['configuration']} | {c['target']} | {_value(c['measured'], c['unit'])} | "
                   f"{_value(c['limit'], c['unit'])} | {result} | {note} |")
    return out


def budget_md(tables: list[dict[str, Any]]) -> list[str]:
    out = ["", "## Frame budget (interactive preset)", "",
           "Each pass's median and its share of the frame target; per category the planned budget (a share of "
           "the target, vbct/bench_budget.py) against the sum of its passes' medians.", ""]
    if not tables:
        return [*out, "No interactive-preset run in this bench (`--preset interactive`)."]
    for t in tables:
        out += [f"### {t['structure']} {t['voxels']}^3: target {t['target_ms']:.0f} ms, frame median "
                f"{t['frame_median_ms']:.1f} ms", "", "| pass | category | median ms | p95 ms | share of target |",
                "|---|---|---:|---:|---:|"]
        for p in sorted(t["passes"], key=lambda p: -p["median_ms"]):
            out.append(f"| {p['pass']} | {p['category']} | {p['median_ms']:.1f} | {p['p95_ms']:.1f} | "
                       f"{100 * p['share_of_target']:.1f} % |")
        out += ["", "| category | budget ms | measured ms | over (+) / under (-) ms | |", "|---|---:|---:|---:|---|"]
        for c in t["categories"]:
            out.append(f"| {c['category']} | {c['budget_ms']:.1f} | {c['measured_ms']:.1f} | {c['over_ms']:+.1f} | "
                       f"{'over' if c['over'] else 'within'} |")
        out.append("")
    return out
