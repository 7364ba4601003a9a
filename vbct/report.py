"""``vbct report``: error against run time for a sweep of voxel structures, in one process on one machine.

For one scene and camera:

1. Path-traced references (vbct.reference, cached): bounces 0 (direct only), 1 (what VCT approximates: one
   diffuse bounce) and 'many' (full GI, how far VCT is from the real thing).
2. Two structure-free baselines, rendered by the same rasterizer without a voxel structure: direct light
   only, and direct plus the constant ambient term fitted (least squares) to each reference, the best a
   renderer without voxels can do. Every VCT number stands beside them, so it says what the voxels buy.
3. Every sweep configuration (structure x voxels x cones) gets its own Renderer on one shared GL context:
   the first frame is the structure build (shaders of that structure are JIT-compiled beforehand by a tiny
   warm-up renderer, so the first frame measures building, not llvmpipe's compiler), then ``--frames``
   steady-state frames are timed (medians reported). The same renderer then renders direct light only (the
   composite's terms switched to 'direct'), which gives the indirect term VCT(with) - VCT(direct only),
   compared with ref(1 bounce) - ref(0 bounces).
4. Metrics against the 1-bounce reference: FLIP (LDR, on the project tone map), HDR-FLIP, RMSE (linear),
   SSIM, the indirect-term RMSE; against the 'many' reference: FLIP and RMSE.

Structures registered (vbct.structures.registry) but not built in this version are reported as absent (no
numbers), never approximated. A configuration that fails (e.g. NaN in the image) is reported as an error
row and the command exits 1 after writing everything else.

Outputs in --out (each written atomically: temporary file, then os.replace): report.json, report.md,
pareto.png (error against frame time: one curve per structure and cone count over voxels, the baselines as
horizontal lines with a marker at their own frame time), images.png (reference | image | FLIP map for every
configuration and both baselines) and per-image PNGs under images/.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import statistics
import sys
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from vbct.argtypes import add_memory_budget_option, image_size, positive_float, positive_int
from vbct.errors import VbctError
from vbct.outputs import save_rgb8_png, save_text, write_atomic

MIB = 1024 * 1024
DEFAULT_SWEEP: dict[str, list[Any]] = {"structures": ["dense", "dense-aniso", "clipmap", "svo"],
                                       "voxels": [64, 128, 256], "cones": [4, 6, 9]}
SWEEP_HELP = "structures=dense,dense-aniso,clipmap,svo voxels=64,128,256 cones=4,6,9"


def structure_of(name: str) -> tuple[str, dict[str, Any]]:
    """The real structure behind a sweep name (a structure or a registered variant), and the settings its
    variant changes."""
    from vbct.structures import report_variants

    v = report_variants().get(name)
    return (v.structure, dict(v.changes)) if v is not None else (name, {})
REFERENCE_BOUNCES: tuple[int | str, ...] = (0, 1, "many")


# ------------------------------------------------------------------------------------------------ sweep
def _parse_int_list(key: str, text: str, lo: int, hi: int, power_of_two: bool = False) -> list[int]:
    out = []
    for item in text.split(","):
        item = item.strip()
        try:
            v = int(item)
        except ValueError:
            raise VbctError(f"--sweep {key}={text}: '{item}' is not a whole number; use e.g. {key}=64,128") from None
        if not lo <= v <= hi or (power_of_two and v & (v - 1)):
            what = f"a power of two from {lo} to {hi}" if power_of_two else f"{lo}..{hi}"
            raise VbctError(f"--sweep {key}={text}: {v} is out of range; use {what}")
        out.append(v)
    return out


def parse_sweep(tokens: list[str] | None) -> dict[str, list[Any]]:
    """``["structures=dense,svo", "voxels=64,128", "cones=4"]`` -> {key: values}; missing keys keep the
    defaults. Any unknown key or value raises one VbctError line naming it and what is allowed."""
    from vbct.structures import report_variants

    sweep = {k: list(v) for k, v in DEFAULT_SWEEP.items()}
    seen: set[str] = set()
    for tok in tokens or []:
        key, sep, text = tok.partition("=")
        key = key.strip().lower()
        key = {"structure": "structures", "voxel": "voxels", "cone": "cones"}.get(key, key)
        if not sep or not text.strip():
            raise VbctError(f"--sweep {tok!r}: use KEY=V1,V2,... with KEY one of {', '.join(DEFAULT_SWEEP)} "
                            f"(e.g. --sweep {SWEEP_HELP})")
        if key not in DEFAULT_SWEEP:
            raise VbctError(f"--sweep {tok}: unknown key '{key}'; use {', '.join(DEFAULT_SWEEP)}")
        if key in seen:
            raise VbctError(f"--sweep {tok}: '{key}' given twice; list all values once, comma-separated")
        seen.add(key)
        if key == "structures":
            names = [s.strip().lower() for s in text.split(",") if s.strip()]
            known = report_variants()
            bad = [s for s in names if s not in known]
            if bad or not names:
                raise VbctError(f"--sweep structures={text}: unknown structure '{(bad or [text])[0]}'; "
                                f"use {', '.join(known)}")
            sweep[key] = list(dict.fromkeys(names))
        elif key == "voxels":
            sweep[key] = list(dict.fromkeys(_parse_int_list(key, text, 8, 512, power_of_two=True)))
        else:
            sweep[key] = list(dict.fromkeys(_parse_int_list(key, text, 1, 32)))
    return sweep


@dataclass
class Config:
    structure: str
    voxels: int
    cones: int

    @property
    def name(self) -> str:
        return f"{self.structure}-v{self.voxels}-c{self.cones}"


def sweep_configs(sweep: dict[str, list[Any]]) -> list[Config]:
    return [Config(s, v, c) for s in sweep["structures"] for v in sweep["voxels"] for c in sweep["cones"]]


# ------------------------------------------------------------------------------------------------ output
def _write_figure(path: Path, fig: Any, dpi: int = 100) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    write_atomic(path, lambda f: f.write(buf.getvalue()))


def _flip_rgb8(err: np.ndarray) -> np.ndarray:
    """FLIP error map (H, W) in [0, 1] -> magma-coloured RGB8 (FLIP's own convention)."""
    from matplotlib import colormaps

    return np.round(colormaps["magma"](np.clip(err, 0.0, 1.0))[..., :3] * 255.0).astype(np.uint8)


def _finite(x: Any) -> Any:
    """JSON-safe: numpy scalars to Python, non-finite floats to None (never written as NaN)."""
    if isinstance(x, dict):
        return {str(k): _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    if isinstance(x, np.ndarray):
        return _finite(x.tolist())
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


# ------------------------------------------------------------------------------------------------ progress
class Progress:
    """A one-line progress bar on stderr (redrawn in place on a terminal, one line per step otherwise)."""

    def __init__(self, total: int, stream: IO[str] | None = None, width: int = 24) -> None:
        self.total = max(total, 1)
        self.done = 0
        self.stream = stream or sys.stderr
        self.width = width
        self.t0 = _time.perf_counter()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def _draw(self, label: str, end: str) -> None:
        filled = round(self.width * self.done / self.total)
        bar = "#" * filled + "-" * (self.width - filled)
        line = f"[{bar}] {self.done}/{self.total} {_time.perf_counter() - self.t0:6.1f} s  {label}"
        if self.tty:
            self.stream.write("\r\x1b[2K" + line + end)
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def start(self, label: str) -> None:
        if self.tty:
            self._draw(label + " ...", "")

    def step(self, label: str) -> None:
        self.done += 1
        self._draw(label, "\n" if self.done >= self.total and self.tty else "")

    def note(self, message: str) -> None:
        if self.tty:
            self.stream.write("\r\x1b[2K")
        self.stream.write(message + "\n")
        self.stream.flush()


# ------------------------------------------------------------------------------------------------ metrics
def read_gbuffer(renderer: Any, name: str) -> np.ndarray:
    """A G-buffer texture of the last frame as (H, W, C) float32 (8-bit ones scaled to [0, 1]), row 0 at the top."""
    tex = renderer.resource("gbuffer").textures[name]
    w, h = tex.size
    dtype = {"f1": np.uint8, "f2": np.float16, "f4": np.float32}[tex.dtype]
    data = np.frombuffer(tex.read(), dtype=dtype).reshape(h, w, tex.components).astype(np.float32)
    if dtype is np.uint8:
        data /= 255.0
    return np.ascontiguousarray(np.flipud(data))


def surface_mask(emission: np.ndarray, dilate: int = 1) -> np.ndarray:
    """(H, W) bool: pixels that are not emitters, nor within ``dilate`` pixels of one (the reference
    antialiases an emitter's edge over its pixels, the rasterizer does not: those pixels differ by ~L)."""
    from scipy import ndimage

    em = np.asarray(emission)[..., :3].max(axis=2) > 0.0
    if dilate <= 0:
        return ~em
    return ~ndimage.binary_dilation(em, structure=ndimage.generate_binary_structure(2, 1), iterations=dilate)


def image_metrics(img: np.ndarray, ref: np.ndarray, exposure: float,
                  surfaces: np.ndarray | None = None) -> tuple[dict[str, float], np.ndarray]:
    """FLIP (LDR, mean), HDR-FLIP, RMSE (all pixels), RMSE over ``surfaces`` (emitters excluded: in the
    Cornell box the light's edge pixels alone set the all-pixel RMSE), SSIM; and the LDR FLIP map."""
    from vbct.metrics import flip_hdr, flip_ldr, rmse, ssim

    flip, flip_map = flip_ldr(img, ref, exposure)
    out = {"flip": flip, "flip_hdr": flip_hdr(img, ref)[0], "rmse": rmse(img, ref), "ssim": ssim(img, ref, exposure)}
    if surfaces is not None and surfaces.any():
        diff = img.astype(np.float64)[surfaces] - ref.astype(np.float64)[surfaces]
        out["rmse_surfaces"] = float(np.sqrt(np.mean(diff * diff)))
    return out, flip_map


@dataclass
class References:
    images: dict[str, np.ndarray]  # "b0", "b1", "many"
    meta: dict[str, dict[str, Any]]

    @property
    def indirect(self) -> np.ndarray:
        return self.images["b1"] - self.images["b0"]


def _timing(results: list[Any]) -> dict[str, Any]:
    """Median frame and per-pass times over the steady-state frames (robust against a stray slow frame)."""
    frame = statistics.median(r.frame_ms for r in results)
    names = list(dict.fromkeys(n for r in results for n in r.passes))
    passes = {n: statistics.median(r.passes.get(n, 0.0) for r in results) for n in names}
    return {"frame_ms": frame, "frame_ms_min": min(r.frame_ms for r in results),
            "frame_ms_max": max(r.frame_ms for r in results), "wall_ms": statistics.median(r.wall_ms for r in results),
            "passes_ms": passes, "skipped_passes": results[-1].skipped, "frames": len(results)}


def _memory(result: Any, structure: str | None) -> dict[str, Any]:
    mem = dict(result.memory_bytes)
    return {"memory_bytes": mem, "memory_total_bytes": sum(mem.values()),
            "structure_bytes": mem.get(structure, 0) if structure else 0}


@dataclass
class Sweep:
    """Runs everything on one GL context; the pieces are separate so tests can drive them."""

    scene: Any
    width: int
    height: int
    spp: int
    frames: int = 5
    exposure: float = 1.0
    cache_dir: Path | None = None
    use_cache: bool = True
    progress: Progress | None = None
    gpu: Any = None
    memory_budget: int | None = None  # --memory-budget: bytes, None (unlimited) or AUTO_BUDGET (driver default)
    warm: set[tuple[str, tuple[tuple[str, Any], ...]]] = field(default_factory=set)
    surfaces: np.ndarray | None = None  # (H, W) non-emitter pixels, from the baseline's G-buffer

    def note(self, msg: str) -> None:
        if self.progress:
            self.progress.note(msg)

    def _settings(self, **kw: Any) -> Any:
        from vbct.renderer import RenderSettings

        return RenderSettings.create(width=self.width, height=self.height, exposure=self.exposure,
                                     memory_budget=self.memory_budget, **kw)

    def references(self) -> References:
        from vbct.reference import render_reference_info

        images, meta = {}, {}
        for b in REFERENCE_BOUNCES:
            key = "many" if b == "many" else f"b{b}"
            if self.progress:
                self.progress.start(f"reference bounces={b}")
            t0 = _time.perf_counter()
            img, m = render_reference_info(self.scene, self.width, self.height, self.spp, b,
                                           cache_dir=self.cache_dir, use_cache=self.use_cache)
            images[key] = img
            meta[key] = {"bounces": b, "spp": self.spp, "variant": m.get("variant"),
                         "integrator": m.get("integrator"), "cache_hit": bool(m.get("cache_hit")),
                         "render_s": m.get("render_s"), "seconds": round(_time.perf_counter() - t0, 3),
                         "notes": m.get("notes", [])}
            if self.progress:
                self.progress.step(f"reference bounces={b}" + (" (cached)" if m.get("cache_hit") else ""))
        return References(images, meta)

    def _frames(self, renderer: Any) -> tuple[Any, list[Any]]:
        first = renderer.render()
        steady = [renderer.render() for _ in range(self.frames)]
        return first, steady

    def baseline(self, refs: References) -> tuple[dict[str, Any], dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Direct-only and direct + fitted ambient, from a renderer without a voxel structure: (metrics per
        baseline, FLIP maps, images)."""
        from vbct.metrics import fit_constant_ambient, flip_ldr, indirect_error, rmse
        from vbct.renderer import Renderer

        if self.progress:
            self.progress.start("baselines (no structure)")
        with Renderer(self.scene, self._settings(structure="none"), gpu=self.gpu) as r:
            r.render()  # JIT warm-up of the shared passes
            first, steady = self._frames(r)
            direct = steady[-1].hdr
            r.configure(view="albedo")  # the composite's albedo view is the G-buffer albedo, linear
            albedo = r.render().hdr
            self.surfaces = surface_mask(read_gbuffer(r, "g_emission"))
            timing, mem = _timing(steady), _memory(steady[-1], None)
        ref1, ref_many = refs.images["b1"], refs.images["many"]
        # Fit on surfaces only: emitter pixels (and their antialiased edges) carry no ambient and would
        # dominate the least squares with radiance differences of ~10 in the Cornell box.
        c1 = fit_constant_ambient(ref1, direct, albedo, self.surfaces)
        c_many = fit_constant_ambient(ref_many, direct, albedo, self.surfaces)
        imgs = {"direct_only": direct, "direct_plus_ambient": (direct + albedo * c1).astype(np.float32)}
        many_imgs = {"direct_only": direct, "direct_plus_ambient": (direct + albedo * c_many).astype(np.float32)}
        out: dict[str, Any] = {}
        maps: dict[str, np.ndarray] = {}
        for name, img in imgs.items():
            m, fmap = image_metrics(img, ref1, self.exposure, self.surfaces)
            maps[name] = fmap
            m["indirect_rmse"] = indirect_error(img, direct, ref1, refs.images["b0"])
            mi = many_imgs[name]
            m["many"] = {"flip": flip_ldr(mi, ref_many, self.exposure)[0], "rmse": rmse(mi, ref_many)}
            out[name] = {"name": name, **m, **timing, "first_frame_ms": first.frame_ms, **mem}
        out["direct_plus_ambient"]["ambient"] = c1.tolist()
        out["direct_plus_ambient"]["ambient_many"] = c_many.tolist()
        out["direct_plus_ambient"]["many"]["note"] = "ambient refitted to the 'many' reference"
        if self.progress:
            self.progress.step("baselines")
        return out, maps, imgs

    def warm_up(self, structure: str, variant: dict[str, Any] | None = None) -> None:
        """Compile (llvmpipe JIT) this structure's shaders once with a tiny lattice, so the first frame of
        each configuration measures the structure build, not the compiler."""
        from vbct.renderer import Renderer

        variant = variant or {}
        key = (structure, tuple(sorted(variant.items())))
        if key in self.warm:
            return
        t0 = _time.perf_counter()
        with Renderer(self.scene, self._settings(structure=structure, voxels=16, cones=1, **variant),
                      gpu=self.gpu) as r:
            r.render()
        self.warm.add(key)
        self.note(f"{structure}: shaders compiled in {_time.perf_counter() - t0:.1f} s (warm-up, not timed)")

    def config(self, cfg: Config, refs: References) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        from vbct.metrics import flip_ldr, indirect_error, rmse
        from vbct.renderer import Renderer

        structure, variant = structure_of(cfg.structure)
        self.warm_up(structure, variant)
        settings = self._settings(structure=structure, voxels=cfg.voxels, cones=cfg.cones, **variant)
        t0 = _time.perf_counter()
        with Renderer(self.scene, settings, gpu=self.gpu) as r:
            setup_ms = (_time.perf_counter() - t0) * 1000.0
            first, steady = self._frames(r)
            vct = steady[-1].hdr
            timing, mem = _timing(steady), _memory(steady[-1], structure)
            # The same renderer without its bounce terms (diffuse, specular). AO stays: it occludes the sky,
            # which the 0-bounce reference also sees occluded, so the difference is the bounce alone.
            r.configure(terms=("direct", "ao"))
            vct_direct = r.render().hdr
            stats = steady[-1].stats.get(structure, {})
        ref1 = refs.images["b1"]
        m, fmap = image_metrics(vct, ref1, self.exposure, self.surfaces)
        m["indirect_rmse"] = indirect_error(vct, vct_direct, ref1, refs.images["b0"])
        m["many"] = {"flip": flip_ldr(vct, refs.images["many"], self.exposure)[0],
                     "rmse": rmse(vct, refs.images["many"])}
        row = {"name": cfg.name, "structure": cfg.structure, "voxels": cfg.voxels, "cones": cfg.cones,
               "status": "ok", **m, **timing, "setup_ms": setup_ms, "first_frame_ms": first.frame_ms,
               "first_passes_ms": dict(first.passes), "first_wall_ms": first.wall_ms, **mem,
               "structure_stats": stats}
        return row, {"vct": vct, "vct_direct": vct_direct, "flip": fmap}


# ------------------------------------------------------------------------------------------------ figures
_STYLES = ["-", "--", ":", "-."]


def _colour(name: str) -> str:
    from vbct.structures import report_variants

    v = report_variants().get(name)
    return v.colour if v is not None else "tab:purple"


def pareto_figure(rows: list[dict[str, Any]], baselines: dict[str, Any], title: str) -> Any:
    from matplotlib.figure import Figure
    from matplotlib.ticker import FuncFormatter

    fig = Figure(figsize=(11, 4.6), layout="constrained")
    axes = fig.subplots(1, 2)
    ok = [r for r in rows if r["status"] == "ok"]
    cones = sorted({r["cones"] for r in ok})
    for ax, key, label in ((axes[0], "flip", "FLIP (vs 1-bounce reference)"),
                           (axes[1], "indirect_rmse", "indirect-term RMSE (linear)")):
        for s in dict.fromkeys(r["structure"] for r in ok):
            for i, c in enumerate(cones):
                pts = sorted((r for r in ok if r["structure"] == s and r["cones"] == c), key=lambda r: r["voxels"])
                if not pts:
                    continue
                xs, ys = [p["frame_ms"] for p in pts], [p[key] for p in pts]
                ax.plot(xs, ys, _STYLES[i % len(_STYLES)], marker="o", color=_colour(s),
                        label=f"{s}, {c} cones")
                for p in pts:
                    ax.annotate(str(p["voxels"]), (p["frame_ms"], p[key]), textcoords="offset points",
                                xytext=(4, 4), fontsize=7)
        for name, colour, mk in (("direct_only", "black", "s"), ("direct_plus_ambient", "tab:red", "D")):
            b = baselines[name]
            ax.axhline(b[key], color=colour, linestyle="--", linewidth=1.0)
            ax.plot([b["frame_ms"]], [b[key]], mk, color=colour, label=name.replace("_", " "))
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
        ax.xaxis.set_minor_formatter(FuncFormatter(lambda v, _pos: f"{v:g}" if f"{v:g}"[0] in "1235" else ""))
        ax.set_xlabel("steady-state frame time (ms, log)")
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
             f"{r['reference']['b1']['variant']}, {r['spp']} spp. Frame times are medians of {r['frames']} "
             "steady-state frames after the first (build) frame. Errors vs the 1-bounce reference unless "
             "marked 'many' (unlimited bounces). Indirect RMSE: (image - the same render without its bounce "
             "terms; direct light and the AO-occluded sky stay) vs (ref 1 bounce - ref 0 bounces). RMSE surfaces: "
             "linear RMSE without emitter pixels (and a 1-pixel "
             "border around them), where the reference's antialiased light edges would dominate.", "",
             "| configuration | frame ms | build ms | per-pass ms | memory MiB (structure / total) | FLIP | "
             "HDR-FLIP | RMSE | RMSE surfaces | SSIM | indirect RMSE | FLIP many | RMSE many |",
             "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]

    def row(name: str, d: dict[str, Any]) -> str:
        passes = ", ".join(f"{k} {v:.1f}" for k, v in d.get("passes_ms", {}).items())
        mem = f"{d.get('structure_bytes', 0) / MIB:.1f} / {d.get('memory_total_bytes', 0) / MIB:.1f}"
        return (f"| {name} | {_fmt(d.get('frame_ms'), 1)} | {_fmt(d.get('first_frame_ms'), 1)} | {passes} | {mem} "
                f"| {_fmt(d.get('flip'))} | {_fmt(d.get('flip_hdr'))} | {_fmt(d.get('rmse'))} "
                f"| {_fmt(d.get('rmse_surfaces'))} | {_fmt(d.get('ssim'))} "
                f"| {_fmt(d.get('indirect_rmse'))} | {_fmt(d['many']['flip'])} | {_fmt(d['many']['rmse'])} |")

    for name in ("direct_only", "direct_plus_ambient"):
        lines.append(row(f"baseline: {name.replace('_', ' ')}", r["baselines"][name]))
    for c in r["configs"]:
        if c["status"] == "ok":
            lines.append(row(c["name"], c))
        elif c["status"] == "error":
            lines.append(f"| {c['name']} | error: {c.get('error', '')} |" + " |" * 11)
    for s in r["absent"]:
        lines.append(f"| {s} | absent (not built in this version) |" + " |" * 11)
    amb = r["baselines"]["direct_plus_ambient"].get("ambient")
    if amb:
        lines += ["", f"Fitted constant ambient radiance (RGB, vs 1-bounce reference): "
                      f"{', '.join(f'{v:.4g}' for v in amb)}."]
    lines += ["", "Files: pareto.png (error against frame time), images.png (reference | image | FLIP map), "
                  "images/ (each image and FLIP map)."]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------------ command
def add_report_parser(subparsers: Any) -> argparse.ArgumentParser:
    """The ``report`` sub-command (``subparsers`` from ArgumentParser.add_subparsers)."""
    from vbct.scene.builtin import DEFAULT_SCENE

    p = subparsers.add_parser("report", help="error against run time: sweep structures/voxels/cones against a "
                                             "path-traced reference; JSON, Markdown and PNG plots")
    p.add_argument("--scene", default=DEFAULT_SCENE, help=f"scene name or file (default {DEFAULT_SCENE})")
    p.add_argument("--assets", metavar="DIR", help="external asset root (default $VBCT_ASSETS, else ../shared/scenes)")
    p.add_argument("--size", type=image_size, default=(320, 180), metavar="WxH", help="image size (default 320x180)")
    p.add_argument("--spp", type=positive_int, default=256, metavar="N",
                   help="reference samples per pixel (default 256)")
    p.add_argument("--sweep", nargs="+", metavar="KEY=V,...", default=None,
                   help=f"configurations to run (default: {SWEEP_HELP})")
    p.add_argument("--frames", type=positive_int, default=5, metavar="N",
                   help="steady-state frames timed per configuration after the build frame (default 5)")
    p.add_argument("--exposure", type=positive_float, default=1.0, metavar="E", help="tone-map exposure")
    p.add_argument("--cache-dir", metavar="DIR", help="reference cache (default $VBCT_CACHE/reference)")
    p.add_argument("--no-cache", action="store_true", help="always path-trace the references")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    add_memory_budget_option(p)
    p.set_defaults(func=run_report)
    return p


def run_report(args: argparse.Namespace) -> int:
    """Run the sweep and write the report; 0 when every built configuration rendered, 1 if any failed."""
    import importlib.util

    for mod, pkg in (("mitsuba", "mitsuba"), ("flip_evaluator", "flip-evaluator"), ("skimage", "scikit-image"),
                     ("matplotlib", "matplotlib")):
        if importlib.util.find_spec(mod) is None:
            raise VbctError(f"vbct report needs {pkg}, which is not installed: pip install 'vbct[reference]'")
    from vbct.argtypes import AUTO_BUDGET
    from vbct.gl import Gpu
    from vbct.scenes import load_scene
    from vbct.structures import available_structures

    sweep = parse_sweep(getattr(args, "sweep", None))
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise VbctError(f"--out {out}: exists and is not a folder; give a folder for the report files")
    w, h = args.size
    if min(w, h) < 16:
        raise VbctError(f"--size {w}x{h}: the report needs at least 16x16 pixels (SSIM's window, FLIP's filters)")
    scene = load_scene(args.scene, getattr(args, "assets", None))
    available = set(available_structures())
    configs = sweep_configs(sweep)
    runnable = [c for c in configs if structure_of(c.structure)[0] in available]
    absent = [s for s in sweep["structures"] if structure_of(s)[0] not in available]
    progress = Progress(len(REFERENCE_BOUNCES) + 1 + len(runnable))
    if absent:
        progress.note(f"absent (not built in this version): {', '.join(absent)}")
    t_start = _time.perf_counter()
    gpu = Gpu.create()
    try:
        sw = Sweep(scene, w, h, args.spp, frames=args.frames, exposure=args.exposure,
                   cache_dir=Path(args.cache_dir) if getattr(args, "cache_dir", None) else None,
                   use_cache=not getattr(args, "no_cache", False), progress=progress, gpu=gpu,
                   memory_budget=getattr(args, "memory_budget", AUTO_BUDGET))
        refs = sw.references()
        baselines, base_maps, base_imgs = sw.baseline(refs)
        rows: list[dict[str, Any]] = []
        images: dict[str, dict[str, np.ndarray]] = {}
        failed = 0
        for cfg in configs:
            if structure_of(cfg.structure)[0] not in available:
                rows.append({"name": cfg.name, "structure": cfg.structure, "voxels": cfg.voxels, "cones": cfg.cones,
                             "status": "absent"})
                continue
            progress.start(cfg.name)
            try:
                row, imgs = sw.config(cfg, refs)
            except VbctError as e:  # e.g. NaN in the image, a structure refusing these settings
                failed += 1
                row, imgs = ({"name": cfg.name, "structure": cfg.structure, "voxels": cfg.voxels, "cones": cfg.cones,
                              "status": "error", "error": str(e).splitlines()[0] if str(e) else type(e).__name__},
                             {})
                progress.note(f"{cfg.name}: error: {row['error']}")
            rows.append(row)
            if imgs:
                images[cfg.name] = imgs
            progress.step(cfg.name + (f" {row['frame_ms']:.1f} ms, FLIP {row['flip']:.3f}" if imgs else " failed"))
        caps = gpu.caps
        clock = gpu.clock.name
    finally:
        gpu.release()
        gpu.ctx.release()

    report = {
        "scene": scene.name, "size": [w, h], "spp": args.spp, "frames": args.frames, "exposure": args.exposure,
        "sweep": sweep, "gl": {"renderer": caps.renderer, "version": caps.version}, "clock": clock,
        "reference": refs.meta, "baselines": baselines, "configs": rows, "absent": absent,
        "available_structures": sorted(available), "seconds": round(_time.perf_counter() - t_start, 2),
        "files": ["report.json", "report.md", "pareto.png", "images.png"],
    }
    _write_outputs(out, report, refs, base_imgs, base_maps, images, args.exposure)
    progress.note(f"wrote {out}/report.json, report.md, pareto.png, images.png, images/ "
                  f"({len([r for r in rows if r['status'] == 'ok'])} configurations, "
                  f"{len(absent)} absent structure(s), {failed} failed) in {report['seconds']:.1f} s")
    return 1 if failed else 0


def _write_outputs(out: Path, report: dict[str, Any], refs: References, base_imgs: dict[str, np.ndarray],
                   base_maps: dict[str, np.ndarray], images: dict[str, dict[str, np.ndarray]],
                   exposure: float) -> None:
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
    _write_figure(out / "pareto.png", pareto_figure(report["configs"], report["baselines"], title))
    # 56 dpi keeps the grid of every configuration under ~1.5 MB (the per-configuration PNGs are full size).
    _write_figure(out / "images.png", images_figure(refs.images["b1"], entries, exposure, title), dpi=56)
    text = json.dumps(_finite(report), indent=2) + "\n"
    save_text(out / "report.md", markdown(report))
    save_text(out / "report.json", text)


__all__ = ["Config", "Progress", "Sweep", "add_report_parser", "markdown", "parse_sweep", "run_report",
           "sweep_configs"]
