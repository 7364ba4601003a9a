"""The Renderer: builds the render graph for a scene + settings, runs frames, collects pass timings and memory.

Frame data flows through declared resources (vbct/passes/base.py, vbct/graph.py): scene motion -> shadow maps
-> structure update (voxelize, resolve, inject, filter) -> G-buffer -> direct lighting -> cone trace ->
composite -> HDR image. A pass with nothing to do is skipped and reported as such. Settings change at run time
through ``configure``: what needs new resources is rebuilt, the rest retuned.
"""

from __future__ import annotations

import itertools
import time as _time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np

from vbct.camera_cut import is_camera_cut
from vbct.errors import VbctError
from vbct.gl import Gpu, current_egl_context, restore_egl_context
from vbct.gl_memory import budget_for
from vbct.gpu_scene import GpuScene
from vbct.graph import RenderGraph
from vbct.pass_clock import FrameTimes
from vbct.passes.base import Frame, PassContext, RenderPass
from vbct.passes.pipeline import SHARED_PASSES
from vbct.scene.materials import with_materials
from vbct.scene.model import Camera, Scene
from vbct.settings import RenderSettings

__all__ = ["FrameResult", "NumericalError", "RenderSettings", "Renderer", "check_finite"]

RETUNE_ONLY = {"exposure", "check_finite"}  # changes no pass needs new resources for


class NumericalError(VbctError):
    """NaN or Inf reached the image."""


@dataclass
class FrameResult:
    hdr: np.ndarray  # (H, W, 3) float32 linear radiance, row 0 at the top
    passes: dict[str, float]  # executed pass -> ms
    skipped: list[str]
    frame_ms: float  # sum of the pass times
    wall_ms: float  # whole render() call including read-back
    memory_bytes: dict[str, int]
    clock: str
    stats: dict[str, Any]
    # The clock's record of this frame: on the GPU clock its pass times arrive a frame or more later
    # (vbct.pass_clock), and ``passes``/``frame_ms`` are filled in then.
    timing: FrameTimes | None = None

    @property
    def pending(self) -> bool:
        """True while the GPU clock has not yet returned this frame's pass times."""
        return self.timing is not None and self.timing.pending

    def timing_arrived(self, times: FrameTimes) -> None:
        self.frame_ms = times.total_ms

    def report(self) -> dict[str, Any]:
        return {"clock": self.clock, "passes": {k: round(v, 3) for k, v in self.passes.items()},
                "skipped_passes": self.skipped, "frame_ms": round(self.frame_ms, 3),
                "wall_ms": round(self.wall_ms, 3), "memory_bytes": self.memory_bytes, "stats": self.stats}


_renderer_ids = itertools.count()


