"""The flicker and popping scores (vbct/stability.py) on real renders: a camera that does not move scores
exactly 0 flicker for the deterministic reference preset and more than 0 for the interactive one (its jitter
and cone rotation change the image from frame to frame, which is what the score must see); the popping
object really moves by 1/16 voxel per step."""

from __future__ import annotations

import dataclasses

import numpy as np

from vbct.gl import Gpu
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import atrium
from vbct.stability import POP_STEPS, flicker, popping, stepped_scene


def test_flicker_is_zero_for_a_still_deterministic_frame_and_sees_temporal_change(gpu: Gpu) -> None:
    scene = dataclasses.replace(atrium(), dynamic_objects=[])
    got = {}
    for preset in ("reference", "interactive"):
        s = RenderSettings.create("dense", width=48, height=32, voxels=16, shadow_size=256, preset=preset)
        with Renderer(scene, s, gpu=gpu) as r:
            got[preset] = flicker(r, scene, frames=4, fraction=0.0, warmup=0)
    assert got["reference"] == 0.0
    assert got["interactive"] > 1e-3


def test_popping_steps_move_the_object_by_a_sixteenth_voxel(gpu: Gpu) -> None:
    scene = atrium()
    stepped = stepped_scene(scene, 0.01)
    anim = stepped.dynamic_objects[0].animation
    moves = [anim.matrix(float(k))[0, 3] - anim.matrix(float(k - 1))[0, 3] for k in range(1, POP_STEPS + 1)]
    np.testing.assert_allclose(moves, 0.01, rtol=1e-9)
    s = RenderSettings.create("dense", width=48, height=32, voxels=16, shadow_size=256)
    with Renderer(stepped, s, gpu=gpu) as r:
        p = popping(r)
    assert p["mean_step"] > 0.0 and 1.0 <= p["ratio"] < float(POP_STEPS)
