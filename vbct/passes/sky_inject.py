"""Sky light for voxel injection, with its visibility: K depth maps over the sky per injecting lattice.

Each of ``SKY_DIRECTIONS`` directions on the whole sphere (a Fibonacci set: the sky's lower half, the ground
radiance, reaches faces that look down) gets an orthographic depth map fitted to the lattice like the sun's
injection map (vbct/shadow_fit.py ``fit_lattice``), all K in one atlas (``SKY_ATLAS`` tiles, one sampler).
Injection (shaders/common/sky_inject.glsl) lights a face of normal n with
    E = pi * sum_k L(d_k) max(0, n.d_k) vis_k / sum_k max(0, n.d_k),
the quadrature normalised per normal so that an unoccluded constant sky gives exactly E = pi L; vis_k is a
2x2 percentage-closer lookup in map k, looked up offset along n like the sun's. A sealed room is dark: every direction's
map sees its roof or walls.

Cached: the maps hold the static geometry, drawn once per lattice, and the moving objects over them. A fixed
lattice (the dense grid, the SVO's leaves) gets maps fitted to it. A moving lattice (a clipmap level, a
toroidal window) gets maps fitted to the whole scene instead, never refitted: a level's sky visibility is then
one fixed function of the world position and the time, whatever the window's path (an incremental update and
a rebuild at the new place read the same maps), and a moving camera draws no sky map at all (lattice-fitted
maps were refitted whenever a level left its margin: 24 scene draws per level and frame on Sponza's camera
path, 7-12 s of its 13-s frames). Tile of a scene map: ``SKY_TEXELS_PER_VOXEL`` texels per voxel of the asking
level over the scene's diagonal, rounded up to a power of two, at most ``SKY_SCENE_TILE_CAP``; levels of the
same tile share one map (Sponza 64^3 x 6: 1024 for levels 0-2, 512, 256, 128 for levels 3-5: the two finest
levels get 0.7 / 1.4 texels per voxel, against 2 with a lattice fit). Tile size of a lattice fit:
``SKY_TEXELS_PER_VOXEL`` texels per voxel over the lattice's diagonal, at most ``SKY_TILE_CAP``: the sky's
shadows are K directions blurred together, not the sun's sharp edge.

Moving objects shadow the sky too: a scene with dynamic objects keeps each atlas as a static and a working
layer (vbct/shadow_cache.py CachedDepth, the point lights' scheme), and when an object moved (the ShadowPass's
``invalidate``) the working layer is restored from the static one where the objects were and they are drawn
at their new pose, each only in the tiles its box covers. The voxels they shadow are re-injected through the
ShadowPass's ``shadow_invalidation``: each moved box's volume along every one of the K directions
(``sky_volumes``). A floor under a moved roof: 0.177 like under the same roof built static, against 0.800 (the
open sky's) when the maps held the static geometry only (tests/test_sky_leak.py). A scene without dynamic
objects keeps one layer (the same draws, the same depths). Cost, the atrium's frames with its mover moving
(160 x 90, preset reference, llvmpipe at load 6-7, paired with main): dense 64^3 124-240 -> 463-677 ms, clipmap
64^3 x 6 510-734 ms -> 2.1-2.7 s: the 24 directions' volumes reach the scene's bounds, so the re-injected
region's box is most of each lattice (the map draws themselves: ~35 ms a frame). RenderSettings ``sky_update
K`` (the interactive preset's) spreads those voxels over K frames and the movers' redraw over the tiles (1/K of
them a frame), exact 2K - 2 frames after the objects stop (vbct/passes/sky_defer.py).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import moderngl
import numpy as np

from vbct.gpu_scene import set_uniforms
from vbct.passes.shadow_draw import DepthDrawer
from vbct.passes.sun_inject import lattice_bounds, lattice_key, leaves_box, moving_margin
from vbct.scene.sky import sky_uniforms
from vbct.shadow_cache import CachedDepth, DepthTile, MoverBoxes
from vbct.shadow_fit import SunFit, fit_lattice, inject_map_size
from vbct.shadow_regions import Box, ShadowInvalidation, sun_volume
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


LUT_THETA, LUT_PHI = 256, 512  # SkyVolumes' direction table: cells of pi / 256 in polar angle and azimuth


def _direction_cell(v: np.ndarray) -> np.ndarray:
    """Cell index (polar x azimuth, flattened) of unit directions v (N, 3) in the direction table."""
    t = np.minimum((np.arccos(np.clip(v[:, 1], -1.0, 1.0)) * (LUT_THETA / np.pi)).astype(np.int64), LUT_THETA - 1)
    f = ((np.arctan2(v[:, 2], v[:, 0]) + np.pi) * (LUT_PHI / (2.0 * np.pi))).astype(np.int64) % LUT_PHI
    return t * LUT_PHI + f


def _nearest_direction_table(dirs: np.ndarray) -> np.ndarray:
    """Per cell, a lower bound of the angle from any direction in it to the nearest of ``dirs``: the centre's
    angle less the cell's angular radius (at most half its polar plus half its azimuthal width)."""
    t = (np.arange(LUT_THETA) + 0.5) * (np.pi / LUT_THETA)
    f = (np.arange(LUT_PHI) + 0.5) * (2.0 * np.pi / LUT_PHI) - np.pi
    tt, ff = np.meshgrid(t, f, indexing="ij")
    centres = np.stack([np.sin(tt) * np.cos(ff), np.cos(tt), np.sin(tt) * np.sin(ff)], axis=-1).reshape(-1, 3)
    angle = np.arccos(np.clip(centres @ dirs.T, -1.0, 1.0)).min(axis=1)
    return np.maximum(angle - 0.5 * (np.pi / LUT_THETA + 2.0 * np.pi / LUT_PHI), 0.0)


