"""The one measurement harness: the frame loop of ``vbct render``, ``vbct bench``, ``vbct report``, the
viewer's timing statistics and every ``bench/*.py``.

**The warm-up rule**, the same everywhere:

1. *compile* -- before a configuration is first measured on a :class:`Session`'s ``Gpu``, one frame of the
   same structure and options on a 16^3 lattice at 32x32 pixels is rendered and thrown away (once per
   structure and shader-relevant options), so llvmpipe's shader JIT is in no reported number. Its wall
   time is reported as ``compile_ms``.
2. *build* -- frame 0 builds the structure from nothing (voxelize, inject, filter, shadow maps). It is
   reported on its own as ``build`` and never enters the statistics.
3. *warm-up* -- the next ``warmup`` frames (``Plan.warmup``, default 1) are rendered and discarded.
4. *timed* -- the next ``frames`` frames are timed. For ``frame_ms`` and for each pass: median, p95
   (``numpy.percentile``, linear interpolation), mean, min and max over the timed frames. A pass skipped in
   a frame (nothing to do) counts 0 ms in that frame; ``ran`` says in how many timed frames it ran.

**Scenarios** pose frame i of the ``n = 1 + warmup + frames`` frames at scene time ``time + i * frame_step``
(``Plan.frame_step``: the path played at its own speed at 1 / frame_step frames a second, wrapping at the
scenario's duration), or, with ``frame_step=None``, at ``u_i = i / (n - 1)`` of the scenario's duration (the
camera path's, else the longest object animation's, else 1 s) -- frames spread over the whole path, each a
jump of a fifth of it with 6 frames: camera cuts, not a flythrough:

- ``still``: the scene camera, scene time fixed at ``Plan.time``;
- ``camera``: the scene's camera path at ``u_i``, objects frozen at ``Plan.time``;
- ``objects``: the scene camera, objects animated to ``Plan.time + u_i * duration``;
- ``both``: camera path and objects together (the frame a user flying through sees). A scene without a
  camera path keeps its camera still here; ``camera`` then is an error.

Times are those of the renderer's clock (vbct.pass_clock; on a GPU its timer queries are read frames later and
waited for only after the last frame); the clock's name and the GL renderer come from the ``Gpu``
(``gpu.clock.name``, ``gpu.caps.renderer``), never from a guess. :meth:`Measurement.as_dict` gives the
``measurement`` block of the one JSON schema (vbct.measurement_schema).
"""

from __future__ import annotations

import logging
import math
import time as _time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vbct.errors import VbctError

log = logging.getLogger(__name__)

SCENARIOS = ("still", "camera", "objects", "both")
DEFAULT_WARMUP = 1
COMPILE_VOXELS = 16
COMPILE_SIZE = (32, 32)
# Settings that change no shader text: left out of the compile key (the first two shrunk for the compile frame).
_NOT_SHADER = ("width", "height", "exposure", "shadow_size", "shadow_cascades", "inject_shadow_texels",
               "point_shadow_size", "area_shadow_size", "texture_size", "check_finite",
               "memory_budget")


def _shader_key(settings: Any) -> str:
    """The settings that select shader variants: everything but sizes, exposure and the lattice resolution."""
    d = {k: v for k, v in settings.summary().items() if k not in _NOT_SHADER}
    if isinstance(d.get("voxel"), dict):
        d["voxel"] = {k: v for k, v in d["voxel"].items() if k != "voxels"}
    return repr(sorted(d.items()))


@dataclass(frozen=True)
class Plan:
    """What to measure: a scenario, ``frames`` timed frames after the build frame and ``warmup`` discarded
    ones, starting at scene time ``time``, ``frame_step`` seconds of scene time apart (None: spread over the
    scenario's duration)."""

    scenario: str = "still"
    frames: int = 5
    warmup: int = DEFAULT_WARMUP
    time: float = 0.0
    frame_step: float | None = None

    def __post_init__(self) -> None:
        if self.scenario not in SCENARIOS:
            raise VbctError(f"unknown scenario '{self.scenario}' (choose from {', '.join(SCENARIOS)})")
        if self.frames < 1 or self.warmup < 0:
            raise VbctError(f"frames must be >= 1 and warm-up frames >= 0 (got {self.frames}, {self.warmup})")
        if self.frame_step is not None and not (math.isfinite(self.frame_step) and self.frame_step > 0):
            raise VbctError(f"frame step must be a positive number of seconds (got {self.frame_step})")

    @property
    def total(self) -> int:
        return 1 + self.warmup + self.frames


@dataclass(frozen=True)
class Pose:
    time: float
    camera: Any  # vbct.scene.model.Camera


@dataclass(frozen=True)
class Motion:
    """How a scenario moves a scene: the poses of its frames and what actually moves."""

    camera_moves: bool
    objects_move: bool
    duration: float

    def as_dict(self) -> dict[str, Any]:
        return {"camera_moves": self.camera_moves, "objects_move": self.objects_move,
                "duration_s": round(self.duration, 6)}


