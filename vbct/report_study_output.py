"""The files of ``vbct report``'s studies (vbct.report_studies): convergence.png, leak.png, phase.png,
bounces.png and their Markdown tables (a section of report.md); the numbers go into report.json's ``studies``.
Rows a structure refuses are drawn as nothing and listed as absent with their reason."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from vbct.outputs import save_figure
from vbct.report_studies import MEAN_TOL, PHASE_TARGET, RMSE_TARGET

_MODEL_STYLE = {"directional": ("-", "o"), "crassin": ("--", "s"), "isotropic": (":", "^")}


def _ok(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [r for r in rows if r["status"] == "ok"]


def _colour(colours: dict[str, str], structure: str) -> str:
    return colours.get(structure, "tab:purple")


def _not_ok(rows: list[dict[str, Any]], keys: tuple[str, ...]) -> list[str]:
    """One line per absent/skipped/error row: what it was and why."""
    out = []
    for r in rows:
        if r["status"] != "ok":
            what = " ".join(f"{k}={r[k]}" for k in keys if k in r)
            out.append(f"- {r['structure']} {r['voxel_model']} {what}: {r['status']}: "
                       f"{r.get('reason') or r.get('error', '')}")
    return out


# ------------------------------------------------------------------------------------------------ figures
def convergence_figure(study: dict[str, Any], colours: dict[str, str]) -> Any:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4.2), layout="constrained")
    axes = fig.subplots(1, 2)
    ok = _ok(study["rows"])
    for key in dict.fromkeys((r["structure"], r["voxel_model"]) for r in ok):
        pts = sorted((r for r in ok if (r["structure"], r["voxel_model"]) == key), key=lambda r: r["voxels"])
        style, marker = _MODEL_STYLE.get(key[1], ("-.", "x"))
        for ax, metric in zip(axes, ("mean_ratio", "rmse_over_ambient"), strict=True):
            ax.plot([p["voxels"] for p in pts], [p[metric] for p in pts], style, marker=marker,
                    color=_colour(colours, key[0]), label=f"{key[0]} {key[1]}")
    axes[0].axhspan(1 - MEAN_TOL, 1 + MEAN_TOL, color="tab:green", alpha=0.12, label="target +-15 %")
    axes[0].axhline(1.0, color="black", lw=0.8)
    measured = sorted({r["voxels"] for r in ok if r["voxels"] in RMSE_TARGET})
    axes[1].plot(measured, [RMSE_TARGET[n] for n in measured], "_", markersize=28, markeredgewidth=2,
                 color="tab:red", label="target (0.6x at 64^3, 0.5x at 128^3 and 256^3)")
    axes[1].axhline(1.0, color="black", lw=0.8, ls="--", label="best constant ambient")
    for ax, label in zip(axes, ("indirect mean / reference", "indirect RMSE / best constant's"), strict=True):
        ax.set_xscale("log", base=2)
        ax.set_xlabel("voxels per axis N")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"Cornell {study['size']}x{study['size']}: indirect term vs Mitsuba 1 bounce - 0 "
                 f"({study['spp']} spp), per structure and voxel model", fontsize=10)
    return fig


def _bars(ax: Any, labels: list[str], groups: list[tuple[str, list[float | None]]], colours: list[str]) -> None:
    """Grouped bars: one group per label, one bar per (name, values) series; None leaves a gap."""
    import numpy as np

    width = 0.8 / max(len(groups), 1)
    x = np.arange(len(labels))
    for i, (name, values) in enumerate(groups):
        xs = [xi + (i - (len(groups) - 1) / 2) * width for xi, v in zip(x, values, strict=True) if v is not None]
        ax.bar(xs, [v for v in values if v is not None], width, label=name, color=colours[i % len(colours)])
    ax.set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
    ax.grid(True, axis="y", alpha=0.3)


def leak_figure(study: dict[str, Any]) -> Any:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 4.2), layout="constrained")
    ax = fig.subplots()
    ok = _ok(study["rows"])
    keys = list(dict.fromkeys((r["structure"], r["voxel_model"]) for r in ok))
    yaws = sorted({r["yaw"] for r in ok})
    value = {(r["structure"], r["voxel_model"], r["yaw"]): r["leak"] for r in ok}
    _bars(ax, [f"{s} {m}" for s, m in keys], [(f"turned {y:g} deg", [value.get((*k, y)) for k in keys])
                                              for y in yaws], ["tab:blue", "tab:orange"])
    ax.axhline(study["bound"], color="tab:red", lw=1.0, label=f"bound {100 * study['bound']:g} %")
    ax.set_yscale("log")
    ax.set_ylabel("interior indirect mean / sunlit ground (reference: 0)")
    ax.legend(fontsize=8)
    ax.set_title(f"sealed room, {study['voxels']}^3, {study['size']}x{study['size']}: light leaking inside",
                 fontsize=10)
    return fig


def phase_figure(study: dict[str, Any]) -> Any:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 4.2), layout="constrained")
    ax = fig.subplots()
    ok = _ok(study["rows"])
    keys = [(r["structure"], r["voxels"]) for r in ok]
    offsets = list(ok[0]["change"]) if ok else []
    _bars(ax, [f"{s} {n}^3" for s, n in keys], [(f"shift {o}", [r["change"][o] for r in ok]) for o in offsets],
          ["tab:blue", "tab:orange"])
    for n, t in PHASE_TARGET.items():
        ax.axhline(t, color="tab:red", lw=1.0, ls="--" if n == 64 else ":", label=f"target at {n}^3: {100 * t:g} %")
    ax.set_ylabel("indirect term change: RMSE / mean")
    ax.legend(fontsize=8)
    ax.set_title(f"Cornell {study['size']}x{study['size']}: grid phase (geometry moved against the lattice)",
                 fontsize=10)
    return fig


def _bounce_axis(counts: list[Any]) -> dict[Any, float]:
    """Each bounce count's x on the figure: a whole number at itself, ``many`` one past the largest."""
    whole = [n for n in counts if isinstance(n, int)]
    top = max(whole, default=0) + 1
    return {n: float(n if isinstance(n, int) else top) for n in sorted(counts, key=lambda n: (isinstance(n, str), n))}