@dataclass(frozen=True)
class SkyVolumes:
    """What a caster box can shadow in the sky's injection: the union of its volumes along each map direction,
    each the box's light-space bounding box extruded away from that direction (vbct/shadow_regions.py
    SunVolume's prism, the same test). K SunVolumes tested apart cost 2.5 s a frame over the dense 64^3
    grid's centres (atrium's mover, old and new box), so a point is tested exactly only if it can be in one:
    a prism lies within sqrt(2) rho of its axis (rho: the box's half diagonal) and at most rho beyond the box
    towards the sky, so a point farther than sqrt(3) rho sees some direction within asin(sqrt(2) rho / D) of
    its own direction to the box; a table of the angle to the nearest direction decides that per point."""

    centre: np.ndarray  # (3,) the box's centre
    radius: float  # rho
    dirs: np.ndarray  # (K, 3) towards the sky
    rotations: np.ndarray  # (K, 3, 3) world -> light
    lo: np.ndarray  # (K, 3) light-space min of the box
    hi: np.ndarray  # (K, 3)
    table: np.ndarray  # _nearest_direction_table(dirs)

    def contains(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, np.float64)
        w = self.centre - p  # towards the box
        dist = np.sqrt(np.einsum("ij,ij->i", w, w))
        r = self.radius * 1.001 + 1e-9  # padded: rounding
        near = dist <= np.sqrt(3.0) * r
        far = ~near
        reach = np.arcsin(np.minimum(np.sqrt(2.0) * r / np.maximum(dist[far], 1e-30), 1.0)) + 1e-6
        near[far] = self.table[_direction_cell(w[far] / dist[far, None])] <= reach
        out = np.zeros(len(p), bool)
        i = np.nonzero(near)[0]
        if len(i) == 0:
            return out
        q = (p[i] @ self.rotations.reshape(-1, 3).T).reshape(len(i), -1, 3)  # (n, K, 3): light space
        inside = (q[..., 0] >= self.lo[:, 0]) & (q[..., 0] <= self.hi[:, 0]) & (q[..., 1] >= self.lo[:, 1]) \
            & (q[..., 1] <= self.hi[:, 1]) & (q[..., 2] <= self.hi[:, 2])
        out[i] = inside.any(axis=1)
        return out


_TABLES: dict[int, np.ndarray] = {}


def _table(count: int) -> np.ndarray:
    if count not in _TABLES:
        _TABLES[count] = _nearest_direction_table(sky_directions(count))
    return _TABLES[count]


