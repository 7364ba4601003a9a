"""Shadow maps: an orthographic map for the sun fitted to the scene, a 6-face atlas per point/spot light.

Reads the scene geometry; writes ``shadow_maps``. Re-rendered only when a light or a dynamic object moved
(a static scene renders its shadow maps once). Bias: slope-scaled polygon offset at render time plus a
normal offset of ``normal_offset_texels`` shadow texels at lookup (shaders/common/lights.glsl).

Precision: the sun map is drawn relative to the scene's centre and each point light's faces relative to the
light (float64 compositions, see vbct/transforms.py); ``bind_lights`` hands the lookup matrices and light
positions relative to the caller's origin (the eye, or a voxel lattice's origin). Near plane and the
closest distance to a light are fractions of the scene diagonal, so every scale behaves the same.
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from vbct.errors import SceneError
from vbct.gpu_scene import mat4_bytes, set_uniforms
from vbct.passes.base import Frame, PassContext, RenderPass
from vbct.scene.model import PointLight
from vbct.structures.lattice import transformed_bounds
from vbct.transforms import (
    CUBE_FACES,
    look_at,
    look_at_rotation,
    normalize,
    ortho,
    perspective,
    relative_to,
    translation,
)
from vbct.units import Units

MAX_POINT_LIGHTS = 4  # shaders/common/lights.glsl
PROFILE_IDS = {"isotropic": 0, "cosine": 1, "spot": 2}
# Maps [-1,1] clip space to [0,1] texture space.
_BIAS = np.array([[0.5, 0, 0, 0.5], [0, 0.5, 0, 0.5], [0, 0, 0.5, 0.5], [0, 0, 0, 1.0]])
POINT_NEAR_FRACTION = 1e-4  # point-light shadow near plane / scene diagonal
LIGHT_MIN_DISTANCE_FRACTION = 1e-6  # a shaded point is never closer to a point light than this x diagonal


class ShadowPass(RenderPass):
    name = "shadow"
    reads = ("scene_motion",)
    writes = ("shadow_maps",)
    provides = ("shadows_changed",)  # for whatever injects light into voxels

    def __init__(self, ctx: PassContext, normal_offset_texels: float = 1.5,
                 slope_bias: tuple[float, float] = (2.0, 4.0)) -> None:
        super().__init__(ctx.gpu, ctx.scene)
        gpu, scene = ctx.gpu, ctx.scene
        sun_size, point_size = ctx.settings.shadow_size, ctx.settings.point_shadow_size
        s = scene.scene
        if len(s.point_lights) > MAX_POINT_LIGHTS:
            raise SceneError(f"scene '{s.name}': {len(s.point_lights)} point/spot lights, at most "
                             f"{MAX_POINT_LIGHTS} are supported; remove some")
        for light in s.point_lights:
            if light.profile not in PROFILE_IDS:
                raise SceneError(f"scene '{s.name}': unknown light profile '{light.profile}' "
                                 f"(use one of {', '.join(PROFILE_IDS)})")
        self.sun_size, self.point_size = sun_size, point_size
        self.normal_offset_texels = normal_offset_texels
        self.slope_bias = slope_bias
        self.program = gpu.shaders.program("common/scene.vert", "shadow.frag")
        self.lo, self.hi = s.bounds()
        self.diagonal = float(np.linalg.norm(self.hi - self.lo))
        mem = gpu.memory
        self.sun_map = self.sun_fbo = None
        if s.sun is not None:
            self.sun_map = mem.depth_texture("shadow", "sun_shadow", (sun_size, sun_size))
            self.sun_fbo = gpu.memory.framebuffer("shadow", depth=self.sun_map)
            self.sun_matrix, self.sun_texel_world = self._fit_sun()
        self.point_maps, self.point_fbos = [], []
        self.point_faces: list[list[np.ndarray | None]] = []  # world -> clip per face (float64)
        self.point_face_rotations: list[list[np.ndarray | None]] = []  # light-relative world -> clip
        for i, light in enumerate(s.point_lights):
            tex = mem.depth_texture("shadow", f"point{i}_shadow", (3 * point_size, 2 * point_size))
            self.point_maps.append(tex)
            self.point_fbos.append(gpu.memory.framebuffer("shadow", depth=tex))
            rotations = self._face_matrices(light)
            self.point_face_rotations.append(rotations)
            origin = np.asarray(light.position, dtype=np.float64)
            self.point_faces.append([None if r is None else r @ translation(-origin) for r in rotations])
        for tex in [self.sun_map, *self.point_maps]:
            if tex is not None:
                tex.compare_func = "<="  # sampler2DShadow: hardware 2x2 PCF on top of the 3x3 taps
                tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self._rendered = False

    # --- light fitting --------------------------------------------------------------------------------
    def _fit_sun(self) -> tuple[np.ndarray, float]:
        sun = self.scene.scene.sun
        assert sun is not None
        d = normalize(np.asarray(sun.direction))
        centre = (self.lo + self.hi) / 2
        view = look_at(centre + d * self.diagonal, centre, (0.0, 1.0, 0.0))
        a, b = transformed_bounds(self.lo, self.hi, view)  # the scene bounds in light space
        pad = 0.01 * self.diagonal
        proj = ortho(a[0] - pad, b[0] + pad, a[1] - pad, b[1] + pad, -b[2] - pad, -a[2] + pad)
        self.sun_view_proj = proj @ view
        self.sun_centre = centre  # the sun map is drawn relative to it
        texel = max(b[0] - a[0], b[1] - a[1]) / self.sun_size
        return _BIAS @ self.sun_view_proj, float(texel)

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
                limit = 0.0 if light.profile == "cosine" else math.cos(math.radians(light.outer_angle_deg))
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
        frame.write("shadows_changed", changed)
        if not changed:
            return False  # nothing moved since the maps were drawn
        ctx = self.gpu.ctx
        self.scene.bind_materials()
        set_uniforms(self.program, **self.scene.material_uniforms())
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)  # thin two-sided geometry must cast shadows from both sides
        ctx.polygon_offset = self.slope_bias
        try:
            if self.sun_fbo is not None:
                self.sun_fbo.use()
                self.sun_fbo.clear(depth=1.0)
                vp = relative_to(self.sun_view_proj, self.sun_centre)
                self.program["u_view_proj"].write(mat4_bytes(vp))  # type: ignore[union-attr]
                self.scene.draw(self.program, frame.time, world_to_frame=translation(-self.sun_centre))
            for fbo, faces, light in zip(self.point_fbos, self.point_face_rotations, self.scene.scene.point_lights,
                                         strict=True):
                to_light = translation(-np.asarray(light.position, dtype=np.float64))
                fbo.use()
                fbo.clear(depth=1.0)
                for f, vp in enumerate(faces):
                    if vp is None:
                        continue
                    n = self.point_size
                    fbo.viewport = ((f % 3) * n, (f // 3) * n, n, n)
                    fbo.use()  # moderngl applies a framebuffer's viewport when it is bound
                    self.program["u_view_proj"].write(mat4_bytes(vp))  # type: ignore[union-attr]
                    self.scene.draw(self.program, frame.time, world_to_frame=to_light)
        finally:
            ctx.polygon_offset = (0.0, 0.0)
        self._rendered = True
        frame.stats["shadow_faces"] = int(self.sun_fbo is not None) + sum(
            f is not None for faces in self.point_faces for f in faces)
        return True

    def bind_lights(self, program: moderngl.Program | moderngl.ComputeShader, units: Units | None = None,
                    origin: np.ndarray | None = None) -> None:
        """Set the uniforms of shaders/common/lights.glsl on ``program`` and bind the shadow maps on units from
        ``units`` (a fresh allocation for this program when None). Positions and matrices are relative to
        ``origin`` (float64 world point; default the world origin): the shader's positions must be relative
        to the same point."""
        units = units or Units.for_program("lights")
        s = self.scene.scene
        o = np.zeros(3) if origin is None else np.asarray(origin, dtype=np.float64)
        sun_unit = units.texture()
        point_units = [units.texture() for _ in range(MAX_POINT_LIGHTS)]
        # Sampler uniforms always get their own units: two sampler types on one unit is a GL error even
        # when the shader never samples them.
        values: dict[str, object] = {"u_has_sun": int(s.sun is not None), "u_point_count": len(s.point_lights),
                                     "u_shadow_normal_offset": self.normal_offset_texels,
                                     "u_light_min_distance": LIGHT_MIN_DISTANCE_FRACTION * (self.diagonal or 1.0),
                                     "u_sun_shadow": sun_unit}
        if s.sun is not None:
            assert self.sun_map is not None
            self.sun_map.use(sun_unit)
            values.update(u_sun_dir=tuple(normalize(np.asarray(s.sun.direction))),
                          u_sun_irradiance=tuple(float(c) * s.sun.intensity for c in s.sun.color),
                          u_sun_texel_world=self.sun_texel_world)
            if "u_sun_matrix" in program:
                program["u_sun_matrix"].write(mat4_bytes(relative_to(self.sun_matrix, o)))  # type: ignore[union-attr]
        n = MAX_POINT_LIGHTS
        pos, inten, axis, params = (np.zeros((n, 4), "f4") for _ in range(4))
        faces = np.tile(np.eye(4, dtype="f4"), (n * 6, 1, 1))
        for i, light in enumerate(s.point_lights):
            self.point_maps[i].use(point_units[i])
            pos[i] = (*(np.asarray(light.position, dtype=np.float64) - o), PROFILE_IDS[light.profile])
            inten[i, :3] = np.asarray(light.color) * light.intensity
            axis[i] = (*normalize(np.asarray(light.axis)), math.cos(math.radians(light.outer_angle_deg)))
            params[i, :2] = (math.cos(math.radians(light.inner_angle_deg)), self.point_size)
            for f, vp in enumerate(self.point_faces[i]):
                if vp is not None:
                    faces[i * 6 + f] = relative_to(vp, o)
        values.update(u_point_position=pos, u_point_intensity=inten, u_point_axis=axis, u_point_params=params)
        set_uniforms(program, **values)
        if "u_point_face_matrix" in program:
            program["u_point_face_matrix"].write(np.ascontiguousarray(faces.transpose(0, 2, 1)).tobytes())  # type: ignore[union-attr]
        if "u_point_shadow" in program:
            member = program["u_point_shadow"]
            numbers = np.asarray(point_units, dtype="i4")[: member.array_length]  # type: ignore[union-attr]
            member.write(numbers.tobytes())  # type: ignore[union-attr]
