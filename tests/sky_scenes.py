"""Scenes lit by the sky alone (tests/test_sky.py): an open floor, and a floor between two walls (a street
canyon) that hide part of the sky. No sun, no point light, no ambient."""

from __future__ import annotations

from vbct.scene.builtin import _Builder
from vbct.scene.model import Camera, Material, Scene
from vbct.scene.sky import Sky

FLOOR_HALF = 5.0  # the floor is [-5, 5]^2 at y = 0
WALL_X = 1.5  # canyon walls at x = +-1.5, [-5, 5] in z
WALL_HEIGHT = 3.0
WALL_THICKNESS = 0.5  # a solid wall, 3 voxels of a 64^3 lattice (a one-voxel wall leaks, see tests/test_sky.py)
CAMERA = Camera(eye=(0.0, 9.0, 4.0), target=(0.0, 0.0, 0.0), fov_y_deg=40.0, near=0.05, far=100.0)


def _floor() -> _Builder:
    """A 10 x 10 m slab 0.2 m thick, its top at y = 0. A slab, not a lone quad: a flat scene has no extent in
    y, so the cubic lattice (vbct.passes.voxelize.Lattice.cube_around) centres it on a voxel face, the one
    degenerate phase where conservative coverage makes the voxel layer above the surface opaque (6 cones:
    -3.5 % of the sky on dense 64^3; at any other phase, and on the SVO and clipmap, 0.000 %)."""
    b = _Builder()
    h = FLOOR_HALF
    b.box((-h, -0.2, -h), (h, 0.0, h))
    return b


def open_floor(sky: Sky) -> Scene:
    """A 10 x 10 m white floor seen from above: nothing but the floor itself in the way of the sky."""
    b = _floor()
    return Scene(name="sky_floor", materials=[Material("white", (0.8, 0.8, 0.8), roughness=1.0)],
                 parts=[b.part(0, "floor")], camera=CAMERA, sky=sky)


def canyon(sky: Sky, wall_thickness: float = WALL_THICKNESS) -> Scene:
    """The floor with two parallel walls along z, their inner faces 3 m apart and 3 m tall: from the centre
    line each wall hides the sky below 63 degrees of elevation across the canyon (0.5 grey). Walls are
    boxes ``wall_thickness`` thick (0 -> one quad each)."""
    b = _floor()
    h, t = FLOOR_HALF, wall_thickness
    w = _Builder()
    for s in (-1.0, 1.0):
        x = s * WALL_X
        if t > 0:
            w.box((min(x, x + s * t), 0.0, -h), (max(x, x + s * t), WALL_HEIGHT, h))
        else:
            w.quad((x, 0, -h), (x, 0, h), (x, WALL_HEIGHT, h), (x, WALL_HEIGHT, -h), hint=(-x, 0, 0))
    mats = [Material("white", (0.8, 0.8, 0.8), roughness=1.0), Material("grey", (0.5, 0.5, 0.5), roughness=1.0)]
    return Scene(name="sky_canyon", materials=mats, parts=[b.part(0, "floor"), w.part(1, "walls")],
                 camera=CAMERA, sky=sky)