def sky_volumes(lo: np.ndarray, hi: np.ndarray, scene: Box, count: int = SKY_DIRECTIONS) -> tuple[SkyVolumes, Box]:
    """The caster box [lo, hi]'s SkyVolumes and their world bounding box clipped to the scene."""
    dirs = sky_directions(count)
    made = [sun_volume(d, lo, hi, scene) for d in dirs]
    bounds = (np.min([b[0] for _, b in made], axis=0), np.max([b[1] for _, b in made], axis=0))
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    vol = SkyVolumes((lo + hi) / 2, float(np.linalg.norm(hi - lo)) / 2, dirs,
                     np.stack([v.rotation[:3, :3] for v, _ in made]), np.stack([v.lo for v, _ in made]),
                     np.stack([v.hi for v, _ in made]), _table(count))
    return vol, bounds


def with_sky_volumes(inv: ShadowInvalidation, moved: list[Box], scene: Box) -> ShadowInvalidation:
    """``inv`` (the sun's and point lights' volumes of the ``moved`` boxes) with their sky volumes added."""
    if inv.everything or not moved:
        return inv
    made = [sky_volumes(lo, hi, scene) for lo, hi in moved]
    return dataclasses.replace(inv, volumes=inv.volumes + tuple(v for v, _ in made),  # type: ignore[arg-type]
                               bounds=inv.bounds + tuple(b for _, b in made))


@dataclass
class SkyMaps:
    texture: moderngl.Texture  # the atlas sampled (the working layer when ``layers``)
    fbo: moderngl.Framebuffer
    tile: int  # texels per tile side
    fits: list[SunFit]
    box: tuple[np.ndarray, np.ndarray]
    scene_wide: bool = False  # fitted to the scene (a moving lattice's): never refitted
    layers: CachedDepth | None = None  # static + working layer: the scene has dynamic objects
    static_drawn: bool = False  # the static layer holds these fits
    generation: int = -1  # SkyInjectionMaps generation its dynamic objects were drawn at (all tiles)
    tile_generation: list[int] = dataclasses.field(default_factory=list)  # per tile (``sky_update K``)
    tile_tick: list[int] = dataclasses.field(default_factory=list)  # the tick each tile's movers were drawn at


MapKey = tuple[object, ...]  # ("lattice", voxel size, dims) or ("scene", tile)


