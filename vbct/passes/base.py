"""The pass interface and the per-frame data that flows through the passes."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import moderngl
import numpy as np

from vbct.gl import Gpu
from vbct.gpu_scene import GpuScene
from vbct.scene.model import Camera
from vbct.transforms import look_at, perspective


@dataclass
class Frame:
    """One frame's inputs and the resources passes hand to each other by name."""

    time: float
    camera: Camera
    size: tuple[int, int]
    resources: dict[str, Any] = field(default_factory=dict)
    stats: dict[str, Any] = field(default_factory=dict)  # per-pass counters for the JSON report

    @property
    def eye(self) -> np.ndarray:
        return np.asarray(self.camera.eye, dtype=np.float64)

    @property
    def view(self) -> np.ndarray:
        return look_at(self.camera.eye, self.camera.target, self.camera.up)

    @property
    def projection(self) -> np.ndarray:
        w, h = self.size
        return perspective(self.camera.fov_y_deg, w / h, self.camera.near, self.camera.far)

    @property
    def view_proj(self) -> np.ndarray:
        return self.projection @ self.view


class RenderPass:
    """A unit of GPU work. ``reads``/``writes`` name Frame.resources entries; the renderer checks the order."""

    name: str = "pass"
    reads: tuple[str, ...] = ()
    writes: tuple[str, ...] = ()

    def __init__(self, gpu: Gpu, scene: GpuScene) -> None:
        self.gpu = gpu
        self.scene = scene

    def execute(self, frame: Frame) -> bool:
        """Do the work; return False when there was nothing to do (the pass is reported as skipped)."""
        raise NotImplementedError

    def release(self) -> None:
        """Resources live in gpu.memory; passes holding others free them here."""


class Fullscreen:
    """A program drawn as one full-viewport triangle."""

    def __init__(self, gpu: Gpu, fragment: str, defines: dict[str, object] | None = None,
                 aliases: dict[str, str] | None = None) -> None:
        self.program = gpu.shaders.program("common/fullscreen.vert", fragment, defines=defines, aliases=aliases)
        self.vao = gpu.ctx.vertex_array(self.program, [])

    def draw(self) -> None:
        self.vao.render(moderngl.TRIANGLES, vertices=3)
