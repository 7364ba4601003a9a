"""Shadow maps of a real area light (PointLight profile 'area'): AREA_SHADOW_SAMPLES points spread over its quad,
each with a cube of depth maps (the faces behind the one-sided light skipped), all in one depth atlas.

Why one 2D atlas and not a texture array: moderngl makes no depth texture arrays, and the static/dynamic cache
(vbct/shadow_cache.py: a static layer redrawn only when a light changes, movers copied over and redrawn) works
on 2D depth textures. The atlas costs one sampler unit, the same unit the light's point-shadow sampler gets
(both are sampler2DShadow on the same texture), so the driver limits (vbct/gl_limits.py) do not move.

Layout: sample j = (row j // AREA_GRID, column j % AREA_GRID) owns a 3 x 2 block of faces of ``size`` texels
(the point lights' cube atlas), so the atlas is (3 AREA_GRID size) x (2 AREA_GRID size);
shaders/common/area_light.glsl reads it the same way.

Samples: the centres of an AREA_GRID x AREA_GRID grid of equal cells of the quad (bilinear in its corners),
moved off the light along its axis by AREA_SAMPLE_OFFSET_FRACTION of the scene diagonal so the quad itself
(a scene part, also drawn into the maps) and the ceiling it sits on are behind every map's near plane.
"""

from __future__ import annotations

import numpy as np

from vbct.scene.model import PointLight
from vbct.shadow_cache import Box, CachedDepth, DepthTile
from vbct.transforms import normalize, translation

AREA_GRID = 4  # shaders/common/area_light.glsl AREA_GRID
AREA_SHADOW_SAMPLES = AREA_GRID * AREA_GRID
AREA_SAMPLE_OFFSET_FRACTION = 1e-3  # sample points' distance in front of the quad / scene diagonal


def sample_points(light: PointLight, diagonal: float) -> np.ndarray:
    """(AREA_SHADOW_SAMPLES, 3) float64 world points: cell centres of the quad, AREA_SAMPLE_OFFSET_FRACTION x
    ``diagonal`` in front of it along the light's axis."""
    q = np.asarray(light.area_quad, np.float64)
    t = (np.arange(AREA_GRID) + 0.5) / AREA_GRID
    u, v = np.meshgrid(t, t, indexing="ij")  # u along corner 0 -> 1, v along 0 -> 3
    u, v = u.reshape(-1, 1), v.reshape(-1, 1)
    pts = (1 - u) * (1 - v) * q[0] + u * (1 - v) * q[1] + u * v * q[2] + (1 - u) * v * q[3]
    return pts + normalize(np.asarray(light.axis, np.float64)) * (AREA_SAMPLE_OFFSET_FRACTION * diagonal)


class AreaShadow:
    """The cached depth atlas of one area light (GpuMemory group 'shadow') and its lookup uniforms."""

    def __init__(self, memory: object, name: str, light: PointLight, size: int, diagonal: float,
                 face_rotations: list[np.ndarray | None]) -> None:
        if light.area_quad is None:
            raise ValueError("an area light needs its area_quad")
        self.light, self.size, self.diagonal = light, int(size), float(diagonal)
        self.samples = sample_points(light, diagonal)
        self.rotations = face_rotations  # sample-relative world -> clip per cube face, None where skipped
        n = self.size
        self.cache = CachedDepth(memory, "shadow", name, (3 * AREA_GRID * n, 2 * AREA_GRID * n))

    @property
    def face_count(self) -> int:
        return AREA_SHADOW_SAMPLES * sum(r is not None for r in self.rotations)

    def tiles(self) -> list[DepthTile]:
        n, out = self.size, []
        for j, s in enumerate(self.samples):
            bx, by = (j % AREA_GRID) * 3 * n, (j // AREA_GRID) * 2 * n
            out += [DepthTile(r @ translation(-s), s, (bx + (f % 3) * n, by + (f // 3) * n, n, n))
                    for f, r in enumerate(self.rotations) if r is not None]
        return out

    def update(self, drawer: object, light: PointLight, static: bool, boxes: list[Box], time: float) -> None:
        """Redraw the static layer if ``static`` (the light changed, or the first frame: the samples follow the
        light's quad), then the movers over it."""
        if static:
            self.light, self.samples = light, sample_points(light, self.diagonal)
        tiles = self.tiles()
        self.cache.update(drawer, tiles, [static] * len(tiles), boxes, time)

    def uniforms(self, origin: np.ndarray) -> dict[str, object]:
        """shaders/common/area_light.glsl's uniforms, positions relative to ``origin`` (float64 world point)."""
        o = np.asarray(origin, np.float64)
        corners = np.zeros((4, 4), "f4")
        corners[:, :3] = np.asarray(self.light.area_quad, np.float64) - o
        samples = np.zeros((AREA_SHADOW_SAMPLES, 4), "f4")
        samples[:, :3] = self.samples - o
        return {"u_area_corner": corners, "u_area_sample": samples,
                "u_area_params": (float(self.size), float(AREA_SHADOW_SAMPLES), 0.0, 0.0)}

    def face_matrices(self) -> bytes:
        """The 6 face matrices (sample-relative, column-major for GLSL), identity where a face is skipped."""
        faces = np.tile(np.eye(4, dtype="f4"), (6, 1, 1))
        for f, r in enumerate(self.rotations):
            if r is not None:
                faces[f] = r
        return np.ascontiguousarray(faces.transpose(0, 2, 1)).tobytes()
