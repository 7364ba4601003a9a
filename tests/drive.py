"""Drives voxel structures outside a Renderer, through the real render graph: the shared motion and shadow
passes, then the structure's own passes, checked and ordered by vbct.graph like every frame."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from vbct.graph import RenderGraph
from vbct.passes.base import Frame, PassContext
from vbct.passes.motion import MotionPass
from vbct.passes.shadow import ShadowPass
from vbct.settings import RenderSettings


class StructureFrames:
    def __init__(self, gpu: Any, gscene: Any, shadow_size: int = 512, point_shadow_size: int = 128) -> None:
        settings = RenderSettings.create(shadow_size=shadow_size, point_shadow_size=point_shadow_size)
        ctx = PassContext(gpu, gscene, settings)
        self.motion, self.shadow = MotionPass(ctx), ShadowPass(ctx)
        self.last: Frame | None = None  # the last frame run (its resources: shadow_invalidation, ...)

    def step(self, structure: Any, camera: Any, time: float = 0.0, size: tuple[int, int] = (64, 64)
             ) -> dict[str, bool]:
        """One frame of ``structure``: pass name -> whether it had work."""
        graph = RenderGraph([self.motion, self.shadow, *structure.passes()], outputs=("voxels",))
        self.last = Frame(time=time, camera=camera, size=size)
        return graph.run(self.last)


SHARED_PASSES = ("motion", "shadow", "cascades")  # run by every frame, whatever the structure


def structure_step(structure: Any, frames: StructureFrames, camera: Any, time: float = 0.0) -> dict[str, bool]:
    """One frame; the structure's own passes only: pass name -> whether it had work."""
    return {name: did for name, did in frames.step(structure, camera, time).items() if name not in SHARED_PASSES}


def moved_camera(camera: Any, offset: Any) -> Any:
    """``camera`` with its eye moved by ``offset`` (world units)."""
    return dataclasses.replace(camera, eye=tuple(float(a + b) for a, b in zip(camera.eye, offset, strict=True)))


def exposed_voxels(old: np.ndarray, new: np.ndarray, n: int) -> np.ndarray:
    """(n, n, n) bool in the new window's lattice order: the voxels of an n^3 window at ``new`` outside the one
    at ``old`` (a toroidal clipmap level's exposed slabs)."""
    g = [np.arange(n) + new[a] for a in range(3)]
    inside = [(g[a] >= old[a]) & (g[a] < old[a] + n) for a in range(3)]
    return ~(inside[0][:, None, None] & inside[1][None, :, None] & inside[2][None, None, :])
