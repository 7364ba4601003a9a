"""``vbct report --studies``: the studies beside the error-against-run-time sweep (issue 11 item 6, issue 13 item 4).

- **convergence**: the Cornell box's indirect diffuse term against the one-bounce Mitsuba reference (1 bounce
  minus 0), per structure, voxel model and voxel count: mean over the reference's and RMSE over the best
  constant ambient's (vbct.convergence, as bench/convergence.py).
- **leak**: the sealed room (vbct.leak_scenes, as tests/test_directional.py): the cone tracer's indirect
  diffuse term averaged over every pixel of a camera inside, over the sunlit ground's E cos(45) / pi, per
  structure and model, axis-aligned and turned 45 degrees. The reference is 0 (no ambient, no sky).
- **phase**: the Cornell indirect term's change when the geometry moves against the lattice by (1/4,1/4,1/4)
  and (1/2,1/2,1/2) voxel (``lattice_offset``), RMSE over mean, per structure (its default model).
- **bounces**: vbct.report_bounces.

Every structure x model pair is tried; one that a structure refuses (crassin outside the dense grid, more than
one bounce outside it) is listed as absent with its one-line reason, never as an error. Nothing here writes
files (vbct.report_study_output does).
"""

from __future__ import annotations

import logging
import os
import time as _time
from typing import Any

import numpy as np

from vbct.report_study_base import STUDIES, StudyPlan, attempt, default_model, structures, trace_settings, voxel_models

log = logging.getLogger(__name__)
OFFSETS = ((0.25, 0.25, 0.25), (0.5, 0.5, 0.5))
LEAK_YAWS = (0.0, 45.0)
# Issue 11's targets, drawn in the figures and named in the Markdown.
MEAN_TOL = 0.15
RMSE_TARGET = {64: 0.6, 128: 0.5, 256: 0.5}
LEAK_BOUND = 0.02
PHASE_TARGET = {64: 0.08, 128: 0.04}


# ------------------------------------------------------------------------------------------------ convergence
class Cornell:
    """The Cornell scene, its references (cached per bounce count) and the indirect terms rendered so far,
    shared by the convergence, phase and bounce studies."""

    def __init__(self, gpu: Any, plan: StudyPlan) -> None:
        from vbct.scene.builtin import cornell

        self.gpu, self.plan, self.scene = gpu, plan, cornell()
        self._refs: dict[int, Any] = {}
        self._raster: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.indirect: dict[tuple[str, str, int], np.ndarray] = {}

    def reference(self, bounces: int = 1) -> Any:
        from vbct.convergence import reference

        if bounces not in self._refs:
            self._refs[bounces] = reference(self.scene, self.plan.size, self.plan.spp, self.gpu, bounces,
                                            self.plan.cache_dir, self.plan.use_cache)
        return self._refs[bounces]

    def surfaces(self) -> np.ndarray:
        """Non-emitter pixels, from the rasterizer alone (the phase study needs no path tracer)."""
        from vbct.convergence import raster

        if self._refs:
            return next(iter(self._refs.values())).surfaces
        if self._raster is None:
            self._raster = raster(self.scene, self.plan.size, self.gpu)
        return self._raster[2]

    def vct(self, structure: str, model: str, voxels: int, **extra: Any) -> np.ndarray:
        """The indirect term (vbct.convergence.vct_indirect); unshifted single-bounce ones are kept."""
        from vbct.convergence import vct_indirect

        key = (structure, model, voxels)
        if not extra and key in self.indirect:
            return self.indirect[key]
        img = vct_indirect(self.scene, self.plan.size, self.gpu, structure=structure, voxels=voxels,
                           voxel_model=model, **trace_settings(self.scene, structure, voxels), **extra)
        if not extra:
            self.indirect[key] = img
        return img


def convergence(cornell: Cornell, plan: StudyPlan, steps: Any) -> dict[str, Any]:
    from vbct.convergence import measure

    ref = cornell.reference(1)
    rows = []
    for s in structures(plan):
        for model in voxel_models():
            for n in plan.voxels:
                steps.set_postfix_str(f"convergence {s} {model} {n}")
                t0 = _time.perf_counter()
                row = attempt(lambda s=s, m=model, n=n: measure(cornell.vct(s, m, n), ref).as_dict(), s, model,
                              voxels=n)
                row["seconds"] = round(_time.perf_counter() - t0, 2)
                rows.append(row)
                steps.update(1)
    return {"size": plan.size, "spp": plan.spp, "ambient_rmse": ref.ambient_rmse(),
            "reference_indirect_mean": float(ref.indirect[ref.surfaces].sum(axis=-1).mean()), "rows": rows}