class SkyInjectionMaps:
    """The sky's K visibility maps of each lattice that injects; nothing when the scene has no sky."""

    def __init__(self, gpu: Any, scene: Any, drawer: DepthDrawer, parts: int | None = None) -> None:
        self.gpu, self.scene, self.drawer = gpu, scene, drawer
        self.parts = parts  # sky_update K: the movers redrawn in a round-robin 1/K of the tiles a tick
        self.ticks, self.full_tick = 0, -1  # ShadowPass frames; the tick every stale tile must be drawn at
        self.sky = scene.scene.sky
        self.lo, self.hi = scene.scene.bounds()
        self.dirs = sky_directions()
        self.maps: dict[MapKey, SkyMaps] = {}
        self.draws = 0
        self.movers = MoverBoxes(scene)  # the dynamic objects' bounds
        self.generation, self.time = 0, 0.0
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
            tex, fbo, tile, layers = old.texture, old.fbo, old.tile, old.layers
        else:
            if scene_wide:
                tile = int(key[1])  # type: ignore[call-overload]
            else:
                tile = inject_map_size(lattice.voxel_size, tuple(int(d) for d in lattice.dims),  # type: ignore[arg-type]
                                       SKY_TEXELS_PER_VOXEL, self._cap(SKY_TILE_CAP))
            tex, fbo, layers = self._atlas(f"inject_sky_{len(self.maps)}", (SKY_ATLAS[0] * tile, SKY_ATLAS[1] * tile))
        lo, hi = (self.lo, self.hi) if scene_wide else lattice_bounds(lattice)
        fits = [fit_lattice(d, lo, hi, tile, self.lo, self.hi) for d in self.dirs]
        maps = SkyMaps(tex, fbo, tile, fits, (lo, hi), scene_wide, layers)
        self._draw(maps)
        return maps

    def _atlas(self, name: str, size: tuple[int, int]) -> tuple[moderngl.Texture, moderngl.Framebuffer,
                                                                 CachedDepth | None]:
        """The sampled depth atlas and its framebuffer: the working layer of two when the scene has movers."""
        layers = CachedDepth(self.gpu.memory, "shadow", name, size) if self.movers.objects else None
        if layers is not None:
            tex, fbo = layers.texture, layers.fbo
        else:
            tex = self.gpu.memory.depth_texture("shadow", name, size)
            fbo = self.gpu.memory.track("shadow", self.gpu.ctx.framebuffer(depth_attachment=tex), f"{name}_fbo")
        tex.compare_func = ""  # raw depths: the shader compares (shaders/common/sky_inject.glsl says why)
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return tex, fbo, layers

    def _draw(self, m: SkyMaps) -> None:
        """Every direction's tile: the static geometry if not drawn yet, then the movers at ``self.time``."""
        centre = (m.box[0] + m.box[1]) / 2
        self.drawer.begin()
        try:
            if m.layers is not None:
                tiles = [DepthTile(fit.view_proj, centre, self._viewport(k, m.tile)) for k, fit in enumerate(m.fits)]
                due = self._due(m)
                m.layers.update(self.drawer, tiles, [not m.static_drawn] * len(tiles), self.movers.at(self.time),
                                self.time, moving=due)
                for k in range(len(tiles)) if due is None else np.nonzero(due)[0]:
                    m.tile_generation[k], m.tile_tick[k] = self.generation, self.ticks
            else:
                m.fbo.clear(depth=1.0)
                for k, fit in enumerate(m.fits):
                    self.drawer.draw(m.fbo, fit.view_proj, centre, 0.0, viewport=self._viewport(k, m.tile),
                                     clear=False, dynamic=False)
        finally:
            self.drawer.end()
        m.static_drawn = True
        if m.layers is None or all(g == self.generation for g in m.tile_generation):
            m.generation = self.generation
        self.draws += 1

    def _due(self, m: SkyMaps) -> list[bool] | None:
        """The tiles whose movers are redrawn now: all (None) under ``every``, on a first draw and on a tick
        that re-injects everything; under ``sky_update K`` the stale tiles of this tick's 1/K round-robin share
        and any stale tile drawn K or more ticks ago (a map not asked for on its tiles' tick), so a tile read
        at tick t shows the movers as they were at tick t - K + 1 or later (vbct/passes/sky_defer.py relies
        on that bound)."""
        n = len(m.fits)
        if len(m.tile_generation) != n:
            m.tile_generation, m.tile_tick = [-1] * n, [-1] * n
        if self.parts is None or not m.static_drawn or self.full_tick == self.ticks:
            return None
        t, k = self.ticks, self.parts
        return [g != self.generation and (i % k == t % k or d <= t - k)
                for i, (g, d) in enumerate(zip(m.tile_generation, m.tile_tick, strict=True))]

    @staticmethod
    def _viewport(k: int, tile: int) -> tuple[int, int, int, int]:
        return (k % SKY_ATLAS[0]) * tile, (k // SKY_ATLAS[0]) * tile, tile, tile

    def invalidate(self, time: float, everything: bool = False) -> None:
        """A caster moved (the ShadowPass): every map draws its dynamic objects at ``time`` when next asked for
        (under ``sky_update K`` its due tiles; all of them when every voxel is re-injected, ``everything``)."""
        self.generation += 1
        self.time = time
        if everything:
            self.full_tick = self.ticks

    def tick(self) -> None:
        """A ShadowPass frame went by (the round-robin's clock, moving or not)."""
        self.ticks += 1

    def current(self, lattice: Any) -> SkyMaps:
        key = self._key(lattice)
        m = self.maps.get(key)
        if m is None or (not m.scene_wide and leaves_box(lattice, m.box)):
            with self.gpu.memory.scope(self.namespace):
                m = self._allocate(key, lattice)
            self.maps[key] = m
        elif m.layers is not None and m.generation != self.generation:
            self._draw(m)  # the movers moved since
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