def motion(scene: Any, scenario: str) -> Motion:
    path = scene.camera_path
    if scenario == "camera" and path is None:
        raise VbctError(f"scene '{scene.name}' has no camera path; use --scenario still or objects")
    camera = scenario in ("camera", "both") and path is not None
    objects = scenario in ("objects", "both") and bool(scene.dynamic_objects)
    anim = max((k.time for o in scene.dynamic_objects for k in o.animation.keyframes), default=0.0)
    duration = path.duration if camera else anim if objects else 0.0
    return Motion(camera, objects, duration if duration > 0 else 1.0)


def poses(scene: Any, plan: Plan) -> list[Pose]:
    """The pose of every frame of ``plan`` (build, warm-up and timed frames)."""
    m = motion(scene, plan.scenario)
    n = plan.total
    out = []
    for i in range(n):
        if plan.frame_step is None:
            offset = (i / (n - 1) if n > 1 else 0.0) * m.duration
        else:  # played at the path's speed; the camera wraps around its path (objects loop on their own)
            offset = i * plan.frame_step
        camera = scene.camera
        if m.camera_moves:
            along = math.fmod(plan.time + offset, m.duration) if plan.frame_step is not None else offset
            camera = scene.camera_path.at(scene.camera_path.keys[0].time + along, scene.camera)
        out.append(Pose(plan.time + offset if m.objects_move else plan.time, camera))
    return out


def summarize(values: Iterable[float]) -> dict[str, float]:
    """median, p95 (numpy.percentile, linear), mean, min, max -- rounded to 1 us."""
    x = np.asarray(list(values), dtype=np.float64)
    if x.size == 0:
        raise ValueError("no values to summarize")
    stats = {"median": np.median(x), "p95": np.percentile(x, 95.0), "mean": x.mean(), "min": x.min(),
             "max": x.max()}
    return {k: round(float(v), 3) for k, v in stats.items()}


@dataclass
class FrameLog:
    """Timed frames and their statistics. With ``window`` it keeps only the last ``window`` frames (the
    viewer's rolling statistics)."""

    window: int | None = None
    results: deque[Any] = field(default_factory=deque)

    def add(self, result: Any) -> None:
        self.results.append(result)
        while self.window is not None and len(self.results) > self.window:
            self.results.popleft()

    def __len__(self) -> int:
        return len(self.results)

    def ready(self) -> list[Any]:
        """The frames whose times the clock has returned (on the GPU clock the newest may still be in flight;
        the viewer's rolling statistics leave them out until they arrive)."""
        return [r for r in self.results if not getattr(r, "pending", False)] or list(self.results)

    def frame_ms(self) -> dict[str, float]:
        return summarize(r.frame_ms for r in self.ready())

    def passes(self) -> dict[str, dict[str, float]]:
        done = self.ready()
        names = list(dict.fromkeys(n for r in done for n in r.passes))
        return {n: {**summarize(r.passes.get(n, 0.0) for r in done), "ran": sum(n in r.passes for r in done)}
                for n in names}

    def slowest(self) -> tuple[str, float]:
        """The pass with the largest median (the viewer's title)."""
        medians = {n: s["median"] for n, s in self.passes().items()}
        return max(medians.items(), key=lambda kv: kv[1]) if medians else ("-", 0.0)


def frame_record(result: Any) -> dict[str, Any]:
    """One frame as JSON: frame and wall ms, per-pass ms, skipped passes."""
    return {"frame_ms": round(result.frame_ms, 3), "wall_ms": round(result.wall_ms, 3),
            "passes": {k: round(v, 3) for k, v in result.passes.items()}, "skipped_passes": list(result.skipped)}


def memory_record(result: Any, structure: str | None) -> dict[str, Any]:
    """GPU memory of a frame: bytes per group, their total, and the structure's group (the one name for it)."""
    mem = dict(result.memory_bytes)
    return {"memory_bytes": mem, "memory_total_bytes": int(sum(mem.values())),
            "structure_bytes": int(mem.get(structure, 0)) if structure else 0}


@dataclass
class Measurement:
    plan: Plan
    motion: Motion
    clock: str
    gl_renderer: str
    structure: str | None
    build: Any  # FrameResult of frame 0
    timed: FrameLog
    last: Any  # FrameResult of the last timed frame (its image, stats, memory)
    setup_ms: float = 0.0
    compile_ms: float | None = None
    structure_passes: list[str] = field(default_factory=list)  # the graph's passes the structure owns
    clock_stats: dict[str, Any] = field(default_factory=dict)  # vbct.pass_clock.PassClock.stats()

    @property
    def frame_ms(self) -> float:
        """Median frame time of the timed frames."""
        return self.timed.frame_ms()["median"]

    def as_dict(self) -> dict[str, Any]:
        """The ``measurement`` block of the JSON schema."""
        return {"scenario": self.plan.scenario, "frames": self.plan.frames, "warmup": self.plan.warmup,
                "start_time": self.plan.time, "frame_step_s": self.plan.frame_step, **self.motion.as_dict(),
                "clock": self.clock,
                "compile_ms": None if self.compile_ms is None else round(self.compile_ms, 1),
                "setup_ms": round(self.setup_ms, 3), "build": frame_record(self.build),
                "frame_ms": self.timed.frame_ms(), "wall_ms": summarize(r.wall_ms for r in self.timed.results),
                "passes": self.timed.passes(), "skipped_passes": list(self.last.skipped),
                **memory_record(self.last, self.structure), "stats": dict(self.last.stats),
                "structure_passes": list(self.structure_passes), "clock_stats": dict(self.clock_stats)}


