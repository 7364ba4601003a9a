"""The interface every voxel structure implements.

A structure owns its GPU resources (memory group = its name), contributes the passes that build and
update it (voxelize, resolve, inject, filter, ...), and provides one GLSL file defining

    struct TraceState { ... };                        // per-cone state kept between samples
    void initTraceState(inout TraceState s, vec3 origin, vec3 direction);
    vec4 sampleVoxels(inout TraceState s, vec3 worldPos, float diameter);  // premultiplied rgb, opacity
    float voxelSizeAt(vec3 worldPos);  // the finest voxel the structure resolves there (start offset, footprint)

that the shared cone tracer (shaders/conetrace.glsl) includes. ``bind`` sets what that file samples.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import moderngl

from vbct.gl import Gpu
from vbct.gpu_scene import GpuScene
from vbct.passes.base import Frame, RenderPass


class VoxelStructure(ABC):
    name: str = "structure"
    sampler_glsl: str = ""  # e.g. "structures/dense.glsl"

    def __init__(self, gpu: Gpu, scene: GpuScene, settings: Any) -> None:
        self.gpu = gpu
        self.scene = scene
        self.settings = settings

    @abstractmethod
    def passes(self) -> list[RenderPass]:
        """Passes that keep the structure up to date, in execution order."""

    @abstractmethod
    def bind(self, program: moderngl.Program | moderngl.ComputeShader, first_unit: int) -> int:
        """Bind what ``sampleVoxels`` reads; returns the next free texture unit."""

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

    def memory_bytes(self) -> int:
        return self.gpu.memory.by_group().get(self.name, 0)

    def release(self) -> None:
        self.gpu.memory.release_group(self.name)


class LatticeStructure(VoxelStructure):
    """A structure over one cubic lattice of ``self.n`` voxels per side (``self.lattice``): dense, SVO."""

    lattice: Any
    n: int

    def voxel_size(self) -> float:
        return float(self.lattice.voxel_size)

    def trace_bounds(self) -> tuple[Any, Any]:
        lo = self.lattice.origin
        return lo, lo + self.lattice.voxel_size * self.n


class StructurePass(RenderPass):
    """A structure step as a pass: its name, what it reads and writes, and the method doing it (which
    returns False when it had nothing to do)."""

    def __init__(self, structure: VoxelStructure, name: str, run: Any, reads: tuple[str, ...] = (),
                 writes: tuple[str, ...] = ()) -> None:
        super().__init__(structure.gpu, structure.scene)
        self.name, self.reads, self.writes, self._run = name, reads, writes, run

    def execute(self, frame: Frame) -> bool:
        return bool(self._run(frame))
