"""``vbct report``: error against run time for a sweep of voxel structures, in one process on one machine.

For one scene and camera:

1. Path-traced references (vbct.reference, cached): bounces 0 (direct only), 1 (what VCT approximates: one
   diffuse bounce) and 'many' (full GI, how far VCT is from the real thing).
2. Two structure-free baselines, rendered by the same rasterizer without a voxel structure: direct light
   only, and direct plus the constant ambient term fitted (least squares) to each reference, the best a
   renderer without voxels can do. Every VCT number stands beside them, so it says what the voxels buy.
3. Every sweep configuration (vbct.report_sweep: a sweep name from the structure registry's report variants x
   voxels, then the ``reference`` preset x cones and every other preset with its own bundle) is measured by
   the one harness (vbct.harness) on one shared ``Gpu``: compile frame, build frame (reported as ``build``),
   ``--warmup`` frames, ``--frames`` timed frames under ``--scenario`` (default ``both``: camera on its path
   and every object moving, so frame times include the structure updates a user's frame pays). The image
   compared is a still frame at the reference's pose (a temporal preset's after ``ACCUMULATE`` still frames
   there, the converged image it is meant to give). The same renderer then renders
   without its bounce terms (``Renderer.configure(terms=...)``), which gives the indirect term VCT(with) -
   VCT(without), compared with ref(1 bounce) - ref(0 bounces).
4. Metrics against the 1-bounce reference: FLIP (LDR, on the project tone map), HDR-FLIP, RMSE (linear),
   SSIM, the indirect-term RMSE; against the 'many' reference: FLIP and RMSE.

Registered structures that are not built in this version are reported as absent (no numbers), never
approximated; so is a configuration its structure refuses before the first frame (crassin voxels outside the
dense grid), with the structure's one-line reason. A configuration that fails (e.g. NaN in the image) is
reported as an error row and the command exits 1 after writing everything else. Files: vbct.report_output;
the studies (--studies: convergence, leak, phase, bounces): vbct.report_studies.
"""

from __future__ import annotations

import argparse
import logging
import time as _time
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vbct.argtypes import add_memory_budget_option, positive_float, positive_int
from vbct.command_options import add_measure_options, add_scene_options, add_shadow_size_option, shadow_size_given
from vbct.errors import VbctError
from vbct.render_options import add_settings_options, settings_given
from vbct.report_pixels import block_max, read_gbuffer, surface_mask
from vbct.report_study_base import add_study_options
from vbct.report_sweep import (
    SWEEP_HELP,
    Config,
    default_sweep,
    parse_sweep,
    report_variants,
    structure_of,
    sweep_configs,
)

log = logging.getLogger(__name__)
REFERENCE_BOUNCES: tuple[int | str, ...] = (0, 1, "many")
# A temporally accumulating preset is compared after this many still frames at the reference's pose (issue 12:
# "on still frames after 16 accumulated frames"); its frame time is that of the moving frames before them.
ACCUMULATE = 16
# --quick: a small sweep (every sweep name, one lattice, one cone count, the reference and interactive presets)
# in under a minute on llvmpipe.
# Its sun cascades are 512^2: with the camera and objects moving they are redrawn every frame, and 4 x 2048^2
# draws were ~90 % of a quick report's time.
QUICK = {"size": (48, 48), "spp": 16, "voxels": [32], "cones": [4], "presets": ["reference", "interactive"],
         "frames": 2, "warmup": 1, "accumulate": 4, "shadow_size": 512}
DEFAULTS = {"size": (320, 180), "spp": 256, "frames": 5, "warmup": 1}  # of the options --quick changes


# ------------------------------------------------------------------------------------------------ metrics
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


class RefusedError(VbctError):
    """A structure refused a configuration before its first frame (a voxel model it does not hold): the row is
    absent, with this reason, not an error."""


@dataclass
class References:
    images: dict[str, np.ndarray]  # "b0", "b1", "many"
    meta: dict[str, dict[str, Any]]

    @property
    def indirect(self) -> np.ndarray:
        return self.images["b1"] - self.images["b0"]


