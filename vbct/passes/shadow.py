"""Shadow maps of the point/spot lights (a 6-face atlas each) and the sun's injection maps; the change flags.

Reads ``scene_motion``; writes ``shadow_maps`` (this object: ``bind_lights`` for any shader of
shaders/common/lights.glsl, ``bind_injection`` for voxel injection with the sun map fitted to the lattice,
vbct/passes/sun_inject.py); provides ``shadows_changed`` (a light or a caster changed: re-inject) and
``shadow_invalidation`` (what the moved objects' shadows touch, vbct/shadow_regions.py). The camera view's sun
shadow is the cascade pass's (vbct/passes/cascades.py, ``sun_cascades``). Point maps are re-rendered only when
a light or a dynamic object moved. Bias: slope-scaled polygon offset at render time plus a normal offset of
``normal_offset_texels`` shadow texels at lookup (shaders/common/lights.glsl).

Precision: each point light's faces are drawn relative to the light (float64 compositions, see
vbct/transforms.py); ``bind_lights`` hands the lookup matrices and light positions relative to the caller's
origin (the eye, or a voxel lattice's origin). Near plane and the closest distance to a light are fractions
of the scene diagonal, so every scale behaves the same.
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from vbct.errors import SceneError
from vbct.gpu_scene import set_uniforms
from vbct.passes.area_shadow import AreaShadow
from vbct.passes.base import Frame, PassContext, RenderPass
from vbct.passes.shadow_draw import DepthDrawer
from vbct.passes.sky_defer import SkyUpdate
from vbct.passes.sky_inject import SkyInjectionMaps
from vbct.passes.sun_inject import InjectionMaps
from vbct.scene.model import PointLight, area_radiance
from vbct.shadow_cache import CachedDepth, DepthTile, MoverBoxes
from vbct.shadow_regions import ShadowInvalidation, invalidation
from vbct.transforms import CUBE_FACES, look_at_rotation, normalize, perspective, relative_to, translation
from vbct.units import Units

MAX_POINT_LIGHTS = 4  # shaders/common/lights.glsl
PROFILE_IDS = {"isotropic": 0, "cosine": 1, "spot": 2, "area": 3}
MAX_AREA_LIGHTS = 1  # shaders/common/area_light.glsl: one set of area uniforms
POINT_NEAR_FRACTION = 1e-4  # point-light shadow near plane / scene diagonal
LIGHT_MIN_DISTANCE_FRACTION = 1e-6  # a shaded point is never closer to a point light than this x diagonal


class ShadowPass(RenderPass):
    name = "shadow"
    reads = ("scene_motion",)
    writes = ("shadow_maps",)
    provides = ("shadows_changed", "shadow_invalidation")  # for whatever caches shadowed light (voxels)

    def __init__(self, ctx: PassContext, normal_offset_texels: float = 1.5,
                 slope_bias: tuple[float, float] = (2.0, 4.0)) -> None:
        super().__init__(ctx.gpu, ctx.scene)
        gpu, scene = ctx.gpu, ctx.scene
        point_size = ctx.settings.point_shadow_size
        s = scene.scene
        if len(s.point_lights) > MAX_POINT_LIGHTS:
            raise SceneError(f"scene '{s.name}': {len(s.point_lights)} point/spot lights, at most "
                             f"{MAX_POINT_LIGHTS} are supported; remove some")
        for light in s.point_lights:
            if light.profile not in PROFILE_IDS:
                raise SceneError(f"scene '{s.name}': unknown light profile '{light.profile}' "
                                 f"(use one of {', '.join(PROFILE_IDS)})")
            if light.profile == "area" and light.area_quad is None:
                raise SceneError(f"scene '{s.name}': an 'area' light needs its area_quad (4 corners)")
        if sum(light.profile == "area" for light in s.point_lights) > MAX_AREA_LIGHTS:
            raise SceneError(f"scene '{s.name}': at most {MAX_AREA_LIGHTS} 'area' light is supported")
        self.point_size = point_size
        self.normal_offset_texels = normal_offset_texels
        self.drawer = DepthDrawer(gpu, scene, slope_bias)
        self.lo, self.hi = s.bounds()
        self.diagonal = float(np.linalg.norm(self.hi - self.lo))
        mem = gpu.memory
        self._object_boxes: list[tuple[np.ndarray, np.ndarray]] | None = None
        self.movers = MoverBoxes(scene)  # the dynamic objects' bounds, scanned once
        self.injection = InjectionMaps(gpu, scene, ctx.settings.inject_shadow_texels, self.drawer, self.movers)
        self.sky_update = SkyUpdate(ctx.settings.sky_update, (self.lo, self.hi))  # the movers' sky volumes
        self.sky_injection = SkyInjectionMaps(gpu, scene, self.drawer, self.sky_update.parts)  # K maps a lattice
        self.point_caches: list[CachedDepth] = []  # static layer + the sampled one (vbct/shadow_cache.py)
        self.point_faces: list[list[np.ndarray | None]] = []  # world -> clip per face (float64)
        self.point_face_rotations: list[list[np.ndarray | None]] = []  # light-relative world -> clip
        self.area: AreaShadow | None = None  # the area light's sample maps (vbct/passes/area_shadow.py)
        self.area_index = -1
        for i, light in enumerate(s.point_lights):
            if light.profile == "area":  # its faces are the samples' (the point faces stay empty)
                self.area = AreaShadow(mem, f"point{i}_area_shadow", light, ctx.settings.area_shadow_size,
                                       self.diagonal, self._face_matrices(light))
                self.point_caches.append(self.area.cache)
                self.area_index = i
            else:
                self.point_caches.append(CachedDepth(mem, "shadow", f"point{i}_shadow",
                                                     (3 * point_size, 2 * point_size)))
        self._fit_point_faces()
        for cache in self.point_caches:
            cache.texture.compare_func = "<="  # sampler2DShadow: hardware 2x2 PCF on top of the 3x3 taps
            cache.texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self._rendered = False

    # --- light fitting --------------------------------------------------------------------------------
    def _fit_point_faces(self) -> None:
        """Each point light's face matrices at its current position and axis (the draws and the lookups use
        these; refitted whenever a light changes, so a moved light is never looked up with its old faces)."""
        self.point_face_rotations, self.point_faces = [], []
        for light in self.scene.scene.point_lights:
            rotations = self._face_matrices(light) if light.profile != "area" else [None] * len(CUBE_FACES)
            origin = np.asarray(light.position, dtype=np.float64)
            self.point_face_rotations.append(rotations)
            self.point_faces.append([None if r is None else r @ translation(-origin) for r in rotations])

    def _face_matrices(self, light: PointLight) -> list[np.ndarray | None]:
        """Light-relative world (world - light position) -> clip per cube face; None for faces that see only
        directions the light does not emit."""
        diagonal = self.diagonal if self.diagonal > 0 else 1.0
        proj = perspective(90.0, 1.0, diagonal * POINT_NEAR_FRACTION, diagonal * 2.0)
        axis = normalize(np.asarray(light.axis)) if light.profile != "isotropic" else None
        faces: list[np.ndarray | None] = []
        for direction, up in CUBE_FACES:
            d = np.asarray(direction, dtype=np.float64)
            if axis is not None:
                # A face spans directions within ~54.7 deg of its axis; skip it when all are behind the light.
                u = np.asarray(up, dtype=np.float64)
                r = np.cross(d, u)
                corners = [d + sx * r + sy * u for sx in (-1, 1) for sy in (-1, 1)]
                limit = 0.0 if light.profile in ("cosine", "area") else math.cos(math.radians(light.outer_angle_deg))
                if max(float(np.dot(normalize(c), axis)) for c in corners) <= limit - 1e-9 and \
                        float(np.dot(d, axis)) <= limit:
                    faces.append(None)
                    continue
            faces.append(proj @ look_at_rotation(np.zeros(3), d, up))
        return faces

    # --- rendering --------------------------------------------------------------------------------------
    def execute(self, frame: Frame) -> bool:
        motion = frame.read("scene_motion")
        frame.write("shadow_maps", self)
        changed = not self._rendered or bool(motion.moved) or motion.lights_changed
        self.sky_injection.tick()
        invalid = self._invalidation(frame.time, motion)
        # Owed sky slabs (sky_update K, vbct/passes/sky_defer.py) re-inject on frames where nothing moved too.
        frame.write("shadows_changed", changed or bool(invalid.deferred))
        frame.write("shadow_invalidation", invalid)
        if not changed:
            return False  # nothing moved since the maps were drawn
        if self._rendered and motion.lights_changed:
            self._fit_point_faces()
        # The sun's injection maps, redrawn when a lattice asks: their static layers only if a light changed.
        self.injection.invalidate(frame.time, static=not self._rendered or motion.lights_changed)
        self.sky_injection.invalidate(frame.time, invalid.everything)  # its maps draw the movers (sky_inject.py)
        self._draw_points(frame.time, static=not self._rendered or motion.lights_changed)
        self._rendered = True
        frame.stats["shadow_faces"] = int(self.scene.scene.sun is not None) + sum(
            f is not None for faces in self.point_faces for f in faces) + (self.area.face_count if self.area else 0)
        return True

    def _draw_points(self, time: float, static: bool) -> None:
        """Each point light's faces: the static layer if a light changed, the dynamic objects over it."""
        boxes, n = self.movers.at(time), self.point_size
        self.drawer.begin()
        try:
            for cache, faces, light in zip(self.point_caches, self.point_face_rotations, self.scene.scene.point_lights,
                                           strict=True):
                if self.area is not None and cache is self.area.cache:
                    self.area.update(self.drawer, light, static, boxes, time)
                    continue
                origin = np.asarray(light.position, dtype=np.float64)
                tiles = [DepthTile(vp @ translation(-origin), origin, ((f % 3) * n, (f // 3) * n, n, n))
                         for f, vp in enumerate(faces) if vp is not None]
                cache.update(self.drawer, tiles, [static] * len(tiles), boxes, time)
        finally:
            self.drawer.end()

    def _invalidation(self, time: float, motion: object) -> ShadowInvalidation:
        """Old and new boxes of the moved objects and their shadow volumes; everything when a light changed."""
        s = self.scene.scene
        boxes = self.movers.at(time)
        old, self._object_boxes = self._object_boxes, boxes
        if old is None or motion.lights_changed:  # type: ignore[attr-defined]
            return ShadowInvalidation(True)
        moved = [b for i in motion.moved for b in (old[i], boxes[i])]  # type: ignore[attr-defined]
        sun = None if s.sun is None else np.asarray(s.sun.direction, np.float64)
        # A point-light lookup's 3x3 PCF taps, each a bilinear 2x2 compare, read texel centres up to 2 texels
        # away per axis (diagonally 2 sqrt 2), a texel spanning at most 2 / size radians (a 90-degree face's
        # centre): 6 / size radians around the point's ray. Finer than the voxels of a coarse grid, not of a
        # clipmap's finest level (0.2 m voxels, 0.15 m texels 9 m from the light at 128 texels a face).
        # An area light's visibility is its samples' maps: the union of their point volumes.
        points = [np.asarray(p.position, np.float64) for p in s.point_lights if p.profile != "area"]
        points += list(self.area.samples) if self.area is not None else []
        size = min(self.point_size, self.area.size) if self.area is not None else self.point_size
        inv = invalidation(moved, sun, points, (self.lo, self.hi), point_angle=6.0 / size)
        return inv if s.sky is None else self.sky_update.apply(inv, moved)

    def bind_injection(self, program: moderngl.Program | moderngl.ComputeShader, lattice: object,
                       units: Units | None = None, origin: np.ndarray | None = None) -> None:
        """``bind_lights`` relative to the lattice origin (or ``origin``: an injection frame's,
        vbct.passes.voxelize.InjectFrame), with the sun map fitted to ``lattice`` (a
        vbct.passes.voxelize.Lattice; drawn first if it is not current)."""
        units = units or Units.for_program("lights")
        origin = np.asarray(lattice.origin if origin is None else origin, dtype=np.float64)  # type: ignore[attr-defined]
        self.sky_injection.prepare(lattice)  # draws first: drawing binds the scene's material textures
        self.injection.bind(program, units, lattice, origin)
        self.sky_injection.bind(program, units, lattice, origin)
        self.bind_lights(program, units, origin)

    def bind_lights(self, program: moderngl.Program | moderngl.ComputeShader, units: Units | None = None,
                    origin: np.ndarray | None = None) -> None:
        """Set the uniforms of shaders/common/lights.glsl on ``program`` and bind the shadow maps on units from
        ``units`` (a fresh allocation for this program when None). Positions and matrices are relative to
        ``origin`` (float64 world point; default the world origin): the shader's positions must be relative
        to the same point."""
        units = units or Units.for_program("lights")
        s = self.scene.scene
        o = np.zeros(3) if origin is None else np.asarray(origin, dtype=np.float64)
        point_units = [units.texture() for _ in range(MAX_POINT_LIGHTS)]
        # Sampler uniforms always get their own units: two sampler types on one unit is a GL error even
        # when the shader never samples them.
        values: dict[str, object] = {"u_has_sun": int(s.sun is not None), "u_point_count": len(s.point_lights),
                                     "u_shadow_normal_offset": self.normal_offset_texels,
                                     "u_light_min_distance": LIGHT_MIN_DISTANCE_FRACTION * (self.diagonal or 1.0)}
        if s.sun is not None:
            values.update(u_sun_dir=tuple(normalize(np.asarray(s.sun.direction))),
                          u_sun_irradiance=tuple(float(c) * s.sun.intensity for c in s.sun.color))
        n = MAX_POINT_LIGHTS
        pos, inten, axis, params = (np.zeros((n, 4), "f4") for _ in range(4))
        faces = np.tile(np.eye(4, dtype="f4"), (n * 6, 1, 1))
        for i, light in enumerate(s.point_lights):
            self.point_caches[i].texture.use(point_units[i])
            pos[i] = (*(np.asarray(light.position, dtype=np.float64) - o), PROFILE_IDS[light.profile])
            # an area light: its radiance (shaders/common/area_light.glsl integrates the quad)
            area = light.profile == "area"
            inten[i, :3] = area_radiance(light) if area else np.asarray(light.color) * light.intensity
            axis[i] = (*normalize(np.asarray(light.axis)), math.cos(math.radians(light.outer_angle_deg)))
            params[i, :2] = (math.cos(math.radians(light.inner_angle_deg)), self.point_size)
            for f, vp in enumerate(self.point_faces[i]):
                if vp is not None:
                    faces[i * 6 + f] = relative_to(vp, o)
        values.update(u_point_position=pos, u_point_intensity=inten, u_point_axis=axis, u_point_params=params)
        if self.area is not None:
            values.update(self.area.uniforms(o))
        set_uniforms(program, **values)
        self._bind_area(program, point_units)
        if "u_point_face_matrix" in program:
            program["u_point_face_matrix"].write(np.ascontiguousarray(faces.transpose(0, 2, 1)).tobytes())  # type: ignore[union-attr]
        if "u_point_shadow" in program:
            member = program["u_point_shadow"]
            numbers = np.asarray(point_units, dtype="i4")[: member.array_length]  # type: ignore[union-attr]
            member.write(numbers.tobytes())  # type: ignore[union-attr]

    def _bind_area(self, program: moderngl.Program | moderngl.ComputeShader, point_units: list[int]) -> None:
        """The area light's atlas sampler shares its light's unit (same texture, same sampler type), and with
        no area light the first point unit: no unit of its own, so no limit moves."""
        if "u_area_shadow" in program:
            program["u_area_shadow"].value = point_units[max(self.area_index, 0)]  # type: ignore[union-attr]
        if self.area is not None and "u_area_face_matrix" in program:
            program["u_area_face_matrix"].write(self.area.face_matrices())  # type: ignore[union-attr]
