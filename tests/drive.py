"""Drives voxel structures outside a Renderer, through the real render graph: the shared motion and shadow
passes, then the structure's own passes, checked and ordered by vbct.graph like every frame."""

from __future__ import annotations

from typing import Any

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

    def step(self, structure: Any, camera: Any, time: float = 0.0, size: tuple[int, int] = (64, 64)
             ) -> dict[str, bool]:
        """One frame of ``structure``: pass name -> whether it had work."""
        graph = RenderGraph([self.motion, self.shadow, *structure.passes()], outputs=("voxels",))
        return graph.run(Frame(time=time, camera=camera, size=size))