def bounces_figure(study: dict[str, Any], colours: dict[str, str]) -> Any:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4.2), layout="constrained")
    a, b = fig.subplots(1, 2)
    ok = _ok(study["rows"])
    at = _bounce_axis(study["counts"])
    for s in dict.fromkeys(r["structure"] for r in ok):
        pts = sorted((r for r in ok if r["structure"] == s), key=lambda r: at[r["bounces"]])
        c, ns = _colour(colours, s), [at[p["bounces"]] for p in pts]
        a.plot(ns, [p["indirect_mean"] for p in pts], "o-", color=c, label=f"{s}: VCT indirect mean")
        a.plot(ns, [p["reference_indirect_mean"] for p in pts], "s--", color="black", label="Mitsuba, same N")
        for key, mk, ls in (("build_frame_ms", "o", "-"), ("refresh_ms", "s", "--")):
            xs = [max(p[key], 1e-3) for p in pts]
            b.plot(xs, [p["rmse_over_ambient"] for p in pts], ls, marker=mk, color=c,
                   label=f"{s}: {key.replace('_', ' ')}")
            for x, p in zip(xs, pts, strict=True):
                b.annotate(f"N={p['bounces']}", (x, p["rmse_over_ambient"]), textcoords="offset points",
                           xytext=(4, 4), fontsize=7)
    a.set_xticks(list(at.values()), [str(n) for n in at])
    a.set_xlabel("bounces N")
    a.set_ylabel("indirect mean (surfaces, RGB sum)")
    gone = sorted({r["structure"] for r in study["rows"] if r["status"] == "absent"})
    if gone:  # refused, not failed: say so on the figure
        a.text(0.02, 0.02, f"absent for N >= 2 (one bounce only): {', '.join(gone)}", transform=a.transAxes,
               fontsize=7, color="dimgray")
    b.set_xlabel("ms (llvmpipe): build frame / full refresh of the bounce volumes")
    b.set_ylabel("indirect RMSE / best constant's (same-N reference)")
    for ax in (a, b):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"bounce sweep, Cornell {study['size']}x{study['size']}, {study['voxels']}^3", fontsize=10)
    return fig


# ------------------------------------------------------------------------------------------------ markdown
def convergence_md(study: dict[str, Any]) -> list[str]:
    lines = ["## Convergence (convergence.png)", "",
             f"Cornell {study['size']}x{study['size']}, indirect term (VCT with its diffuse bounce minus without) "
             f"against Mitsuba 1 bounce - 0 bounces at {study['spp']} spp, surface pixels. Reference indirect mean "
             f"{study['reference_indirect_mean']:.5f}, best constant ambient's RMSE {study['ambient_rmse']:.5f}. "
             "Targets (issue 11): mean within +-15 %, RMSE <= 0.6x ambient at 64^3 and <= 0.5x at 128^3/256^3.", "",
             "| structure | model | N | mean / ref | RMSE | RMSE / ambient | s |", "|---|---|---:|---:|---:|---:|---:|"]
    lines += [f"| {r['structure']} | {r['voxel_model']} | {r['voxels']} | {r['mean_ratio']:.3f} | {r['rmse']:.5f} "
              f"| {r['rmse_over_ambient']:.3f} | {r['seconds']} |" for r in _ok(study["rows"])]
    return [*lines, "", *_not_ok(study["rows"], ("voxels",))]


