"""Builds the pass list for a scene + structure, runs frames, collects pass timings and GPU memory.

Frame data flows one way: shadow maps -> structure update (voxelize, resolve, inject, filter) -> G-buffer
-> direct lighting -> cone trace -> composite -> HDR image. A pass with nothing to do is skipped and
reported as such.
"""

from __future__ import annotations

import itertools
import time as _time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vbct.errors import VbctError
from vbct.gl import Gpu, current_egl_context, restore_egl_context
from vbct.gpu_scene import GpuScene
from vbct.passes.base import Frame, RenderPass
from vbct.passes.gbuffer import GBufferPass
from vbct.passes.lighting import TERMS, VIEWS, CompositePass, DirectLightingPass
from vbct.passes.shadow import ShadowPass
from vbct.scene.model import Camera, Scene


class NumericalError(VbctError):
    """NaN or Inf reached the image."""


@dataclass
class RenderSettings:
    width: int = 960
    height: int = 540
    structure: str = "none"  # none | dense | clipmap | svo
    voxels: int = 128  # lattice resolution (dense N^3, clipmap level N^3, SVO leaf resolution)
    levels: int = 6  # clipmap levels
    cones: int = 6  # diffuse cones
    aperture_deg: float = 60.0  # diffuse cone aperture (full angle)
    coverage: str = "msaa"  # binary | msaa | conservative
    terms: tuple[str, ...] = TERMS
    view: str = "composite"  # composite | direct | diffuse | specular | ao | albedo | voxels
    view_level: int = 0  # mip level for the voxel debug view
    shadow_size: int = 2048
    point_shadow_size: int = 512
    texture_size: int = 512
    exposure: float = 1.0
    clipmap_update: str = "incremental"  # full | incremental
    svo_traversal: str = "cached"  # cached | topdown
    anisotropic: bool = False  # dense: 6-direction anisotropic mips (Crassin et al. 2011) instead of isotropic
    check_finite: bool = True
    options: dict[str, Any] = field(default_factory=dict)  # structure-specific extras

    def validate(self) -> None:
        if not (8 <= self.width <= 8192 and 8 <= self.height <= 8192):
            raise VbctError(f"image size {self.width}x{self.height} out of range (8..8192 per side)")
        unknown = [t for t in self.terms if t not in TERMS]
        if unknown:
            raise VbctError(f"unknown term(s) {', '.join(unknown)} (choose from {', '.join(TERMS)})")
        if self.view not in VIEWS:
            raise VbctError(f"unknown view '{self.view}' (choose from {', '.join(VIEWS)})")
        if self.view in ("diffuse", "specular", "ao", "voxels") and self.structure == "none":
            raise VbctError(f"--view {self.view} needs a voxel structure (--structure dense|clipmap|svo)")
        if self.coverage not in ("binary", "msaa", "conservative"):
            raise VbctError(f"unknown coverage '{self.coverage}' (binary, msaa or conservative)")
        if self.cones < 1 or self.cones > 32:
            raise VbctError(f"--cones {self.cones}: use 1..32")
        if not 0.0 < self.aperture_deg < 180.0:
            raise VbctError(f"--aperture {self.aperture_deg}: use a full cone angle in (0, 180) degrees")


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

    def report(self) -> dict[str, Any]:
        return {"clock": self.clock, "passes": {k: round(v, 3) for k, v in self.passes.items()},
                "skipped_passes": self.skipped, "frame_ms": round(self.frame_ms, 3),
                "wall_ms": round(self.wall_ms, 3), "memory_bytes": self.memory_bytes, "stats": self.stats}


_renderer_ids = itertools.count()