# ------------------------------------------------------------------------------------------------ phase
def phase(cornell: Cornell, plan: StudyPlan, steps: Any) -> dict[str, Any]:
    from vbct.convergence import phase_change

    mask = cornell.surfaces()
    rows = []
    for s in structures(plan):
        model = default_model(s)
        for n in plan.voxels:
            steps.set_postfix_str(f"phase {s} {n}")

            def run(s: str = s, model: str = model, n: int = n) -> dict[str, Any]:
                base = cornell.vct(s, model, n)
                change = {str(o): phase_change(base, cornell.vct(s, model, n, lattice_offset=o), mask)
                          for o in OFFSETS}
                return {"change": change, "max_change": max(change.values())}

            rows.append(attempt(run, s, model, voxels=n))
            steps.update(1)
    return {"size": plan.size, "offsets": [list(o) for o in OFFSETS], "rows": rows}


# ------------------------------------------------------------------------------------------------ leak
def traced_indirect(gpu: Any, scene: Any, structure: str, model: str, voxels: int, size: int,
                    **options: Any) -> tuple[np.ndarray, np.ndarray, float]:
    """(the cone tracer's indirect diffuse radiance per pixel, RGB mean; the G-buffer's world positions with
    w > 0 where drawn; the structure's voxel size), GL row order: the leak measure, also of
    tests/test_directional.py."""
    from vbct.renderer import Renderer, RenderSettings

    s = RenderSettings.create(width=size, height=size, structure=structure, voxels=voxels, voxel_model=model,
                              terms=("diffuse",), **options)
    with Renderer(scene, s, gpu=gpu) as r:
        r.render(0.0)
        conetrace = next(p for p in r.passes if p.name == "conetrace")
        gbuffer = next(p for p in r.passes if p.name == "gbuffer")
        w, h = conetrace.indirect.size
        raw = np.frombuffer(conetrace.indirect.read(), np.float32).reshape(h, w, 4)
        return raw[..., :3].mean(axis=-1), gbuffer.gbuffer.world_positions(), r.structure.voxel_size()


def room_leak(gpu: Any, structure: str, model: str, voxels: int, size: int, yaw: float) -> dict[str, Any]:
    """The sealed room's interior mean over the sunlit ground's radiance (leak_scenes.SUNLIT_GROUND)."""
    from vbct.leak_scenes import SUNLIT_GROUND, clipmap_extent_holding, room_bounds, sealed_room

    scene = sealed_room(yaw)
    options = {}
    if structure == "clipmap":  # its finest level holds the room, as tests/test_clipmap_directional.py
        options["clipmap_extent"] = clipmap_extent_holding(scene, *room_bounds(yaw), voxels)
    e, pos, _ = traced_indirect(gpu, scene, structure, model, voxels, size, **options)
    drawn = pos[..., 3] > 0
    return {"leak": float(e[drawn].mean() / SUNLIT_GROUND), "drawn_fraction": float(drawn.mean())}


def leak(gpu: Any, plan: StudyPlan, steps: Any) -> dict[str, Any]:
    rows = []
    for s in structures(plan):
        for model in voxel_models():
            for yaw in LEAK_YAWS:
                steps.set_postfix_str(f"leak {s} {model} {yaw:g}")
                rows.append(attempt(lambda s=s, m=model, y=yaw: room_leak(gpu, s, m, plan.leak_voxels,
                                                                          plan.leak_size, y), s, model, yaw=yaw))
                steps.update(1)
    return {"voxels": plan.leak_voxels, "size": plan.leak_size, "bound": LEAK_BOUND, "rows": rows}


# ------------------------------------------------------------------------------------------------ driver
def step_count(plan: StudyPlan) -> int:
    """Progress-bar steps: one per row the studies will hold."""
    n_s, n_m = len(structures(plan)), len(voxel_models())
    counts = {"convergence": n_s * n_m * len(plan.voxels), "phase": n_s * len(plan.voxels),
              "leak": n_s * n_m * len(LEAK_YAWS), "bounces": n_s * len(plan.bounce_counts)}
    return sum(v for k, v in counts.items() if plan.wants(k))


def run_studies(gpu: Any, plan: StudyPlan) -> dict[str, Any]:
    """Every study of ``plan`` except the sweep: {study: its result}, each with its ``seconds``."""
    from vbct.progress import bar
    from vbct.report_bounces import bounces

    cornell = Cornell(gpu, plan)
    out: dict[str, Any] = {}
    with bar(total=step_count(plan), desc="studies", unit="row") as steps:
        for name, run in (("convergence", lambda: convergence(cornell, plan, steps)),
                          ("leak", lambda: leak(gpu, plan, steps)),
                          ("phase", lambda: phase(cornell, plan, steps)),
                          ("bounces", lambda: bounces(cornell, plan, steps))):
            if plan.wants(name):
                t0 = _time.perf_counter()
                out[name] = run()
                out[name]["seconds"] = round(_time.perf_counter() - t0, 2)
                out[name]["loadavg"] = [round(x, 2) for x in os.getloadavg()]  # shared host: timings are noisy
                log.info("study %s: %d rows in %.1f s", name, len(out[name]["rows"]), out[name]["seconds"])
    return out


__all__ = ["STUDIES", "Cornell", "StudyPlan", "run_studies", "step_count"]
