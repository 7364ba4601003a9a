"""Injection's sun maps: one per voxel lattice that injects light (the dense grid, the SVO's leaves, each
clipmap level), fitted to that lattice's bounds rather than to the camera, so voxels outside the view are
shadowed as well as those in it, with >= ``texels_per_voxel`` texels per voxel of that lattice
(vbct/shadow_fit.py: the lattice's diagonal over the map, whatever the sun direction).

The clipmap gets a map per level, not one over its outermost extent: 2 texels per finest voxel over the
coarsest level's extent would be 2 * N * 2^(L-1) * sqrt(3) texels a side (128^3 x 6: 14,000^2, 750 MiB),
while each level only injects voxels of its own size. A level (a toroidal window: it moves) is fitted with a
margin of N/8 voxels a side, and refitted only when its voxels within the scene's bounds (the rest holds no
geometry) project outside the map's footprint; its texel size, grid and depth range never depend on where it
was before, so an incremental update injects what a rebuild at the new place does.

Size: ``inject_map_size``, capped by GL_MAX_TEXTURE_SIZE and by what the memory budget has left; a capped map
has fewer texels per voxel, which ``texels_per_voxel`` in ``stats()`` reports, with one warning.
Maps are drawn when a lattice first asks for one (its injection pass: the only place that knows this frame's
lattice) and again after the ShadowPass saw a light or a caster change: each map's static layer
(vbct/shadow_cache.py) only when a light changed or the map was refitted (``static_generation``), the dynamic
objects over a copy of it when a caster moved (``generation``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import moderngl
import numpy as np

from vbct.gpu_scene import mat4_bytes, set_uniforms
from vbct.passes.shadow_draw import DepthDrawer
from vbct.shadow_cache import CachedDepth, DepthTile, MoverBoxes
from vbct.shadow_fit import SunFit, fit_lattice, inject_map_size
from vbct.structures.lattice import box_corners
from vbct.transforms import relative_to
from vbct.units import Units

log = logging.getLogger("vbct")
MOVING_MARGIN = 8  # a moving lattice is fitted with N / MOVING_MARGIN voxels of margin per side


def lattice_key(lattice: Any) -> tuple[float, tuple[int, int, int]]:
    """What an injection map is kept per: a lattice's voxel size and dimensions (a clipmap level keeps its map
    while it moves)."""
    return float(lattice.voxel_size), (int(lattice.dims[0]), int(lattice.dims[1]), int(lattice.dims[2]))


def moving_margin(lattice: Any) -> int:
    """Voxels of margin per side a map of ``lattice`` is fitted with: N / MOVING_MARGIN for a toroidal window
    (a clipmap level, which moves), 0 for a fixed lattice."""
    return max(lattice.dims) // MOVING_MARGIN if lattice.storage_dims is not None else 0


def lattice_bounds(lattice: Any, margin: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The lattice's world box, grown by ``margin`` voxels per side (float64)."""
    pad = margin * lattice.voxel_size
    lo = np.asarray(lattice.origin, np.float64)
    return lo - pad, lo + np.asarray(lattice.dims, np.float64) * lattice.voxel_size + pad


def leaves_box(lattice: Any, box: tuple[np.ndarray, np.ndarray]) -> bool:
    """Whether ``lattice`` reaches outside ``box`` (its map must be refitted)."""
    lo, hi = lattice_bounds(lattice)
    return bool(np.any(lo < box[0]) or np.any(hi > box[1]))


SCENE_PAD_VOXELS = 2  # a voxel looks up its shadow up to ~a voxel outside it (the offset along its normal)
FOOTPRINT_MARGIN_TEXELS = 2  # and reads texels up to 2 away (3x3 taps of 2x2 PCF)


def scene_part(lattice: Any, scene: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray] | None:
    """The lattice's world box within the scene's bounds, padded by SCENE_PAD_VOXELS of its voxels (None: it
    holds none of the scene). Its voxels outside hold no geometry and inject nothing, whatever the map."""
    lo, hi = lattice_bounds(lattice)
    pad = SCENE_PAD_VOXELS * float(lattice.voxel_size)
    lo, hi = np.maximum(lo, np.asarray(scene[0]) - pad), np.minimum(hi, np.asarray(scene[1]) + pad)
    return None if np.any(lo >= hi) else (lo, hi)


