"""bench.md: the frame table, the build frame (static build) per pass, memory per group, the thesis's tables
beside ours (vbct.thesis), the interactive preset's budget and the targets (vbct.bench_budget), code size."""

from __future__ import annotations

from typing import Any

MIB = 1024 * 1024


def clock_note(clock: str, renderer: str) -> str:
    """What the clock measures, said next to every table of times."""
    if clock == "gl_timer":
        return (f"`gl_timer`: 64-bit GL_TIME_ELAPSED queries per pass on {renderer}, double-buffered (read a "
                "frame later, never waiting; vbct/pass_clock.py)")
    return (f"`{clock}`: glFinish around each pass and the CPU clock on {renderer} (a CPU rasterizer: its timer "
            "queries are wrong); not a GPU timing")


def _pass_cell(passes: dict[str, dict[str, float]]) -> str:
    return ", ".join(f"{k} {v['median']:.1f}/{v['p95']:.1f}" for k, v in passes.items())


def _label(r: dict[str, Any]) -> str:
    levels = (r.get("settings", {}).get("voxel") or {}).get("levels")
    return f"{r['structure']} {r['voxels']}" + (f" x {levels}" if r["structure"] == "clipmap" and levels else "")


def _frames(report: dict[str, Any]) -> list[str]:
    out = ["| structure | voxels | preset | build frame ms | frame ms (median / p95) | structure MiB | total MiB | "
           "passes (median / p95 ms) |", "|---|---|---|---|---|---|---|---|"]
    for r in report["runs"]:
        if "measurement" not in r:
            why = r.get("absent") or r.get("skipped", "")
            out.append(f"| {r['structure']} | {r['voxels']} | | {why} | | | | |")
            continue
        m = r["measurement"]
        out.append(f"| {r['structure']} | {r['voxels']} | {r.get('preset', '')} | {m['build']['frame_ms']:.1f} | "
                   f"{m['frame_ms']['median']:.1f} / {m['frame_ms']['p95']:.1f} | {m['structure_bytes'] / MIB:.1f} | "
                   f"{m['memory_total_bytes'] / MIB:.1f} | {_pass_cell(m['passes'])} |")
    return out


def _build(runs: list[dict[str, Any]]) -> list[str]:
    out = ["", "## Static build: the build frame per pass", "",
           "Frame 0 builds everything from nothing (voxelize, inject, filter, shadow maps); it never enters the "
           "frame statistics. `S` marks the structure's own passes (from the graph).", "",
           "| configuration | build frame ms | structure passes ms | passes ms |", "|---|---:|---:|---|"]
    for r in runs:
        m = r["measurement"]
        b, owned = m["build"]["passes"], set(m["structure_passes"])
        cells = ", ".join(f"{n}{' S' if n in owned else ''} {v:.1f}" for n, v in b.items())
        out.append(f"| {_label(r)} | {m['build']['frame_ms']:.1f} | {sum(b.get(n, 0.0) for n in owned):.1f} | "
                   f"{cells} |")
    return out


def _memory(runs: list[dict[str, Any]]) -> list[str]:
    groups = list(dict.fromkeys(g for r in runs for g in r["measurement"]["memory_bytes"]))
    out = ["", "## GPU memory per group (MiB, from the live resources after the last frame)", "",
           "| configuration | " + " | ".join(groups) + " | total |", "|---|" + "---:|" * (len(groups) + 1)]
    for r in runs:
        mem = r["measurement"]["memory_bytes"]
        cells = " | ".join(f"{mem.get(g, 0) / MIB:.1f}" for g in groups)
        out.append(f"| {_label(r)} | {cells} | {r['measurement']['memory_total_bytes'] / MIB:.1f} |")
    return out


def _code(report: dict[str, Any]) -> list[str]:
    out = ["", "## Code size (lines; code lines exclude blanks and comments)", "",
           "| part | Python | GLSL | files |", "|---|---|---|---|"]
    for name, c in report["code_size"].items():
        out.append(f"| {name} | {c['python_lines']} ({c['python_code_lines']}) | {c['glsl_lines']} "
                   f"({c['glsl_code_lines']}) | {', '.join(c['files'])} |")
    return out


def _step(seconds: float | None) -> str:
    if seconds is None:
        return "frames spread over the whole path"
    return f"{seconds:g} s of scene time a frame: the path played at its speed at {1.0 / seconds:g} fps"


def markdown(report: dict[str, Any]) -> str:
    from vbct import thesis
    from vbct.bench_budget import budget_md, targets_md

    runs = [r for r in report["runs"] if "measurement" in r]
    m0 = runs[0]["measurement"] if runs else None
    how = (f"{m0['frames']} timed frames, scenario `{m0['scenario']}` (camera moves: {m0['camera_moves']}, "
           f"objects move: {m0['objects_move']}; {_step(m0.get('frame_step_s'))}), after a compile frame, the "
           f"build frame and {m0['warmup']} warm-up frame(s)" if m0 else "no configuration ran")
    renderer = report["gl"]["renderer"]
    size = f"{report['size'][0]}x{report['size'][1]}"
    out = [f"# vbct bench: {report['scene']} {size} ({renderer})", "",
           f"Clock: {clock_note(report['clock'], renderer)}. {how} (vbct.harness). Frame and pass times: median / "
           "p95 ms; a frame's time is the sum of its passes, structure updates included.", "", *_frames(report)]
    if runs:
        out += [*_build(runs), *_memory(runs)]
        out += thesis.markdown(report["thesis"], f"{size}, {renderer}, clock {report['clock']}")
    out += budget_md(report.get("budget", [])) + targets_md(report.get("targets", [])) + _code(report)
    return "\n".join(out) + "\n"
