"""The files of ``vbct report``: pareto.png (error against frame time), images.png (reference | image | FLIP
map), images/, report.md and report.json, each written atomically through vbct.outputs."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from vbct.outputs import save_figure, save_json, save_rgb8_png, save_text

MIB = 1024 * 1024


def frame_ms(row: dict[str, Any]) -> float:
    """A row's median frame time (its measurement block)."""
    return row["measurement"]["frame_ms"]["median"]


def _flip_rgb8(err: np.ndarray) -> np.ndarray:
    """FLIP error map (H, W) in [0, 1] -> magma-coloured RGB8 (FLIP's own convention)."""
    from matplotlib import colormaps

    return np.round(colormaps["magma"](np.clip(err, 0.0, 1.0))[..., :3] * 255.0).astype(np.uint8)


def series(row: dict[str, Any]) -> str:
    """A row's curve: the reference preset's rows by cone count, every other preset by its name."""
    preset = row.get("preset", "reference")
    return f"{row['cones']} cones" if preset == "reference" else f"preset {preset}"


def update_ms(row: dict[str, Any]) -> float:
    """The sum of the structure's passes' medians over the timed frames (its updates while things move)."""
    m = row["measurement"]
    return sum(m["passes"][n]["median"] for n in m.get("structure_passes", []) if n in m["passes"])


# ------------------------------------------------------------------------------------------------ figures
_STYLES = ["-", "--", ":", "-."]
_MARKERS = {"directional": "o", "crassin": "s", "isotropic": "^", None: "D"}  # by voxel model (None: its own)


def label_of(row: dict[str, Any]) -> str:
    """A row's curve name: its sweep name with its voxel model (rows of older reports: the sweep name)."""
    return row.get("label") or row["structure"]