class Renderer:
    """Keeps its GL context and resources across frames (viewer and benchmark render many). Its GL objects live in
    a namespace of its own (GpuMemory.scope), so renderers can share a context; ``release`` frees all of them."""

    def __init__(self, scene: Scene, settings: RenderSettings | None = None, gpu: Gpu | None = None,
                 structures: Any = None) -> None:
        self.settings = settings or RenderSettings()
        # Optional keeper of structures switched away from (vbct.viewer_structures.StructureCache): without
        # one, a structure no longer wanted is released at once.
        self.structures = structures
        self.settings.validate()
        self.scene = with_materials(scene, self.settings.materials)  # what is rendered (``--materials``)
        self._own_gpu = gpu is None
        # A context of our own becomes current; whoever's context was current gets it back at release.
        self._previous_context = current_egl_context() if gpu is None else None
        self.gpu = gpu or Gpu.create()
        if self.settings.memory_budget is not None:
            self.gpu.memory.budget = budget_for(self.settings.memory_budget, self.gpu.ctx)
        self.namespace = f"renderer{next(_renderer_ids)}"
        self.gpu_scene: GpuScene | None = None
        self.structure: Any = None
        self.graph: RenderGraph | None = None
        self.resources: dict[str, Any] = {}  # the last frame's resources (read-backs, the viewer's present)
        self.frames = 0
        self._last_camera: Camera | None = None  # the previous frame's (camera-cut detection)
        lo, hi = self.scene.bounds()
        self._diagonal = float(np.linalg.norm(np.subtract(hi, lo)))
        try:
            with self.gpu.memory.scope(self.namespace):
                self.gpu_scene = GpuScene(self.gpu, self.scene, texture_size=self.settings.texture_size)
                self._build()
        except BaseException:
            self.release()
            raise

    # --- building ---------------------------------------------------------------------------------------
    def _build(self) -> None:
        """(Re)build the structure when the settings need one it does not have, then the pass graph."""
        s = self.settings
        wanted = s.structure if s.traced_terms else None
        if self.structure is not None and (self.structure.name != wanted or self._structure_settings != s.voxel):
            if self.structures is None:
                self._release_structure()
            else:
                with self.gpu.memory.subscope("structure"):
                    self.structures.keep(self.structure, self._structure_settings)
                self.structure = None
        if wanted is not None and self.structure is None:
            from vbct.structures import structure_class

            def build() -> Any:
                return structure_class(wanted)(self.gpu, self.gpu_scene, s)

            with self.gpu.memory.subscope("structure"):
                self.structure = build() if self.structures is None else self.structures.obtain(wanted, s.voxel, build)
            self._structure_settings = s.voxel
        with self.gpu.memory.subscope("passes"):
            self.gpu.memory.release_namespace()
            ctx = PassContext(self.gpu, self.gpu_scene, s, self.structure)
            structure_passes = self.structure.passes() if self.structure is not None else []
            shared = [cls(ctx) for cls in SHARED_PASSES if cls.wanted(s)]
            self.graph = RenderGraph([*structure_passes, *shared], outputs=("hdr",))

    def configure(self, **changes: Any) -> None:
        """Change settings at run time (view, terms, exposure, cones, structure, ...): passes that need new
        resources are rebuilt, the rest retuned, and nothing is traced for a term that is off."""
        new = self.settings.replace(**changes)
        old, self.settings = self.settings, new
        for name in ("texture_size", "materials"):  # both are baked into the uploaded scene
            if getattr(new, name) != getattr(old, name):
                self.settings = old
                raise VbctError(f"{name} cannot change on a live renderer; make a new one")
        if new.memory_budget != old.memory_budget:
            self.gpu.memory.budget = budget_for(new.memory_budget, self.gpu.ctx)
        changed = {k for k in vars(new) if getattr(new, k) != getattr(old, k)}
        if changed <= RETUNE_ONLY | {"memory_budget"} or (changed <= RETUNE_ONLY | {"terms", "view"}
                                                          and new.traced_terms == old.traced_terms
                                                          and (new.view == "voxels") == (old.view == "voxels")):
            for p in self.passes:
                p.retune(new)
            return
        with self.gpu.memory.scope(self.namespace):
            try:
                self._build()
            except VbctError:  # e.g. over the memory budget: back to the settings the last graph was built from
                self.settings = old
                self._build()
                raise

    @property
    def passes(self) -> list[RenderPass]:
        return list(self.graph) if self.graph is not None else []

    def pass_named(self, name: str) -> RenderPass | None:
        return self.graph.find(name) if self.graph is not None else None

    # --- frames -----------------------------------------------------------------------------------------
    def render(self, time: float = 0.0, camera: Camera | None = None, readback: bool = True,
               cut: bool = False) -> FrameResult:
        """Render one frame. ``readback=False`` (the viewer) leaves the image on the GPU: ``hdr`` is empty and
        the present shader marks non-finite pixels instead. ``cut=True``: the camera cut (the temporal history
        is forgotten) whether or not it moved far enough for vbct.camera_cut to notice."""
        with self.gpu.memory.scope(self.namespace):
            return self._render(time, camera, readback, cut)

    def _render(self, time: float, camera: Camera | None, readback: bool, cut: bool) -> FrameResult:
        t0 = _time.perf_counter()
        camera = camera or self.scene.camera
        cut = cut or is_camera_cut(self._last_camera, camera, self._diagonal)
        self._last_camera = camera
        frame = Frame(time=time, camera=camera, size=self.settings.render_size, cut=cut)
        clock = self.gpu.clock
        clock.begin_frame()  # on the GPU clock this reads the finished earlier frames' queries, never waiting
        ran = self.graph.run(frame, self._section) if self.graph is not None else {}
        skipped = [name for name, did in ran.items() if not did]
        times = clock.end_frame(skipped)
        self.resources = frame.resources
        hdr = self.read_hdr() if readback else np.zeros((0, 0, 3), np.float32)
        if readback and self.settings.check_finite:
            check_finite(hdr, self.scene.name)
        self.frames += 1
        stats = dict(frame.stats)
        if cut:
            stats["camera_cut"] = True
        if self.structure is not None:
            stats[self.structure.name] = self.structure.stats()
        result = FrameResult(hdr=hdr, passes=times.passes, skipped=skipped, frame_ms=times.total_ms,
                             wall_ms=(_time.perf_counter() - t0) * 1000.0, memory_bytes=self.gpu.memory.by_group(),
                             clock=clock.name, stats=stats, timing=times)
        times.on_resolve.append(result.timing_arrived)
        return result

    @contextmanager
    def _section(self, p: RenderPass) -> Iterator[None]:
        """Time a pass; what it allocates while running belongs with the rest of its owner's objects."""
        with self.gpu.memory.subscope("structure" if getattr(p, "structure", None) is not None else "passes"), \
                self.gpu.clock.section(p.name):
            yield

    def resource(self, name: str) -> Any:
        """A resource of the last frame (e.g. ``gbuffer`` for read-backs, ``hdr`` for the viewer)."""
        if name not in self.resources:
            raise KeyError(f"resource '{name}' was not written by the last frame (render a frame first)")
        return self.resources[name]

    def read_hdr(self) -> np.ndarray:
        """The output image: the composite's, or with ``ssaa`` > 1 its box-filtered downsample."""
        final = self.pass_named("downsample") or self.pass_named("composite")
        assert final is not None
        return final.read_hdr()  # type: ignore[attr-defined]

    # --- lifetime ---------------------------------------------------------------------------------------
    def _release_structure(self) -> None:
        if self.structure is not None:
            with self.gpu.memory.subscope("structure"):
                self.structure.release()
                self.gpu.memory.release_namespace()
            self.structure = None

    def release(self) -> None:
        """Free every GL object this renderer made (and its context, when it made one)."""
        with self.gpu.memory.scope(self.namespace):
            for p in self.passes:
                p.release()
            self._release_structure()
            if self.structures is not None:
                with self.gpu.memory.subscope("structure"):
                    self.structures.release_all()
            if self.gpu_scene is not None:
                self.gpu_scene.release()
            self.gpu.memory.release_namespace()
        self.graph, self.gpu_scene, self.resources = None, None, {}
        if self._own_gpu and getattr(self, "gpu", None) is not None:
            self.gpu.release()
            self.gpu.ctx.release()
            restore_egl_context(self._previous_context)
            self._own_gpu = False

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def check_finite(hdr: np.ndarray, label: str) -> None:
    bad = ~np.isfinite(hdr)
    if bad.any():
        ys, xs = np.nonzero(bad.any(axis=2))
        raise NumericalError(f"{int(bad.any(axis=2).sum())} pixels of the '{label}' image are NaN/Inf "
                             f"(first at x={xs[0]}, y={ys[0]}); nothing was written")
