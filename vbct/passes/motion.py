"""The motion pass: which dynamic objects and lights changed since the previous frame (``scene_motion``), the
change flags every cached result (shadow maps, voxels) is invalidated by. CPU work only."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vbct.passes.base import Frame, PassContext, RenderPass


@dataclass(frozen=True)
class SceneMotion:
    moved: tuple[int, ...]  # dynamic objects whose transform differs from the previous frame's (all, at first)
    lights_changed: bool  # sun or point lights differ from the previous frame's (True at first)
    first: bool  # the first frame of this graph
    # Every dynamic object's transform of the previous frame (this frame's at first): the G-buffer's motion
    # vectors reproject with them.
    previous: tuple[np.ndarray, ...] = ()


class MotionPass(RenderPass):
    name = "motion"
    writes = ("scene_motion",)

    def __init__(self, ctx: PassContext) -> None:
        super().__init__(ctx.gpu, ctx.scene)
        self._matrices: list[np.ndarray] | None = None
        self._lights: str | None = None

    def execute(self, frame: Frame) -> bool:
        s = self.scene.scene
        matrices = [obj.animation.matrix(frame.time) for obj in s.dynamic_objects]
        lights = repr((s.sun, s.point_lights))
        first = self._matrices is None
        if self._matrices is None:
            moved = tuple(range(len(matrices)))
        else:
            moved = tuple(i for i, (a, b) in enumerate(zip(matrices, self._matrices, strict=True))
                          if not np.array_equal(a, b))
        previous = tuple(matrices if self._matrices is None else self._matrices)
        motion = SceneMotion(moved, first or lights != self._lights, first, previous)
        self._matrices, self._lights = matrices, lights
        frame.write("scene_motion", motion)
        frame.stats["moved_objects"] = len(moved)
        return bool(moved) or motion.lights_changed