def leak_md(study: dict[str, Any]) -> list[str]:
    lines = ["## Sealed-room leak (leak.png)", "",
             f"Sealed room (vbct/leak_scenes.py) at {study['voxels']}^3, {study['size']}x{study['size']}: the cone "
             "tracer's indirect diffuse mean over every pixel of the camera inside, over the sunlit ground's "
             f"E cos 45 / pi; the reference is 0. Bound (issue 11): {100 * study['bound']:g} %.", "",
             "| structure | model | turned | leak | within bound |", "|---|---|---:|---:|---|"]
    lines += [f"| {r['structure']} | {r['voxel_model']} | {r['yaw']:g} deg | {100 * r['leak']:.2f} % | "
              f"{'yes' if r['leak'] <= study['bound'] else 'NO'} |" for r in _ok(study["rows"])]
    return [*lines, "", *_not_ok(study["rows"], ("yaw",))]


def phase_md(study: dict[str, Any]) -> list[str]:
    offsets = list(_ok(study["rows"])[0]["change"]) if _ok(study["rows"]) else []
    lines = ["## Grid phase (phase.png)", "",
             f"Cornell {study['size']}x{study['size']}: the indirect term's change (RMSE over mean, surfaces) when "
             "the geometry moves against the lattice (``lattice_offset``; the clipmap: against its world anchor), "
             "each structure's default voxel model. Targets (issue 11): <= 8 % at 64^3, <= 4 % at 128^3.", "",
             "| structure | model | N | " + " | ".join(f"shift {o}" for o in offsets) + " |",
             "|---|---|---:|" + "---:|" * len(offsets)]
    lines += [f"| {r['structure']} | {r['voxel_model']} | {r['voxels']} | "
              + " | ".join(f"{100 * r['change'][o]:.1f} %" for o in offsets) + " |" for r in _ok(study["rows"])]
    return [*lines, "", *_not_ok(study["rows"], ("voxels",))]


def bounces_md(study: dict[str, Any]) -> list[str]:
    lines = ["## Bounce sweep (bounces.png)", "",
             f"Cornell {study['size']}x{study['size']}, {study['voxels']}^3, each structure's default model: the "
             "indirect term (N bounces of voxels minus the direct image) against Mitsuba with the same bounce count "
             f"(max_depth N + 2, {study['spp']} spp); N = many: unlimited bounces, one a frame, measured after they "
             "settle, against the unlimited reference (max_depth -1). Cost: the build frame and its bounce pass, "
             f"and the least of {study['repeats']} full refreshes of the bounce volumes (many: one bounce pass, "
             "each frame's until they settle; llvmpipe, ms). Frames: rendered before the measured image (many: "
             "the build frame and one bounce pass a frame until they settle).", "",
             "| structure | N | VCT indirect mean | reference mean | mean / ref | RMSE / ambient | build frame ms | "
             "bounce pass ms (build) | full refresh ms | ms per extra bounce | frames |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in study["rows"]:
        if r["status"] != "ok":  # absent (refused) or skipped: a row of the table, with its reason
            lines.append(f"| {r['structure']} | {r['bounces']} | {r['status']}: {r.get('reason') or r.get('error')} |"
                         + " |" * 8)
            continue
        lines.append(f"| {r['structure']} | {r['bounces']} | {r['indirect_mean']:.5f} | "
                     f"{r['reference_indirect_mean']:.5f} | {r['mean_ratio']:.3f} | {r['rmse_over_ambient']:.3f} | "
                     f"{r['build_frame_ms']:.0f} | {r['build_bounce_ms']:.0f} | {r['refresh_ms']:.0f} | "
                     f"{r['ms_per_bounce']:.0f} | {r.get('frames', 1)} |")
    return [*lines, ""]


FIGURES = {"convergence": ("convergence.png", convergence_md), "leak": ("leak.png", leak_md),
           "phase": ("phase.png", phase_md), "bounces": ("bounces.png", bounces_md)}


def write_studies(out: Path, studies: dict[str, Any], colours: dict[str, str]) -> tuple[list[str], str]:
    """Each study's PNG; returns (the files written, the studies' Markdown section)."""
    makers = {"convergence": lambda s: convergence_figure(s, colours), "leak": leak_figure, "phase": phase_figure,
              "bounces": lambda s: bounces_figure(s, colours)}
    files, md = [], []
    for name, study in studies.items():
        png, section = FIGURES[name]
        save_figure(out / png, makers[name](study), dpi=100)
        files.append(png)
        load = study.get("loadavg")
        md += [*section(study), f"({study['seconds']} s" + (f", load average {' '.join(map(str, load))})" if load
                                                         else ")"), ""]
    return files, "\n".join(md) + ("\n" if md else "")


__all__ = ["FIGURES", "bounces_figure", "convergence_figure", "leak_figure", "phase_figure", "write_studies"]
