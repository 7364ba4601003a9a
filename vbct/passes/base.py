"""The pass interface and the per-frame data that flows through the passes.

A pass declares the frame resources it ``reads`` and ``writes`` (and ``provides``: resources published for
whoever wants them, such as change flags, which may go unread). It takes its inputs only through
``frame.read(name)`` and publishes through ``frame.write(name, value)``; both refuse names the running pass did
not declare, and vbct.graph checks before the first frame that every read has a writer.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import moderngl
import numpy as np

from vbct.errors import VbctError
from vbct.gl import Gpu
from vbct.gpu_scene import GpuScene
from vbct.scene.model import Camera
from vbct.transforms import look_at, look_at_rotation, perspective, translation


class GraphError(VbctError):
    """A pass reads or writes a resource it did not declare, or reads one that nothing writes."""


@dataclass
class Frame:
    """One frame's inputs and the resources passes hand to each other by name."""

    time: float
    camera: Camera
    size: tuple[int, int]
    resources: dict[str, Any] = field(default_factory=dict)
    stats: dict[str, Any] = field(default_factory=dict)  # per-pass counters for the JSON report
    running: RenderPass | None = None  # set by the graph around each pass's execute
    # The camera jumped since the previous frame (vbct.camera_cut, or the caller said so): passes with history
    # forget it and restart their sequences, so that the frame is a fresh renderer's first one at this camera.
    cut: bool = False

    def read(self, name: str) -> Any:
        p = self.running
        if p is not None and name not in p.reads:
            raise GraphError(f"pass '{p.name}' reads '{name}', which it does not declare in its reads")
        if name not in self.resources:
            raise GraphError(f"pass '{p.name if p else '?'}' reads '{name}', which no pass wrote this frame")
        return self.resources[name]

    def write(self, name: str, value: Any) -> None:
        p = self.running
        if p is not None and name not in p.writes and name not in p.provides:
            raise GraphError(f"pass '{p.name}' writes '{name}', which it does not declare in its writes")
        self.resources[name] = value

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
        """World -> clip (float64; the GPU gets ``relative_view_proj`` instead)."""
        return self.projection @ self.view

    @property
    def relative_view_proj(self) -> np.ndarray:
        """Camera-relative world (world - eye) -> clip: what the G-buffer draws with."""
        return self.projection @ look_at_rotation(self.camera.eye, self.camera.target, self.camera.up)

    @property
    def world_to_camera_relative(self) -> np.ndarray:
        """World -> camera-relative world (the frame of the G-buffer's positions and the lighting passes)."""
        return translation(-self.eye)


@dataclass
class PassContext:
    """What a pass is built from: the GPU, the scene on it, the settings, and the voxel structure (or None)."""

    gpu: Gpu
    scene: GpuScene
    settings: Any  # vbct.settings.RenderSettings
    structure: Any = None  # vbct.structures.base.VoxelStructure


class RenderPass:
    """A unit of GPU work. ``reads``/``writes``/``provides`` name frame resources; the graph orders and checks.
    Passes whose settings can change at run time without a rebuild implement ``retune``."""

    name: str = "pass"
    reads: tuple[str, ...] = ()
    writes: tuple[str, ...] = ()
    provides: tuple[str, ...] = ()

    def __init__(self, gpu: Gpu, scene: GpuScene) -> None:
        self.gpu = gpu
        self.scene = scene

    @classmethod
    def wanted(cls, settings: Any) -> bool:
        """Whether a frame with these settings needs this pass (a shared pass not wanted is left out)."""
        return True

    def execute(self, frame: Frame) -> bool:
        """Do the work; return False when there was nothing to do (the pass is reported as skipped)."""
        raise NotImplementedError

    def retune(self, settings: Any) -> None:
        """Take new settings that need no new resources (exposure, view uniforms)."""

    def release(self) -> None:
        """GL objects live in gpu.memory (the Renderer frees its namespace); passes holding others free them."""


class Fullscreen:
    """A program drawn as one full-viewport triangle."""

    def __init__(self, gpu: Gpu, fragment: str, defines: dict[str, object] | None = None,
                 aliases: dict[str, str] | None = None) -> None:
        self.program = gpu.shaders.program("common/fullscreen.vert", fragment, defines=defines, aliases=aliases)
        self.vao = gpu.memory.vertex_array("passes", self.program, [])

    def draw(self) -> None:
        self.vao.render(moderngl.TRIANGLES, vertices=3)


def lighting_target(gpu: Gpu, name: str, size: tuple[int, int]) -> tuple[moderngl.Texture, moderngl.Framebuffer]:
    """An RGBA32F render target in the 'lighting' group, read texel for texel (nearest), and its framebuffer."""
    target = gpu.memory.texture("lighting", name, size, 4, "f4")
    target.filter = (moderngl.NEAREST, moderngl.NEAREST)
    return target, gpu.memory.framebuffer("lighting", [target])


def read_rgb(texture: moderngl.Texture, size: tuple[int, int]) -> np.ndarray:
    """An RGBA float32 target as (H, W, 3) float32, row 0 at the top (GL's row 0 is the bottom)."""
    w, h = size
    data = np.frombuffer(texture.read(), dtype="f4").reshape(h, w, 4)
    return np.ascontiguousarray(np.flipud(data[..., :3]))