def pareto_figure(rows: list[dict[str, Any]], baselines: dict[str, Any], title: str, colours: dict[str, str]) -> Any:
    """Error against frame time: one curve per sweep name and cone count over voxels; the baselines as
    horizontal lines with a marker at their own frame time."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import FuncFormatter

    fig = Figure(figsize=(11, 4.6), layout="constrained")
    axes = fig.subplots(1, 2)
    ok = [r for r in rows if r["status"] == "ok"]
    kinds = list(dict.fromkeys(series(r) for r in ok))  # "6 cones" (the reference preset) or a preset's name
    for ax, key, label in ((axes[0], "flip", "FLIP (vs 1-bounce reference)"),
                           (axes[1], "indirect_rmse", "indirect-term RMSE (linear)")):
        for s in dict.fromkeys(label_of(r) for r in ok):
            for i, kind in enumerate(kinds):
                pts = sorted((r for r in ok if label_of(r) == s and series(r) == kind), key=lambda r: r["voxels"])
                if not pts:
                    continue
                xs, ys = [frame_ms(p) for p in pts], [p[key] for p in pts]
                ax.plot(xs, ys, _STYLES[i % len(_STYLES)], marker=_MARKERS.get(pts[0].get("model"), "o"),
                        fillstyle="full" if "cones" in kind else "none",
                        color=colours.get(pts[0]["structure"], "tab:purple"), label=f"{s}, {kind}")
                for p in pts:
                    ax.annotate(str(p["voxels"]), (frame_ms(p), p[key]), textcoords="offset points",
                                xytext=(4, 4), fontsize=7)
        for name, colour, mk in (("direct_only", "black", "s"), ("direct_plus_ambient", "tab:red", "D")):
            b = baselines[name]
            ax.axhline(b[key], color=colour, linestyle="--", linewidth=1.0)
            ax.plot([frame_ms(b)], [b[key]], mk, color=colour, label=name.replace("_", " "))
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
        ax.xaxis.set_minor_formatter(FuncFormatter(lambda v, _pos: f"{v:g}" if f"{v:g}"[0] in "1235" else ""))
        ax.set_xlabel("frame time while moving, structure updates included (ms, log)")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return fig


def images_figure(ref: np.ndarray, entries: list[tuple[str, np.ndarray, np.ndarray]], exposure: float,
                  title: str) -> Any:
    """Rows: reference | image | FLIP map, one per configuration (and baseline)."""
    from matplotlib.figure import Figure

    from vbct.metrics import to_srgb8

    h, w = ref.shape[:2]
    cell = 2.6
    rows = max(len(entries), 1)
    fig = Figure(figsize=(3 * cell * max(w / h, 0.5), rows * cell + 0.4), layout="constrained")
    axes = np.atleast_2d(fig.subplots(rows, 3, squeeze=False))
    ref8 = to_srgb8(ref, exposure)
    for i, (label, img, fmap) in enumerate(entries):
        for j, (pic, cap) in enumerate(((ref8, "reference (1 bounce)"), (to_srgb8(img, exposure), label),
                                        (_flip_rgb8(fmap), f"FLIP {float(fmap.mean()):.3f}"))):
            ax = axes[i, j]
            ax.imshow(pic, interpolation="nearest")
            ax.set_title(cap, fontsize=8)
            ax.set_axis_off()
    fig.suptitle(title, fontsize=10)
    return fig


# ------------------------------------------------------------------------------------------------ markdown
def _fmt(v: Any, nd: int = 4) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def markdown(report: dict[str, Any]) -> str:
    r = report
    lines = [f"# vbct report: {r['scene']} {r['size'][0]}x{r['size'][1]}", "",
             f"GL: {r['gl']['renderer']} ({r['gl']['version']}); clock: {r['clock']}; reference: Mitsuba "
             f"{r['reference']['b1']['variant']}, {r['spp']} spp. Frame times: median of {r['plan']['frames']} "
             f"timed frames (scenario {r['plan']['scenario']}) after the compile, build and "
             f"{r['plan']['warmup']} warm-up frame(s) (vbct.harness). Errors vs the 1-bounce reference unless "
             "marked 'many' (unlimited bounces). Indirect RMSE: (image - the same render without its bounce "
             "terms; direct light and the AO-occluded sky stay) vs (ref 1 bounce - ref 0 bounces). RMSE surfaces: "
             "linear RMSE without emitter pixels (and a 1-pixel "
             "border around them), where the reference's antialiased light edges would dominate. "
             f"Materials: {r.get('materials', 'full')} (rasterizer and references); rasterizer supersampling: "
             f"{r.get('ssaa', 1)}x{r.get('ssaa', 1)} samples a pixel, box-filtered.", "",
             f"Frame ms: median over the timed frames of scenario {r['plan']['scenario']}, structure updates "
             "included (update ms: the structure's own passes). Preset rows (vbct.presets) are compared after "
             f"{r['plan'].get('accumulate', 1)} still frames at the reference's pose when they accumulate "
             "temporally.", "",
             "| configuration | preset | frame ms | update ms | build ms | per-pass ms | memory MiB (structure / "
             "total) | FLIP | HDR-FLIP | RMSE | RMSE surfaces | SSIM | indirect RMSE | FLIP many | RMSE many |",
             "|---|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]

    def row(name: str, d: dict[str, Any]) -> str:
        m = d["measurement"]
        passes = ", ".join(f"{k} {v['median']:.1f}" for k, v in m["passes"].items())
        mem = f"{m['structure_bytes'] / MIB:.1f} / {m['memory_total_bytes'] / MIB:.1f}"
        return (f"| {name} | {d.get('preset', '-')} | {_fmt(frame_ms(d), 1)} | {_fmt(update_ms(d), 1)} "
                f"| {_fmt(m['build']['frame_ms'], 1)} | {passes} | {mem} "
                f"| {_fmt(d.get('flip'))} | {_fmt(d.get('flip_hdr'))} | {_fmt(d.get('rmse'))} "
                f"| {_fmt(d.get('rmse_surfaces'))} | {_fmt(d.get('ssim'))} "
                f"| {_fmt(d.get('indirect_rmse'))} | {_fmt(d['many']['flip'])} | {_fmt(d['many']['rmse'])} |")

    for name in ("direct_only", "direct_plus_ambient"):
        lines.append(row(f"baseline: {name.replace('_', ' ')}", r["baselines"][name]))
    for c in r["configs"]:
        if c["status"] == "ok":
            lines.append(row(c["name"], c))
        elif c["status"] == "absent" and c.get("reason"):
            lines.append(f"| {c['name']} | {c.get('preset', '')} | absent: {c['reason']} |" + " |" * 12)
        elif c["status"] == "error":
            lines.append(f"| {c['name']} | {c.get('preset', '')} | error: {c.get('error', '')} |" + " |" * 12)
    for s in r["absent"]:
        lines.append(f"| {s} | absent (not built in this version) |" + " |" * 13)
    amb = r["baselines"]["direct_plus_ambient"].get("ambient")
    if amb:
        lines += ["", f"Fitted constant ambient radiance (RGB, vs 1-bounce reference): "
                      f"{', '.join(f'{v:.4g}' for v in amb)}."]
    lines += ["", "Files: pareto.png (error against frame time), images.png (reference | image | FLIP map), "
                  "images/ (each image and FLIP map)."]
    return "\n".join(lines) + "\n"


def write_outputs(out: Path, report: dict[str, Any], refs: Any, base_imgs: dict[str, np.ndarray],
                  base_maps: dict[str, np.ndarray], images: dict[str, dict[str, np.ndarray]], exposure: float,
                  colours: dict[str, str], extra_md: str = "") -> None:
    """Every file of the sweep's report (``extra_md``: the studies' section of report.md); report.json last, so
    its presence means the rest was written."""
    from vbct.metrics import to_srgb8

    out.mkdir(parents=True, exist_ok=True)
    idir = out / "images"
    for key, img in refs.images.items():
        save_rgb8_png(idir / f"reference_{key}.png", to_srgb8(img, exposure))
    entries: list[tuple[str, np.ndarray, np.ndarray]] = []
    for name, img in base_imgs.items():
        save_rgb8_png(idir / f"baseline_{name}.png", to_srgb8(img, exposure))
        save_rgb8_png(idir / f"baseline_{name}_flip.png", _flip_rgb8(base_maps[name]))
        entries.append((f"baseline: {name.replace('_', ' ')}", img, base_maps[name]))
    for name, d in images.items():
        save_rgb8_png(idir / f"{name}.png", to_srgb8(d["vct"], exposure))
        save_rgb8_png(idir / f"{name}_flip.png", _flip_rgb8(d["flip"]))
        entries.append((name, d["vct"], d["flip"]))
    title = f"{report['scene']} {report['size'][0]}x{report['size'][1]}, {report['gl']['renderer']}"
    save_figure(out / "pareto.png", pareto_figure(report["configs"], report["baselines"], title, colours))
    # 56 dpi keeps the grid of every configuration under ~1.5 MB (the per-configuration PNGs are full size).
    save_figure(out / "images.png", images_figure(refs.images["b1"], entries, exposure, title), dpi=56)
    save_text(out / "report.md", markdown(report) + ("\n" + extra_md if extra_md else ""))
    save_json(out / "report.json", report)


def write_study_report(out: Path, report: dict[str, Any], study_md: str) -> None:
    """report.md and report.json of a report without the sweep (``--studies`` without ``sweep``)."""
    head = (f"# vbct report: studies\n\nGL: {report['gl']['renderer']} ({report['gl']['version']}); clock: "
            f"{report['clock']}; {report['seconds']} s.\n\n")
    save_text(out / "report.md", head + study_md)
    save_json(out / "report.json", report)


