"""Sky light for voxel injection, with its visibility: K depth maps over the sky per injecting lattice.

Each of ``SKY_DIRECTIONS`` directions on the whole sphere (a Fibonacci set: the sky's lower half, the ground
radiance, reaches faces that look down) gets an orthographic depth map fitted to the lattice like the sun's
injection map (vbct/shadow_fit.py ``fit_lattice``), all K in one atlas (``SKY_ATLAS`` tiles, one sampler).
Injection (shaders/common/sky_inject.glsl) lights a face of normal n with
    E = pi * sum_k L(d_k) max(0, n.d_k) vis_k / sum_k max(0, n.d_k),
the quadrature normalised per normal so that an unoccluded constant sky gives exactly E = pi L; vis_k is a
2x2 percentage-closer lookup in map k, looked up offset along n like the sun's. A sealed room is dark: every direction's
map sees its roof or walls.

Cached: the maps hold the static geometry only and are drawn once per lattice (again when a moving lattice,
a clipmap level, leaves its map's box). Moving objects therefore cast no sky shadow into the voxels (their
own voxels are lit with the static geometry's sky visibility); at trace time they occlude the cones as
everything does. Drawing K maps of every dynamic pose would cost K scene draws a frame, and their sky shadow
is soft and small. Tile size: ``SKY_TEXELS_PER_VOXEL`` texels per voxel over the lattice's diagonal, at most
``SKY_TILE_CAP``: the sky's shadows are K directions blurred together, not the sun's sharp edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import moderngl
import numpy as np

from vbct.gpu_scene import set_uniforms
from vbct.passes.shadow_draw import DepthDrawer
from vbct.passes.sun_inject import lattice_bounds, lattice_key, leaves_box, moving_margin
from vbct.scene.sky import sky_uniforms
from vbct.shadow_fit import SunFit, fit_lattice, inject_map_size
from vbct.transforms import relative_to
from vbct.units import Units

SKY_DIRECTIONS = 24  # shaders/common/sky_inject.glsl SKY_INJECT_DIRECTIONS
SKY_ATLAS = (6, 4)  # tiles per row, rows
SKY_TEXELS_PER_VOXEL = 2.0
SKY_TILE_CAP = 512
GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


def sky_directions(count: int = SKY_DIRECTIONS) -> np.ndarray:
    """(count, 3) unit directions towards the sky, evenly over the sphere (Fibonacci), y from +1 to -1."""
    i = np.arange(count, dtype=np.float64)
    y = 1.0 - (2.0 * i + 1.0) / count
    r = np.sqrt(np.maximum(1.0 - y * y, 0.0))
    phi = i * GOLDEN_ANGLE
    return np.stack([r * np.cos(phi), y, r * np.sin(phi)], axis=1)


@dataclass
class SkyMaps:
    texture: moderngl.Texture
    fbo: moderngl.Framebuffer
    tile: int  # texels per tile side
    fits: list[SunFit]
    box: tuple[np.ndarray, np.ndarray]


class SkyInjectionMaps:
    """The sky's K visibility maps of each lattice that injects; nothing when the scene has no sky."""

    def __init__(self, gpu: Any, scene: Any, drawer: DepthDrawer) -> None:
        self.gpu, self.scene, self.drawer = gpu, scene, drawer
        self.sky = scene.scene.sky
        self.lo, self.hi = scene.scene.bounds()
        self.dirs = sky_directions()
        self.maps: dict[tuple[float, tuple[int, int, int]], SkyMaps] = {}
        self.draws = 0
        self.namespace = gpu.memory.namespace  # the ShadowPass's, as the sun's injection maps

    def _allocate(self, key: tuple[float, tuple[int, int, int]], lattice: Any) -> SkyMaps:
        old = self.maps.get(key)
        margin = moving_margin(lattice)
        if old is not None:
            tex, fbo, tile = old.texture, old.fbo, old.tile
        else:
            dims = tuple(int(d) + 2 * margin for d in lattice.dims)
            cap = min(SKY_TILE_CAP, int(self.gpu.caps.max_texture_size) // max(SKY_ATLAS))
            tile = inject_map_size(lattice.voxel_size, dims, SKY_TEXELS_PER_VOXEL, cap)  # type: ignore[arg-type]
            name = f"inject_sky_{len(self.maps)}"
            tex = self.gpu.memory.depth_texture("shadow", name, (SKY_ATLAS[0] * tile, SKY_ATLAS[1] * tile))
            tex.compare_func = ""  # raw depths: the shader compares (shaders/common/sky_inject.glsl says why)
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            fbo = self.gpu.memory.track("shadow", self.gpu.ctx.framebuffer(depth_attachment=tex), f"{name}_fbo")
        lo, hi = lattice_bounds(lattice, margin)
        fits = [fit_lattice(d, lo, hi, tile, self.lo, self.hi) for d in self.dirs]
        maps = SkyMaps(tex, fbo, tile, fits, (lo, hi))
        self._draw(maps)
        return maps

    def _draw(self, m: SkyMaps) -> None:
        """Every direction's tile, static geometry only (the module docstring says why)."""
        centre = (m.box[0] + m.box[1]) / 2
        m.fbo.clear(depth=1.0)
        self.drawer.begin()
        try:
            for k, fit in enumerate(m.fits):
                x, y = (k % SKY_ATLAS[0]) * m.tile, (k // SKY_ATLAS[0]) * m.tile
                self.drawer.draw(m.fbo, fit.view_proj, centre, 0.0, viewport=(x, y, m.tile, m.tile), clear=False,
                                 dynamic=False)
        finally:
            self.drawer.end()
        self.draws += 1

    def current(self, lattice: Any) -> SkyMaps:
        key = lattice_key(lattice)
        m = self.maps.get(key)
        if m is None or leaves_box(lattice, m.box):
            with self.gpu.memory.scope(self.namespace):
                m = self._allocate(key, lattice)
            self.maps[key] = m
        return m

    def prepare(self, lattice: Any) -> None:
        """Draw ``lattice``'s maps now if they are missing (before any texture of the program is bound)."""
        if self.sky is not None:
            self.current(lattice)

    def bind(self, program: Any, units: Units, lattice: Any, origin: np.ndarray) -> None:
        """The uniforms of shaders/common/sky_inject.glsl for ``lattice``, relative to ``origin``; the sampler
        always gets its own unit (two sampler types on one unit is a GL error even when never sampled)."""
        unit = units.texture()
        values: dict[str, object] = {"u_sky_inject_depth": unit, "u_sky_inject_count": 0, **sky_uniforms(self.sky)}
        if self.sky is not None and "u_sky_inject_matrix" in program:
            m = self.current(lattice)
            m.texture.use(unit)
            values.update(u_sky_inject_count=len(self.dirs), u_sky_inject_dirs=self.dirs.astype("f4"))
            mats = np.stack([relative_to(f.texture_matrix, origin) for f in m.fits]).astype("f4")
            program["u_sky_inject_matrix"].write(np.ascontiguousarray(mats.transpose(0, 2, 1)).tobytes())
        set_uniforms(program, **values)

    def stats(self) -> list[dict[str, Any]]:
        return [{"voxel_size": k[0], "dims": list(k[1]), "tile": m.tile, "directions": len(m.fits)}
                for k, m in self.maps.items()]