class Renderer:
    """Keeps its GL context and resources across frames (viewer and benchmark render many). Its resources
    live in a namespace of their own (GpuMemory.scope), so renderers can share a context with each other and
    with resources made outside them."""

    def __init__(self, scene: Scene, settings: RenderSettings | None = None, gpu: Gpu | None = None) -> None:
        self.settings = settings or RenderSettings()
        self.settings.validate()
        self.scene = scene
        self._own_gpu = gpu is None
        # A context of our own becomes current; whoever's context was current gets it back at release.
        self._previous_context = current_egl_context() if gpu is None else None
        self.gpu = gpu or Gpu.create()
        self.namespace = f"renderer{next(_renderer_ids)}"
        with self.gpu.memory.scope(self.namespace):
            self._build()
        self.frames = 0

    def _build(self) -> None:
        s = self.settings
        scene = self.scene
        size = (s.width, s.height)
        try:
            self.gpu_scene = GpuScene(self.gpu, scene, texture_size=s.texture_size)
            self.structure = None
            if s.structure != "none":
                from vbct.structures import structure_class

                self.structure = structure_class(s.structure)(self.gpu, self.gpu_scene, s)
            self.shadow = ShadowPass(self.gpu, self.gpu_scene, s.shadow_size, s.point_shadow_size)
            self.gbuffer = GBufferPass(self.gpu, self.gpu_scene, size)
            self.composite = CompositePass(self.gpu, self.gpu_scene, size, s.terms, s.view)
            passes: list[RenderPass] = [self.shadow]
            if self.structure is not None:
                passes += self.structure.passes()
            passes += [self.gbuffer, DirectLightingPass(self.gpu, self.gpu_scene, size)]
            if self.structure is not None:
                from vbct.passes.conetrace import ConeTracePass

                passes.append(ConeTracePass(self.gpu, self.gpu_scene, self.structure, s, size))
            passes.append(self.composite)
            self.passes = passes
            check_pass_order(passes)
        except BaseException:
            self.release()
            raise

    def render(self, time: float = 0.0, camera: Camera | None = None, readback: bool = True) -> FrameResult:
        """Render one frame. ``readback=False`` (the viewer) leaves the image on the GPU: ``hdr`` is empty and
        the present shader marks non-finite pixels instead."""
        with self.gpu.memory.scope(self.namespace):
            return self._render(time, camera, readback)

    def _render(self, time: float, camera: Camera | None, readback: bool) -> FrameResult:
        t0 = _time.perf_counter()
        frame = Frame(time=time, camera=camera or self.scene.camera, size=(self.settings.width, self.settings.height))
        clock = self.gpu.clock
        clock.reset()
        skipped = []
        for p in self.passes:
            with clock.section(p.name):
                ran = p.execute(frame)
            if not ran:
                skipped.append(p.name)
                clock.times.pop(p.name, None)
        hdr = self.composite.read_hdr() if readback else np.zeros((0, 0, 3), np.float32)
        if readback and self.settings.check_finite:
            check_finite(hdr, self.scene.name)
        self.frames += 1
        stats = dict(frame.stats)
        if self.structure is not None:
            stats[self.structure.name] = self.structure.stats()
        return FrameResult(hdr=hdr, passes=dict(clock.times), skipped=skipped, frame_ms=sum(clock.times.values()),
                           wall_ms=(_time.perf_counter() - t0) * 1000.0, memory_bytes=self.gpu.memory.by_group(),
                           clock=clock.name, stats=stats)

    def release(self) -> None:
        with self.gpu.memory.scope(self.namespace):
            self._release()
        if self._own_gpu:
            self.gpu.release()
            self.gpu.ctx.release()
            restore_egl_context(self._previous_context)

    def _release(self) -> None:
        for p in getattr(self, "passes", []):
            p.release()
        if getattr(self, "structure", None) is not None:
            self.structure.release()
        if getattr(self, "gpu_scene", None) is not None:
            self.gpu_scene.release()

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def check_pass_order(passes: list[RenderPass]) -> None:
    """Every resource a pass reads must be written by an earlier pass."""
    written: set[str] = set()
    for p in passes:
        missing = [r for r in p.reads if r not in written]
        if missing:
            raise RuntimeError(f"pass '{p.name}' reads {missing} before any pass writes them")
        written.update(p.writes)


def check_finite(hdr: np.ndarray, label: str) -> None:
    bad = ~np.isfinite(hdr)
    if bad.any():
        ys, xs = np.nonzero(bad.any(axis=2))
        raise NumericalError(f"{int(bad.any(axis=2).sum())} pixels of the '{label}' image are NaN/Inf "
                             f"(first at x={xs[0]}, y={ys[0]}); nothing was written")