def measure(renderer: Any, plan: Plan, pose: Callable[[int], Pose] | None = None,
            on_frame: Callable[[int, Any], None] | None = None, setup_ms: float = 0.0,
            compile_ms: float | None = None) -> Measurement:
    """Render ``plan.total`` frames on ``renderer`` under the warm-up rule (module docstring). ``pose(i)``
    overrides the scenario's pose of frame i (e.g. a camera moved one voxel per frame)."""
    from vbct.progress import bar

    scene = renderer.scene
    chosen = poses(scene, plan) if pose is None else [pose(i) for i in range(plan.total)]
    timed = FrameLog()
    build = last = None
    structure = renderer.settings.structure if renderer.settings.structure != "none" else None
    with bar(total=plan.total, desc=f"{structure or 'no structure'} frames", unit="frame") as b:
        for i, p in enumerate(chosen):
            b.set_postfix_str("build" if i == 0 else "warm-up" if i <= plan.warmup else "timed", refresh=False)
            result = renderer.render(time=p.time, camera=p.camera)
            if i == 0:
                build = result
            elif i > plan.warmup:
                timed.add(result)
            last = result
            if on_frame is not None:
                on_frame(i, result)
            b.update(1)
    renderer.gpu.clock.flush()  # the GPU clock's last frames: waited for only now, after the measured frames
    m = motion(scene, plan.scenario)
    owned = [p.name for p in renderer.passes if getattr(p, "structure", None) is not None]
    return Measurement(plan, m, renderer.gpu.clock.name, renderer.gpu.caps.renderer, structure, build, timed, last,
                       setup_ms=setup_ms, compile_ms=compile_ms, structure_passes=owned,
                       clock_stats=renderer.gpu.clock.stats())


class Session:
    """One ``Gpu`` for a run of measurements. It remembers which configurations were compiled (step 1 of
    the warm-up rule); a ``Gpu`` passed in stays the caller's."""

    def __init__(self, gpu: Any = None) -> None:
        from vbct.gl import Gpu

        self._own = gpu is None
        self.gpu = gpu or Gpu.create()
        self._compiled: dict[str, float] = {}

    @property
    def gl(self) -> dict[str, str]:
        return {"renderer": self.gpu.caps.renderer, "version": self.gpu.caps.version}

    @property
    def clock(self) -> str:
        return self.gpu.clock.name

    def compile(self, scene: Any, settings: Any) -> float | None:
        """Step 1 of the warm-up rule: ms of the compile frame, or None when this Gpu already compiled it."""
        from vbct.renderer import Renderer

        key = _shader_key(settings)
        if key in self._compiled:
            return None
        changes: dict[str, Any] = {"width": COMPILE_SIZE[0], "height": COMPILE_SIZE[1]}
        if settings.voxel is not None and "voxels" in settings.voxel.field_names():
            changes["voxels"] = min(settings.voxel.voxels, COMPILE_VOXELS)
        t0 = _time.perf_counter()
        with Renderer(scene, settings.replace(**changes), gpu=self.gpu) as r:
            r.render(time=0.0)
        ms = (_time.perf_counter() - t0) * 1000.0
        self._compiled[key] = ms
        log.debug("%s: shaders compiled in %.1f s (not timed)", settings.structure, ms / 1000.0)
        return ms

    @contextmanager
    def renderer(self, scene: Any, settings: Any) -> Iterator[tuple[Any, float, float | None]]:
        """(Renderer on this session's Gpu, its setup ms, compile ms): the configuration compiled first."""
        from vbct.renderer import Renderer

        compile_ms = self.compile(scene, settings)
        t0 = _time.perf_counter()
        with Renderer(scene, settings, gpu=self.gpu) as r:
            yield r, (_time.perf_counter() - t0) * 1000.0, compile_ms

    def run(self, scene: Any, settings: Any, plan: Plan, pose: Callable[[int], Pose] | None = None) -> Measurement:
        """Compile, build, warm up and time one configuration; its renderer is released afterwards."""
        with self.renderer(scene, settings) as (r, setup_ms, compile_ms):
            return measure(r, plan, pose, setup_ms=setup_ms, compile_ms=compile_ms)

    def release(self) -> None:
        if self._own:
            self.gpu.release()
            self.gpu.ctx.release()

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

