"""The interface every voxel structure implements.

A structure owns its GPU resources (memory group = its name), contributes the passes that build and
update it (voxelize, resolve, inject, filter, ...), and provides one GLSL file defining

    struct TraceState { ... };                        // per-cone state kept between samples
    void initTraceState(inout TraceState s, vec3 origin, vec3 direction);
    vec4 sampleVoxels(inout TraceState s, vec3 worldPos, float diameter);  // premultiplied rgb, opacity
    float voxelSizeAt(vec3 worldPos);  // the finest voxel the structure resolves there (start offset, footprint)

that the shared cone tracer (shaders/conetrace.glsl) includes. ``bind`` sets what that file samples, with
every world position relative to ``origin`` (the eye while cone tracing; ``relative_origin``), so the
sampler's positions are small float32 numbers wherever the scene lies. The structure's last pass publishes
it as the ``voxels`` resource, which the cone tracer reads.
"""

from __future__ import annotations

import functools
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import moderngl
import numpy as np

from vbct.argtypes import more_bounces
from vbct.errors import VbctError
from vbct.gl import Gpu
from vbct.gpu_scene import GpuScene
from vbct.passes.base import Frame, GraphError, RenderPass
from vbct.units import Units


class VoxelStructure(ABC):
    name: str = "structure"
    sampler_glsl: str = ""  # e.g. "structures/dense.glsl"

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Run every structure's constructor in a GPU namespace of its own instance, so two structures of one
        kind on one context never share resource names, and a constructor that raises leaves nothing behind."""
        super().__init_subclass__(**kwargs)
        init = cls.__dict__.get("__init__")
        if init is None:
            return

        @functools.wraps(init)
        def scoped(self: VoxelStructure, gpu: Gpu, *args: Any, **kw: Any) -> None:
            if "_scope" not in self.__dict__:
                self._scope = gpu.memory.child_namespace(cls.name)
            with gpu.memory.scope(self._scope):
                try:
                    init(self, gpu, *args, **kw)
                except BaseException:
                    # A constructor that fails part way (a build the memory budget refuses) frees what it made:
                    # nobody holds the half-built structure to release it.
                    gpu.memory.release_namespace()
                    raise

        cls.__init__ = scoped  # type: ignore[method-assign]

    # Whether the structure gathers --bounces N >= 2 into bounce volumes (vbct/structures/bounces.py BounceHost).
    supports_bounces: bool = False

    def __init__(self, gpu: Gpu, scene: GpuScene, settings: Any) -> None:
        if more_bounces(getattr(settings, "bounces", 1)) and not self.supports_bounces:
            raise VbctError(f"--bounces {settings.bounces}: structure '{self.name}' holds one bounce only "
                            f"(more bounces: --structure dense)")
        self.gpu = gpu
        self.scene = scene
        self.settings = settings  # vbct.settings.RenderSettings
        self.config = settings.voxel  # this structure's typed settings (its registered dataclass)

    @abstractmethod
    def passes(self) -> list[RenderPass]:
        """Passes that keep the structure up to date, in execution order."""

    @abstractmethod
    def bind(self, program: moderngl.Program | moderngl.ComputeShader, units: Units,
             origin: np.ndarray | None = None) -> None:
        """Bind what ``sampleVoxels`` reads, on texture units and bindings from ``units``, positions relative
        to ``origin`` (float64 world; default the world origin)."""

    def glsl_defines(self) -> dict[str, object]:
        return {}

    radiance_scale: float = 1.0  # stored radiance = true radiance * this (the tracer divides it out)

    @abstractmethod
    def voxel_size(self) -> float:
        """Finest voxel edge in world units (the cone tracer's start offset and minimum step)."""

    @abstractmethod
    def trace_bounds(self) -> tuple[Any, Any]:
        """World-space box outside which the structure holds nothing (cones stop there)."""

    def stats(self) -> dict[str, Any]:
        return {}

    @property
    def memory_scope(self) -> Any:
        """The GpuMemory namespace the structure's resources live in (what a pass re-allocating one needs)."""
        return self.__dict__.get("_scope", self.gpu.memory.namespace)

    def memory_bytes(self) -> int:
        """Bytes of this structure's resources (its own namespace, and what its passes allocated while running)."""
        mem = self.gpu.memory
        total = mem.by_group().get(self.name, 0)
        scope = self.__dict__.get("_scope")
        if scope and not mem._inside(scope):
            with mem.scope(scope):
                total += mem.by_group().get(self.name, 0)
        return total

    def release(self) -> None:
        self.gpu.memory.release_group(self.name)
        with self.gpu.memory.scope(self.__dict__.get("_scope", self.gpu.memory.namespace)):
            self.gpu.memory.release_namespace()


class LatticeStructure(VoxelStructure):
    """A structure over one cubic lattice of ``self.n`` voxels per side (``self.lattice``): dense, SVO."""

    lattice: Any
    n: int

    def voxel_size(self) -> float:
        return float(self.lattice.voxel_size)

    def trace_bounds(self) -> tuple[Any, Any]:
        lo = self.lattice.origin
        return lo, lo + self.lattice.voxel_size * self.n


def relative_origin(point: Any, origin: np.ndarray | None) -> tuple[float, float, float]:
    """``point - origin`` in float64, as the float32 uniform a sampler gets."""
    p = np.asarray(point, np.float64) - (0.0 if origin is None else np.asarray(origin, np.float64))
    return (float(p[0]), float(p[1]), float(p[2]))


class StructurePass(RenderPass):
    """A structure step as a pass: its name, what it reads and writes, and the method doing it (which returns
    False when it had nothing to do). The method writes every declared output itself, every frame, with what
    it changed (an empty update when nothing); one left unwritten is an error naming the pass."""

    def __init__(self, structure: VoxelStructure, name: str, run: Any, reads: tuple[str, ...] = (),
                 writes: tuple[str, ...] = ()) -> None:
        super().__init__(structure.gpu, structure.scene)
        self.structure = structure
        self.name, self.reads, self.writes, self._run = name, reads, writes, run

    def execute(self, frame: Frame) -> bool:
        ran = bool(self._run(frame))
        missing = [name for name in self.writes if name not in frame.resources]
        if missing:
            raise GraphError(f"pass '{self.name}' did not write {', '.join(repr(m) for m in missing)}, which it "
                             f"declares in its writes")
        return ran


@dataclass(frozen=True)
class LatticeUpdate:
    """The lattice boxes a step changed this frame (empty: nothing changed): what the next step redoes."""

    boxes: tuple[tuple[tuple[int, int, int], tuple[int, int, int]], ...] = ()

    def __bool__(self) -> bool:
        return bool(self.boxes)
