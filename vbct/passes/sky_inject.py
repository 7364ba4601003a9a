"""Sky light for voxel injection, with its visibility: K depth maps over the sky per injecting lattice.

Each of ``SKY_DIRECTIONS`` directions on the whole sphere (a Fibonacci set: the sky's lower half, the ground
radiance, reaches faces that look down) gets an orthographic depth map fitted to the lattice like the sun's
injection map (vbct/shadow_fit.py ``fit_lattice``), all K in one atlas (``SKY_ATLAS`` tiles, one sampler).
Injection (shaders/common/sky_inject.glsl) lights a face of normal n with
    E = pi * sum_k L(d_k) max(0, n.d_k) vis_k / sum_k max(0, n.d_k),
the quadrature normalised per normal so that an unoccluded constant sky gives exactly E = pi L; vis_k is a
2x2 percentage-closer lookup in map k, looked up offset along n like the sun's. A sealed room is dark: every direction's
map sees its roof or walls.

Cached: the maps hold the static geometry only. A fixed lattice (the dense grid, the SVO's leaves) gets maps
fitted to it, drawn once. A moving lattice (a clipmap level, a toroidal window) gets maps fitted to the whole
scene instead, drawn once and never refitted: a level's sky visibility is then one fixed function of the world
position, whatever the window's path (an incremental update and a rebuild at the new place read the same
maps, so kept voxels need no re-injection when a level moves), and a moving camera draws no sky map at all
(lattice-fitted maps were refitted whenever a level left its margin: 24 scene draws per level and frame on
Sponza's camera path, 7-12 s of its 13-s frames). Tile of a scene map: ``SKY_TEXELS_PER_VOXEL`` texels per
voxel of the asking level over the scene's diagonal, rounded up to a power of two, at most
``SKY_SCENE_TILE_CAP``; levels of the same tile share one map (Sponza 64^3 x 6: 1024 for levels 0-2, 512, 256,
128 for levels 3-5: the two finest levels get 0.7 / 1.4 texels per voxel, against 2 with a lattice fit).
Moving objects therefore cast no sky shadow into the voxels (their own voxels are lit with the static
geometry's sky visibility); at trace time they occlude the cones as everything does. Drawing K maps of every
dynamic pose would cost K scene draws a frame, and their sky shadow is soft and small. Tile size of a lattice
fit: ``SKY_TEXELS_PER_VOXEL`` texels per voxel over the lattice's diagonal, at most ``SKY_TILE_CAP``: the sky's
shadows are K directions blurred together, not the sun's sharp edge.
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
SKY_SCENE_TILE_CAP = 1024  # a moving lattice's scene-wide tile (24 x 4 MiB of depth at most)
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
    scene_wide: bool = False  # fitted to the scene (a moving lattice's): never refitted


MapKey = tuple[object, ...]  # ("lattice", voxel size, dims) or ("scene", tile)


class SkyInjectionMaps:
    """The sky's K visibility maps of each lattice that injects; nothing when the scene has no sky."""

    def __init__(self, gpu: Any, scene: Any, drawer: DepthDrawer) -> None:
        self.gpu, self.scene, self.drawer = gpu, scene, drawer
        self.sky = scene.scene.sky
        self.lo, self.hi = scene.scene.bounds()
        self.dirs = sky_directions()
        self.maps: dict[MapKey, SkyMaps] = {}
        self.draws = 0
        self.namespace = gpu.memory.namespace  # the ShadowPass's, as the sun's injection maps

    def _cap(self, limit: int) -> int:
        return min(limit, int(self.gpu.caps.max_texture_size) // max(SKY_ATLAS))

    def _scene_tile(self, lattice: Any) -> int:
        """A moving lattice's scene-wide tile: SKY_TEXELS_PER_VOXEL per voxel over the scene's diagonal,
        rounded up to a power of two (levels of neighbouring sizes share a map), capped."""
        dims = tuple(max(1, math.ceil(float(e) / lattice.voxel_size)) for e in self.hi - self.lo)
        need = inject_map_size(lattice.voxel_size, dims, SKY_TEXELS_PER_VOXEL, 1 << 30)  # type: ignore[arg-type]
        return min(1 << max(4, math.ceil(math.log2(need))), self._cap(SKY_SCENE_TILE_CAP))

    def _key(self, lattice: Any) -> MapKey:
        if moving_margin(lattice) > 0:  # a toroidal window: the scene-wide maps (module docstring)
            return ("scene", self._scene_tile(lattice))
        return ("lattice", *lattice_key(lattice))

    def _allocate(self, key: MapKey, lattice: Any) -> SkyMaps:
        old = self.maps.get(key)
        scene_wide = key[0] == "scene"
        if old is not None:
            tex, fbo, tile = old.texture, old.fbo, old.tile
        else:
            if scene_wide:
                tile = int(key[1])  # type: ignore[call-overload]
            else:
                tile = inject_map_size(lattice.voxel_size, tuple(int(d) for d in lattice.dims),  # type: ignore[arg-type]
                                       SKY_TEXELS_PER_VOXEL, self._cap(SKY_TILE_CAP))
            name = f"inject_sky_{len(self.maps)}"
            tex = self.gpu.memory.depth_texture("shadow", name, (SKY_ATLAS[0] * tile, SKY_ATLAS[1] * tile))
            tex.compare_func = ""  # raw depths: the shader compares (shaders/common/sky_inject.glsl says why)
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            fbo = self.gpu.memory.track("shadow", self.gpu.ctx.framebuffer(depth_attachment=tex), f"{name}_fbo")
        lo, hi = (self.lo, self.hi) if scene_wide else lattice_bounds(lattice)
        fits = [fit_lattice(d, lo, hi, tile, self.lo, self.hi) for d in self.dirs]
        maps = SkyMaps(tex, fbo, tile, fits, (lo, hi), scene_wide)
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
        key = self._key(lattice)
        m = self.maps.get(key)
        if m is None or (not m.scene_wide and leaves_box(lattice, m.box)):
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
        return [{"fit": "scene" if m.scene_wide else "lattice", "tile": m.tile, "directions": len(m.fits),
                 **({} if m.scene_wide else {"voxel_size": k[1], "dims": list(k[2])})}  # type: ignore[arg-type]
                for k, m in self.maps.items()]