@dataclass
class Sweep:
    """Runs everything on one harness Session (one GL context); the pieces are separate so tests can drive
    them."""

    scene: Any
    width: int
    height: int
    spp: int
    session: Any  # vbct.harness.Session
    plan: Any  # vbct.harness.Plan
    exposure: float = 1.0
    cache_dir: Path | None = None
    use_cache: bool = True
    memory_budget: int | None = None  # --memory-budget: bytes, None (unlimited) or AUTO_BUDGET (driver default)
    surfaces: np.ndarray | None = None  # (H, W) non-emitter pixels, from the baseline's G-buffer
    materials: str = "full"  # --materials: the rasterizer's and the references' (vbct.scene.materials)
    ssaa: int = 1  # --ssaa: the rasterizer's supersampling (the references are box-filtered already)
    accumulate: int = ACCUMULATE  # still frames a temporal preset accumulates before its compared image
    shadow_size: int | None = None  # --shadow-size: the camera view's sun cascades (None: the default)

    def _settings(self, **kw: Any) -> Any:
        from vbct.settings import RenderSettings

        if self.shadow_size is not None:
            kw = {"shadow_size": self.shadow_size, **kw}
        return RenderSettings.create(width=self.width, height=self.height, exposure=self.exposure,
                                     memory_budget=self.memory_budget, materials=self.materials, ssaa=self.ssaa,
                                     **kw)

    def references(self) -> References:
        from vbct.reference import render_reference_info

        images, meta = {}, {}
        for b in REFERENCE_BOUNCES:
            key = "many" if b == "many" else f"b{b}"
            t0 = _time.perf_counter()
            img, m = render_reference_info(self.scene, self.width, self.height, self.spp, b,
                                           cache_dir=self.cache_dir, use_cache=self.use_cache,
                                           materials=self.materials)
            images[key] = img
            meta[key] = {"bounces": b, "spp": self.spp, "variant": m.get("variant"),
                         "integrator": m.get("integrator"), "cache_hit": bool(m.get("cache_hit")),
                         "render_s": m.get("render_s"), "seconds": round(_time.perf_counter() - t0, 3),
                         "notes": m.get("notes", [])}
            log.debug("reference bounces=%s%s", b, " (cached)" if m.get("cache_hit") else "")
        return References(images, meta)

    def _measure(self, renderer: Any, setup_ms: float, compile_ms: float | None) -> tuple[Any, np.ndarray]:
        """The harness measurement, and a still frame at the reference's pose (the last timed frame when the
        scenario is still)."""
        from vbct.harness import measure

        m = measure(renderer, self.plan, setup_ms=setup_ms, compile_ms=compile_ms)
        still = self.accumulated(renderer)
        if self.plan.scenario == "still" and still == 1:
            return m, m.last.hdr
        for _ in range(still):  # a temporal preset accumulates at the pose it is compared at
            hdr = renderer.render(time=self.plan.time, camera=self.scene.camera).hdr
        return m, hdr

    def accumulated(self, renderer: Any) -> int:
        """Still frames rendered at the reference's pose before the compared image."""
        return self.accumulate if renderer.settings.trace.temporal == "on" else 1

    def _render_with(self, renderer: Any, **changes: Any) -> np.ndarray:
        renderer.configure(**changes)  # the graph retunes or rebuilds itself
        return renderer.render(time=self.plan.time, camera=self.scene.camera).hdr

    def baseline(self, refs: References) -> tuple[dict[str, Any], dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Direct-only and direct + fitted ambient, from a renderer without a voxel structure: (metrics per
        baseline, FLIP maps, images)."""
        from vbct.metrics import fit_constant_ambient

        with self.session.renderer(self.scene, self._settings(structure="none")) as (r, setup_ms, compile_ms):
            m, direct = self._measure(r, setup_ms, compile_ms)
            albedo = self._render_with(r, view="albedo")  # the composite's albedo view: G-buffer albedo, linear
            self.surfaces = surface_mask(block_max(read_gbuffer(r, "g_emission"), self.ssaa))
        # Fit on surfaces only: emitter pixels (and their antialiased edges) carry no ambient and would
        # dominate the least squares with radiance differences of ~10 in the Cornell box.
        c1 = fit_constant_ambient(refs.images["b1"], direct, albedo, self.surfaces)
        c_many = fit_constant_ambient(refs.images["many"], direct, albedo, self.surfaces)
        imgs = {"direct_only": direct, "direct_plus_ambient": (direct + albedo * c1).astype(np.float32)}
        many = {"direct_only": direct, "direct_plus_ambient": (direct + albedo * c_many).astype(np.float32)}
        out: dict[str, Any] = {}
        maps: dict[str, np.ndarray] = {}
        for name, img in imgs.items():
            metrics, maps[name] = self._metrics(img, direct, refs, many[name])
            out[name] = {"name": name, **metrics, "measurement": m.as_dict()}
        out["direct_plus_ambient"]["ambient"] = c1.tolist()
        out["direct_plus_ambient"]["ambient_many"] = c_many.tolist()
        out["direct_plus_ambient"]["many"]["note"] = "ambient refitted to the 'many' reference"
        return out, maps, imgs

    def _metrics(self, img: np.ndarray, without_bounce: np.ndarray, refs: References,
                 img_many: np.ndarray | None = None) -> tuple[dict[str, Any], np.ndarray]:
        from vbct.metrics import flip_ldr, indirect_error, rmse

        ref1, ref_many = refs.images["b1"], refs.images["many"]
        img_many = img if img_many is None else img_many
        m, fmap = image_metrics(img, ref1, self.exposure, self.surfaces)
        m["indirect_rmse"] = indirect_error(img, without_bounce, ref1, refs.images["b0"])
        m["many"] = {"flip": flip_ldr(img_many, ref_many, self.exposure)[0], "rmse": rmse(img_many, ref_many)}
        return m, fmap

    def _renderer(self, stack: ExitStack, settings: Any) -> tuple[Any, float, float | None]:
        """The session's renderer for ``settings``; RefusedError when the structure refuses them before a frame."""
        from vbct.renderer import NumericalError

        try:
            return stack.enter_context(self.session.renderer(self.scene, settings))
        except NumericalError:
            raise
        except VbctError as e:
            raise RefusedError(str(e).splitlines()[0] if str(e) else type(e).__name__) from e

    def config(self, cfg: Config, refs: References) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        structure, variant = structure_of(cfg.structure)
        settings = self._settings(structure=structure, voxels=cfg.voxels, **cfg.settings(), **variant)
        with ExitStack() as stack:
            r, setup_ms, compile_ms = self._renderer(stack, settings)
            m, vct = self._measure(r, setup_ms, compile_ms)
            accumulated = self.accumulated(r)
            # The same renderer without its bounce terms (diffuse, specular). AO stays: it occludes the sky,
            # which the 0-bounce reference also sees occluded, so the difference is the bounce alone.
            vct_direct = self._render_with(r, terms=("direct", "ao"))
        metrics, fmap = self._metrics(vct, vct_direct, refs)
        row = {"name": cfg.name, "structure": cfg.structure, "model": cfg.model, "label": cfg.label,
               "voxels": cfg.voxels, "cones": settings.trace.cones,
               "preset": cfg.preset, "gi_scale": settings.trace.gi_scale, "temporal": settings.trace.temporal,
               "accumulated_frames": accumulated, "status": "ok", **metrics, "measurement": m.as_dict()}
        return row, {"vct": vct, "vct_direct": vct_direct, "flip": fmap}


# ------------------------------------------------------------------------------------------------ command
def add_report_parser(subparsers: Any) -> argparse.ArgumentParser:
    """The ``report`` sub-command (``subparsers`` from ArgumentParser.add_subparsers)."""
    p = subparsers.add_parser("report", help="error against run time: sweep structures/voxels/cones against a "
                                             "path-traced reference; JSON, Markdown and PNG plots")
    add_scene_options(p, size=(320, 180))
    p.add_argument("--spp", type=positive_int, default=256, metavar="N",
                   help="reference samples per pixel (default 256)")
    p.add_argument("--sweep", nargs="+", metavar="KEY=V,...", default=None,
                   help=f"configurations to run (default: {SWEEP_HELP})")
    add_measure_options(p, frames=5, warmup=1, scenario="both")
    p.add_argument("--quick", action="store_true",
                   help=f"a small sweep in about a minute: {QUICK['size'][0]}x{QUICK['size'][1]}, {QUICK['spp']} spp, "
                        f"voxels={QUICK['voxels'][0]} cones={QUICK['cones'][0]}, presets reference and interactive, "
                        f"{QUICK['frames']} frames, {QUICK['shadow_size']}^2 cascades; the studies at 32^3, 32x32, "
                        "16 spp (options given explicitly still apply)")
    p.add_argument("--exposure", type=positive_float, default=1.0, metavar="E", help="tone-map exposure")
    p.add_argument("--cache-dir", metavar="DIR", help="reference cache (default $VBCT_CACHE/reference)")
    p.add_argument("--no-cache", action="store_true", help="always path-trace the references")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    add_memory_budget_option(p)
    add_settings_options(p)  # --materials (rasterizer and references), --ssaa (rasterizer)
    add_shadow_size_option(p)
    add_study_options(p)  # --studies and their sizes (vbct.report_study_base)
    p.set_defaults(func=run_report, size=None, spp=None, frames=None, warmup=None)  # --quick or DEFAULTS
    return p


def _check_request(args: argparse.Namespace, plan: Any) -> dict[str, list[Any]]:
    """Everything that can be wrong with the command line, before any work: the sweep, the studies' needs
    (Mitsuba for the sweep, convergence and bounces; FLIP and SSIM for the sweep)."""
    import importlib.util

    from vbct.report_study_base import NEEDS_MITSUBA

    needs = [("matplotlib", "matplotlib")]
    if any(plan.wants(s) for s in NEEDS_MITSUBA):
        needs.append(("mitsuba", "mitsuba"))
    if plan.wants("sweep"):
        needs += [("flip_evaluator", "flip-evaluator"), ("skimage", "scikit-image")]
    for mod, pkg in needs:
        if importlib.util.find_spec(mod) is None:
            raise VbctError(f"vbct report --studies {','.join(plan.studies)} needs {pkg}, which is not "
                            "installed: pip install 'vbct[reference]'")
    sweep = parse_sweep(getattr(args, "sweep", None))
    quick = getattr(args, "quick", False)
    for key, value in (QUICK if quick else DEFAULTS).items():
        if key in DEFAULTS and getattr(args, key, None) is None:
            setattr(args, key, value)
    if quick:
        if getattr(args, "shadow_size", None) is None:
            args.shadow_size = QUICK["shadow_size"]
        given = {tok.partition("=")[0].strip().lower().rstrip("s") for tok in args.sweep or []}
        sweep.update({k: list(QUICK[k]) for k in ("voxels", "cones", "presets") if k.rstrip("s") not in given})
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise VbctError(f"--out {out}: exists and is not a folder; give a folder for the report files")
    w, h = args.size
    if min(w, h) < 16:
        raise VbctError(f"--size {w}x{h}: the report needs at least 16x16 pixels (SSIM's window, FLIP's filters)")
    from vbct.settings import RenderSettings

    # --ssaa/--materials refused now, not after the references have been path-traced.
    RenderSettings.create(width=w, height=h, **settings_given(args))
    return sweep


def _run_configs(sw: Sweep, configs: list[Config], refs: References, available: set[str],
                 steps: Any) -> tuple[list[dict[str, Any]], dict[str, dict[str, np.ndarray]], int]:
    """Every configuration: (rows, images per configuration name, failures)."""
    rows: list[dict[str, Any]] = []
    images: dict[str, dict[str, np.ndarray]] = {}
    failed = 0
    for cfg in configs:
        base = {"name": cfg.name, "structure": cfg.structure, "model": cfg.model, "label": cfg.label,
                "voxels": cfg.voxels, "cones": cfg.cones, "preset": cfg.preset}
        if structure_of(cfg.structure)[0] not in available:
            rows.append({**base, "status": "absent"})
            continue
        steps.set_postfix_str(cfg.name)
        try:
            row, images[cfg.name] = sw.config(cfg, refs)
            log.debug("%s: %.1f ms, FLIP %.3f", cfg.name, row["measurement"]["frame_ms"]["median"], row["flip"])
        except RefusedError as e:
            row = {**base, "status": "absent", "reason": str(e)}
            log.info("%s: absent: %s", cfg.name, e)
        except VbctError as e:  # e.g. NaN in the image, a structure refusing these settings
            failed += 1
            row = {**base, "status": "error", "error": str(e).splitlines()[0] if str(e) else type(e).__name__}
            log.warning("%s: error: %s", cfg.name, row["error"])
        rows.append(row)
        steps.update(1)
    return rows, images, failed


@dataclass
class SweepPart:
    """The sweep's share of a report: its document payload, what write_outputs needs, and its failures."""

    scene: str
    payload: dict[str, Any]
    files: tuple[Any, ...]  # refs, baseline images, baseline FLIP maps, images per configuration
    failed: int


def _run_sweep(args: argparse.Namespace, session: Any, sweep: dict[str, list[Any]]) -> SweepPart:
    """References, baselines and every sweep configuration on ``session``."""
    from vbct.argtypes import AUTO_BUDGET
    from vbct.harness import Plan, motion
    from vbct.progress import bar
    from vbct.scenes import load_scene
    from vbct.structures import available_structures

    scene = load_scene(args.scene, getattr(args, "assets", None),
                       cornell_light=getattr(args, "cornell_light", None))
    available = set(available_structures())
    configs = sweep_configs(sweep)
    absent = [s for s in sweep["structures"] if structure_of(s)[0] not in available]
    if absent:
        log.info("absent (not built in this version): %s", ", ".join(absent))
    plan = Plan(args.scenario, args.frames, args.warmup, frame_step=args.frame_step)
    motion(scene, plan.scenario)  # a scenario the scene cannot play is an error before any work
    runnable = sum(structure_of(c.structure)[0] in available for c in configs)
    with bar(total=2 + runnable, desc="report", unit="step") as steps:
        sw = Sweep(scene, *args.size, args.spp, session, plan, exposure=args.exposure,
                   cache_dir=Path(args.cache_dir) if getattr(args, "cache_dir", None) else None,
                   use_cache=not getattr(args, "no_cache", False),
                   memory_budget=getattr(args, "memory_budget", AUTO_BUDGET),
                   accumulate=QUICK["accumulate"] if getattr(args, "quick", False) else ACCUMULATE,
                   **settings_given(args), **shadow_size_given(args))
        steps.set_postfix_str("references")
        refs = sw.references()
        steps.update(1)
        steps.set_postfix_str("baselines")
        baselines, base_maps, base_imgs = sw.baseline(refs)
        steps.update(1)
        rows, images, failed = _run_configs(sw, configs, refs, available, steps)
    payload = {"size": list(args.size), "spp": args.spp, "exposure": args.exposure, "materials": sw.materials,
               "ssaa": sw.ssaa, "shadow_size": sw.shadow_size,
               "plan": {"scenario": plan.scenario, "frames": plan.frames, "warmup": plan.warmup,
                        "accumulate": sw.accumulate},
               "sweep": sweep, "reference": refs.meta, "baselines": baselines, "configs": rows, "absent": absent,
               "available_structures": sorted(available)}
    return SweepPart(scene.name, payload, (refs, base_imgs, base_maps, images), failed)


def run_report(args: argparse.Namespace) -> int:
    """Run the sweep and the studies (--studies) and write the report; 0 when every built configuration and
    study row rendered (refused ones are absent, not failures), 1 if any failed."""
    from vbct.harness import Session
    from vbct.measurement_schema import document
    from vbct.report_output import write_outputs, write_study_report
    from vbct.report_studies import run_studies
    from vbct.report_study_base import plan_from_args
    from vbct.report_study_output import write_studies

    plan = plan_from_args(args)
    sweep = _check_request(args, plan)
    t_start = _time.perf_counter()
    with Session() as session:
        part = _run_sweep(args, session, sweep) if plan.wants("sweep") else None
        studies = run_studies(session.gpu, plan)
        gl, clock = session.gl, session.clock
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    colours = {name: v.colour for name, v in report_variants().items()}
    study_files, study_md = write_studies(out, studies, colours)
    failed = (part.failed if part else 0) + sum(r["status"] == "error" for s in studies.values() for r in s["rows"])
    files = ["report.json", "report.md", *(["pareto.png", "images.png"] if part else []), *study_files]
    common = {"studies": studies, "study_plan": {"studies": list(plan.studies), "size": plan.size, "spp": plan.spp,
                                                 "voxels": list(plan.voxels), "leak_voxels": plan.leak_voxels,
                                                 "leak_size": plan.leak_size, "bounce_voxels": plan.bounce_voxels,
                                                 "bounce_counts": list(plan.bounce_counts)},
              "seconds": round(_time.perf_counter() - t_start, 2), "files": files}
    if part is not None:
        report = document("report", part.scene, gl, clock, **part.payload, **common)
        write_outputs(out, report, *part.files, args.exposure, colours, extra_md=study_md)
    else:
        report = document("report", "studies", gl, clock, **common)
        write_study_report(out, report, study_md)
    log.info("wrote %s: %s (%d failed) in %.1f s", args.out, ", ".join(files), failed,
             _time.perf_counter() - t_start)
    return 1 if failed else 0

__all__ = ["Config", "Sweep", "add_report_parser", "block_max", "default_sweep", "parse_sweep", "read_gbuffer",
           "run_report", "structure_of", "surface_mask", "sweep_configs"]
