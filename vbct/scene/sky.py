"""The sky: radiance arriving from infinitely far away along a direction, per scene.

Models (``Sky.kind``):
- ``constant``: L(d) = ``zenith`` for every direction (``horizon`` and ``ground`` equal it).
- ``gradient``: piecewise linear in y = d.y (world Y is up): L = horizon + (zenith - horizon) * y above the
  horizon, L = horizon + (ground - horizon) * (-y) below it. ``ground`` defaults to ``horizon`` (the sky goes
  on below the horizon without a step); a black ground is [0, 0, 0].
A scene without a sky (``Scene.sky is None``) keeps the old constant ``ambient`` x AO term.

Linear in y so the unoccluded irradiance has a closed form (``cosine_mean``), which the composite uses where no
cone is traced, and which the tests check the cone tracer and the reference against. The GLSL twin is
shaders/common/sky.glsl; the reference renders the same function as a ``constant`` emitter or an equirectangular
``envmap`` (vbct/reference_sky.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

Vec3 = tuple[float, float, float]

SKY_KINDS = ("constant", "gradient")
SKY_KIND_IDS = {"none": 0, "constant": 1, "gradient": 2}  # u_sky_kind in shaders/common/sky.glsl


@dataclass(frozen=True)
class Sky:
    kind: str  # "constant" | "gradient"
    zenith: Vec3  # radiance straight up (the constant sky's radiance)
    horizon: Vec3  # radiance at the horizon (gradient)
    ground: Vec3  # radiance straight down (gradient)

    @staticmethod
    def constant(radiance: Vec3) -> Sky:
        r = tuple(float(c) for c in radiance)
        return Sky("constant", r, r, r)  # type: ignore[arg-type]

    @staticmethod
    def gradient(zenith: Vec3, horizon: Vec3, ground: Vec3 | None = None) -> Sky:
        return Sky("gradient", tuple(float(c) for c in zenith), tuple(float(c) for c in horizon),  # type: ignore[arg-type]
                   tuple(float(c) for c in (horizon if ground is None else ground)))  # type: ignore[arg-type]

    def radiance(self, dirs: np.ndarray) -> np.ndarray:
        """L along unit directions (..., 3) -> (..., 3) float64."""
        y = np.asarray(dirs, np.float64)[..., 1:2]
        z, h, g = (np.asarray(v, np.float64) for v in (self.zenith, self.horizon, self.ground))
        return h + (z - h) * np.maximum(y, 0.0) + (g - h) * np.maximum(-y, 0.0)

    def cosine_mean(self, normal: np.ndarray) -> np.ndarray:
        """(1/pi) * integral over the hemisphere around ``normal`` of L(d) (n.d) dw, i.e. irradiance / pi, with
        nothing in the way: (..., 3) -> (..., 3). Uses the clamped-cosine product integral
        int max(0, a.w) max(0, b.w) dw = 2/3 ((pi - g) cos g + sin g), g the angle between a and b."""
        ny = np.clip(np.asarray(normal, np.float64)[..., 1:2], -1.0, 1.0)
        z, h, g = (np.asarray(v, np.float64) for v in (self.zenith, self.horizon, self.ground))
        return h + (z - h) * clamped_cosine_overlap(ny) + (g - h) * clamped_cosine_overlap(-ny)

    def uniforms(self) -> dict[str, object]:
        return sky_uniforms(self)


def clamped_cosine_overlap(cos_g: np.ndarray | float) -> np.ndarray:
    """(1/pi) int max(0, a.w) max(0, b.w) dw for cos(angle(a, b)) = cos_g."""
    c = np.clip(np.asarray(cos_g, np.float64), -1.0, 1.0)
    gam = np.arccos(c)
    return 2.0 / (3.0 * math.pi) * ((math.pi - gam) * c + np.sin(gam))


def sky_uniforms(sky: Sky | None) -> dict[str, object]:
    """The uniforms of shaders/common/sky.glsl (kind 0 = no sky: the shaders take their old paths)."""
    if sky is None:
        zero = (0.0, 0.0, 0.0)
        return {"u_sky_kind": 0, "u_sky_zenith": zero, "u_sky_horizon": zero, "u_sky_ground": zero}
    return {"u_sky_kind": SKY_KIND_IDS[sky.kind], "u_sky_zenith": sky.zenith, "u_sky_horizon": sky.horizon,
            "u_sky_ground": sky.ground}
