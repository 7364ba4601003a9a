"""A floor of three 1 m strips under a sun, one per thing ``--materials diffuse`` must treat right, shared by
tests/test_materials.py (rasterizer) and tests/test_materials_reference.py (Mitsuba):

- ``glossy``: specular 1, roughness 0.3, a specular map; the sun sits in the camera's mirror direction of the
  strip, so in ``full`` its highlight is several times the Lambert value;
- ``normal``: a normal map tilting every normal 30 degrees along +u (= +x), which changes n.l by ~20 % in ``full``;
- ``masked``: a white RGBA texture whose left half (u < 0.5, x < 1 m) is alpha 0, a cut-out.

Every strip has albedo 0.8 (204/255 exactly in the RGBA8 G-buffer; the masked strip's white texels decode to
exactly 1.0), so with diffuse materials every drawn floor pixel is 0.8 / pi * E * cos(theta_sun).
"""

from __future__ import annotations

import math

import numpy as np

from vbct.scene.builtin import _Builder
from vbct.scene.model import Camera, Material, Scene, SunLight, Texture

ALBEDO = 0.8
SUN_IRRADIANCE = 3.0
_SUN = np.array([-1.0, 2.2, -2.4])
SUN_DIR = _SUN / np.linalg.norm(_SUN)  # towards the sun
STRIPS = {"glossy": (-1.5, -0.5), "normal": (-0.5, 0.5), "masked": (0.5, 1.5)}  # x ranges; z in [-1, 1]
HOLE_X = (0.5, 1.0)  # the masked strip's cut-out half
CAMERA = Camera(eye=(0.0, 2.2, 2.4), target=(0.0, 0.0, -0.2), fov_y_deg=60.0, near=0.1, far=20.0)


def lambert_floor() -> float:
    """Radiance of a diffuse floor pixel: albedo / pi * irradiance * cos(theta) (n = +y)."""
    return ALBEDO / math.pi * SUN_IRRADIANCE * float(SUN_DIR[1])


def _texture(rgba: tuple[int, int, int, int], size: int = 16, alpha_left: int | None = None) -> Texture:
    px = np.empty((size, size, 4), np.uint8)
    px[...] = rgba
    if alpha_left is not None:
        px[:, : size // 2, 3] = alpha_left  # columns = u: the left half is u < 0.5
    return Texture(pixels=px)


def strips_scene() -> Scene:
    tilt = math.radians(30.0)
    normal_px = (round((0.5 * math.sin(tilt) + 0.5) * 255), 128, round((0.5 * math.cos(tilt) + 0.5) * 255), 255)
    materials = [
        Material("glossy", (ALBEDO,) * 3, roughness=0.3, specular=1.0,
                 specular_texture=Texture(pixels=np.full((16, 16), 230, np.uint8))),
        Material("normal", (ALBEDO,) * 3, roughness=0.8, normal_texture=_texture(normal_px)),
        Material("masked", (ALBEDO,) * 3, roughness=0.8, base_color_texture=_texture((255, 255, 255, 255),
                                                                                      alpha_left=0)),
    ]
    parts = []
    for i, (name, (x0, x1)) in enumerate(STRIPS.items()):
        b = _Builder()
        # u along +x, v along -z: the tangent frame of every normal-mapping convention is then (+x, -z, +y).
        b.quad((x0, 0, 1), (x1, 0, 1), (x1, 0, -1), (x0, 0, -1), hint=(0, 1, 0),
               uvs=[(0, 0), (1, 0), (1, 1), (0, 1)])
        parts.append(b.part(i, name))
    return Scene(name="strips", materials=materials, parts=parts, camera=CAMERA, ambient=(0.0, 0.0, 0.0),
                 sun=SunLight(tuple(float(c) for c in SUN_DIR), intensity=SUN_IRRADIANCE))


def strip_masks(points: np.ndarray, margin: float = 0.06) -> dict[str, np.ndarray]:
    """(H, W) bool per strip (and ``hole`` / ``opaque`` for the masked strip's halves) of the floor points seen
    through each pixel, ``margin`` metres inside every edge: no pixel straddles two regions."""
    x, z = points[..., 0], points[..., 2]
    inside_z = (z > -1 + margin) & (z < 1 - margin)
    out = {name: inside_z & (x > x0 + margin) & (x < x1 - margin) for name, (x0, x1) in STRIPS.items()}
    out["hole"] = inside_z & (x > HOLE_X[0] + margin) & (x < HOLE_X[1] - margin)
    out["opaque"] = inside_z & (x > HOLE_X[1] + margin) & (x < STRIPS["masked"][1] - margin)
    return out