def in_footprint(fit: SunFit, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Whether the world box [lo, hi] projects inside ``fit``'s map, FOOTPRINT_MARGIN_TEXELS from its edges (its
    depth range is the whole scene's, vbct/shadow_fit.py: every caster above the box is in the map)."""
    corners = np.concatenate([box_corners(lo, hi), np.ones((8, 1))], axis=1) @ fit.view_proj.T
    return bool(np.all(np.abs(corners[:, :2] / corners[:, 3:]) <= 1.0 - 2.0 * FOOTPRINT_MARGIN_TEXELS / fit.size))


@dataclass
class InjectionMap:
    cache: CachedDepth  # static layer + working layer (``texture``, sampled)
    fit: SunFit
    box: tuple[np.ndarray, np.ndarray]  # world box the map covers
    margin: int  # voxels of margin per side
    generation: int  # ShadowPass generation its dynamic objects were drawn at
    texels_per_voxel: float
    static_generation: int = -1  # ShadowPass light generation its static layer was drawn at (-1: new fit)

    @property
    def texture(self) -> moderngl.Texture:
        return self.cache.texture


class InjectionMaps:
    def __init__(self, gpu: Any, scene: Any, texels_per_voxel: float, drawer: DepthDrawer,
                 movers: MoverBoxes | None = None) -> None:
        self.gpu, self.scene, self.texels_per_voxel, self.drawer = gpu, scene, float(texels_per_voxel), drawer
        self.lo, self.hi = scene.scene.bounds()
        self.maps: dict[tuple[float, tuple[int, int, int]], InjectionMap] = {}
        self.generation, self.time, self.draws = 0, 0.0, 0
        self.static_generation, self.static_draws = 0, 0
        self.movers = movers or MoverBoxes(scene)  # the dynamic objects' boxes (the ShadowPass's)
        # Maps are made while a structure injects, but belong to the ShadowPass: its namespace, not the
        # structure's (a rebuilt structure must not free them under us; the Renderer frees them with the passes).
        self.namespace = gpu.memory.namespace

    def invalidate(self, time: float, static: bool = True) -> None:
        """A caster moved (ShadowPass): every map's dynamic objects are redrawn when next asked for; with
        ``static`` (a light changed) its static layer too."""
        self.generation += 1
        self.static_generation += int(static)
        self.time = time

    def _cap(self, name: str) -> int:
        """The largest map side the GL and the memory budget's free bytes allow (two layers of 4-byte depth
        texels: vbct/shadow_cache.py)."""
        cap = int(self.gpu.caps.max_texture_size)
        mem = self.gpu.memory
        if mem.budget is not None:
            cap = min(cap, int(math.sqrt(max(mem.budget - mem.total_bytes(), 0) / 8)) // 16 * 16)
        if cap < 16:
            from vbct.gpu_memory import MemoryBudgetError

            raise MemoryBudgetError(f"shadow/{name}: no room left in the GPU memory budget for an injection shadow map")
        return cap

    def _allocate(self, key: tuple[float, tuple[int, int, int]], lattice: Any) -> InjectionMap:
        """A map for a lattice seen for the first time, or one that left its map's box (the same texture)."""
        old = self.maps.get(key)
        name = f"inject_sun_{list(self.maps).index(key) if old is not None else len(self.maps)}"
        # A toroidal window (a clipmap level) moves: fit it with a margin, from the first fit on, so the map's
        # texel size (and grid, snapped through the scene's centre) never depends on where it was before.
        margin = moving_margin(lattice)
        if old is not None:
            cache, size = old.cache, old.fit.size
        else:
            dims = tuple(int(d) + 2 * margin for d in lattice.dims)
            want = inject_map_size(lattice.voxel_size, dims, self.texels_per_voxel, 1 << 30)  # type: ignore[arg-type]
            size = min(want, self._cap(name))
            if size < want:
                log.warning("injection shadow map for a %s lattice capped at %d^2 (GL_MAX_TEXTURE_SIZE / memory "
                            "budget): %.2f texels per voxel instead of %.2f", "x".join(map(str, lattice.dims)),
                            size, self.texels_per_voxel * size / want, self.texels_per_voxel)
            cache = CachedDepth(self.gpu.memory, "shadow", name, (size, size))
            cache.texture.compare_func = "<="  # sampler2DShadow: hardware 2x2 PCF under the 3x3 taps
            cache.texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
        lo, hi = lattice_bounds(lattice, margin)
        fit = fit_lattice(np.asarray(self.scene.scene.sun.direction), lo, hi, size, self.lo, self.hi)
        return InjectionMap(cache, fit, (lo, hi), margin, -1, float(lattice.voxel_size / fit.texel_world))

    def current(self, lattice: Any) -> InjectionMap:
        """The map for ``lattice`` (a vbct.passes.voxelize.Lattice), refitted and redrawn as needed."""
        key = lattice_key(lattice)
        m = self.maps.get(key)
        if m is None or self._leaves(m, lattice):
            with self.gpu.memory.scope(self.namespace):
                m = self._allocate(key, lattice)
            self.maps[key] = m
        if m.generation != self.generation or m.static_generation != self.static_generation:
            self._draw(m)
        return m

    def _leaves(self, m: InjectionMap, lattice: Any) -> bool:
        """Whether ``m`` no longer serves ``lattice``: a fixed lattice left its box; a moving one (a clipmap level)
        has voxels within the scene whose lookups fall outside the map's footprint (a coarse level whose map
        holds the whole scene keeps it while its window moves: on Sponza's camera path, 64^3 x 6, level 4 had
        redrawn all 262k static triangles into its map every frame)."""
        if not m.margin:
            return leaves_box(lattice, m.box)
        part = scene_part(lattice, (self.lo, self.hi))
        return part is not None and not in_footprint(m.fit, *part)

    def _draw(self, m: InjectionMap) -> None:
        """The static layer if the light changed or the map was refitted, then the dynamic objects over it."""
        static = m.static_generation != self.static_generation
        if static:  # the sun may have turned: refit (same box, same size)
            sun = self.scene.scene.sun
            m.fit = fit_lattice(np.asarray(sun.direction), m.box[0], m.box[1], m.fit.size, self.lo, self.hi)
        tile = DepthTile(m.fit.view_proj, (m.box[0] + m.box[1]) / 2, (0, 0, m.fit.size, m.fit.size))
        self.drawer.begin()
        try:
            m.cache.update(self.drawer, [tile], [static], self.movers.at(self.time), self.time)
        finally:
            self.drawer.end()
        m.generation, m.static_generation = self.generation, self.static_generation
        self.draws += 1
        self.static_draws += int(static)

    def bind(self, program: Any, units: Units, lattice: Any, origin: np.ndarray) -> None:
        """The uniforms of shaders/common/sun_inject.glsl for ``lattice``, relative to ``origin``."""
        unit = units.texture()
        values: dict[str, object] = {"u_inject_sun_shadow": unit, "u_sun_normal_offset": 0.0}
        if self.scene.scene.sun is not None:
            m = self.current(lattice)
            m.texture.use(unit)
            values["u_inject_sun_texel_world"] = m.fit.texel_world
            if "u_inject_sun_matrix" in program:
                program["u_inject_sun_matrix"].write(mat4_bytes(relative_to(m.fit.texture_matrix, origin)))  # type: ignore[index]
        set_uniforms(program, **values)

    def stats(self) -> list[dict[str, Any]]:
        return [{"voxel_size": k[0], "dims": list(k[1]), "size": m.fit.size, "margin_voxels": m.margin,
                 "texels_per_voxel": round(m.texels_per_voxel, 3)} for k, m in self.maps.items()]
