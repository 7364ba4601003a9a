"""Scene model: plain dataclasses shared by the rasterizer, the voxelizer and the path-traced reference.

Conventions (everything downstream relies on them):
- World space is right-handed, Y up, in the scene's own units (Cornell: mm, Sponza: ~cm).
- Colours are linear RGB. Radiance L, irradiance E = intensity * colour for the sun (at normal incidence),
  radiant intensity I = intensity * colour for point/spot lights (per steradian).
- Shading model (the reference renders exactly this in Mitsuba 3):
      f(wi, wo) = albedo / pi  +  specular * D_GGX(h; a) * G_Smith(wi, wo; a) / (4 |n.wi| |n.wo|)
  with a = roughness^2 (perceptual roughness), separable Smith G, and a *constant* specular weight
  (no Fresnel term), which is Mitsuba's roughconductor with material='none' scaled by `specular`.
  OBJ mapping (see loading.py): albedo = Kd (x map_Kd), specular = mean(Ks) * SPECULAR_SCALE
  (x map_Ks), roughness from the Phong exponent Ns via the Beckmann-equivalent a = sqrt(2 / (Ns + 2)).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vbct.scene.sky import Sky
from vbct.transforms import trs

Vec3 = tuple[float, float, float]


@dataclass
class Texture:
    """An image used by a material: a file (loaded on demand) or pixels made in code.

    ``pixels`` is (H, W, C) uint8 with row 0 at the *top* of the image; UV v = 0 is the bottom row (OBJ).
    """

    path: Path | None = None
    pixels: np.ndarray | None = None

    def load(self) -> np.ndarray:
        if self.pixels is None:
            from vbct.scene.images import load_image  # local: Pillow only when a file texture is used

            assert self.path is not None
            self.pixels = load_image(self.path)
        return self.pixels

    @property
    def label(self) -> str:
        return str(self.path) if self.path is not None else "<procedural>"


@dataclass
class Material:
    name: str
    base_color: Vec3 = (0.8, 0.8, 0.8)
    base_color_texture: Texture | None = None  # RGB(A); its alpha is a cut-out mask if alpha_texture is None
    alpha_texture: Texture | None = None  # greyscale cut-out mask (OBJ map_d)
    alpha_cutoff: float = 0.5  # texels with alpha below this are holes (not drawn, not voxelized)
    normal_texture: Texture | None = None  # tangent-space normal map
    normal_green_down: bool = False  # DirectX-style normal map (green = -Y), e.g. Crytek's *_ddn
    roughness: float = 0.5  # perceptual roughness in [0, 1]; GGX alpha = roughness^2
    specular: float = 0.0  # constant weight of the GGX lobe, in [0, 1]
    specular_texture: Texture | None = None  # greyscale multiplier of `specular` (OBJ map_Ks)
    emission: Vec3 = (0.0, 0.0, 0.0)  # emitted radiance
    two_sided: bool = True  # shade the side facing the viewer (thin cloths, leaves)

    @property
    def has_alpha_mask(self) -> bool:
        return self.alpha_texture is not None or (
            self.base_color_texture is not None and self.base_color_texture.load().shape[2] == 4
        )


@dataclass
class MeshPart:
    """Triangles sharing one material. Vertices are not shared between parts."""

    positions: np.ndarray  # (V, 3) float32, relative to ``origin``
    normals: np.ndarray  # (V, 3) float32, unit length (loaders repair zero/NaN normals)
    uvs: np.ndarray  # (V, 2) float32
    indices: np.ndarray  # (T, 3) uint32
    material: int  # index into Scene.materials
    name: str = ""
    # float64 position of the part's own origin: world (or object) point = origin + positions, so a part far
    # from the world origin keeps float32 precision in its vertices (the GPU composes the rest in float64).
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def triangle_count(self) -> int:
        return int(self.indices.shape[0])

    def world_positions(self) -> np.ndarray:
        """(V, 3) float64 positions in the space the part lives in (world, or object space)."""
        return np.asarray(self.positions, np.float64) + np.asarray(self.origin, np.float64)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        o = np.asarray(self.origin, np.float64)
        return self.positions.min(axis=0) + o, self.positions.max(axis=0) + o


def _segment(times: list[float], t: float, loop: bool) -> tuple[int, float]:
    """Keyframe interval (index of its first key) and blend weight at time t; loops over the key span."""
    t0, t1 = times[0], times[-1]
    if loop and t1 > t0:
        t = t0 + (t - t0) % (t1 - t0)
    t = min(max(t, t0), t1)
    for i in range(len(times) - 1):
        if t <= times[i + 1]:
            span = times[i + 1] - times[i]
            return i, 0.0 if span == 0 else (t - times[i]) / span
    return max(len(times) - 2, 0), 1.0


def _lerp(a: Vec3, b: Vec3, w: float) -> Vec3:
    return tuple(float(p + (q - p) * w) for p, q in zip(a, b, strict=True))  # type: ignore[return-value]


@dataclass
class Keyframe:
    time: float  # seconds
    translation: Vec3 = (0.0, 0.0, 0.0)
    rotation_deg: Vec3 = (0.0, 0.0, 0.0)  # Euler angles, applied X then Y then Z
    scale: float = 1.0


@dataclass
class Animation:
    """Piecewise-linear keyframes; loops with the last keyframe's time as the period when ``loop``."""

    keyframes: list[Keyframe]
    loop: bool = True

    def sample(self, t: float) -> Keyframe:
        keys = self.keyframes
        if len(keys) == 1:
            return keys[0]
        i, w = _segment([k.time for k in keys], t, self.loop)
        a, b = keys[i], keys[i + 1]
        return Keyframe(a.time + (b.time - a.time) * w, _lerp(a.translation, b.translation, w),
                        _lerp(a.rotation_deg, b.rotation_deg, w), a.scale + (b.scale - a.scale) * w)

    def matrix(self, t: float) -> np.ndarray:
        """Model matrix (4x4 float64, column vectors: world = M @ [p, 1]) at time t."""
        k = self.sample(t)
        return trs(k.translation, k.rotation_deg, k.scale)


@dataclass
class DynamicObject:
    """A mesh that moves: its parts are in object space, placed by ``animation.matrix(t)``."""

    name: str
    parts: list[MeshPart]
    animation: Animation


@dataclass
class SunLight:
    direction: Vec3  # unit vector from the scene *towards* the sun
    color: Vec3 = (1.0, 1.0, 1.0)
    intensity: float = 1.0  # irradiance on a surface facing the sun = intensity * color


@dataclass
class PointLight:
    """A point or spot light with radiant intensity I(theta) = intensity * color * profile(theta).

    profile 'isotropic': 1.  'cosine': max(0, cos theta) around ``axis`` (a small area light facing
    ``axis``: I = L * A * cos theta).  'spot': smoothstep between the outer and inner cone angles.
    'area': the real one-sided area light ``area_quad`` (facing ``axis``, radiance ``area_radiance``, or
    intensity * colour / area when None; ``position`` is its centre): exact polygon irradiance times the
    visibility of AREA_SHADOW_SAMPLES shadow maps from points spread over it (vbct/passes/area_shadow.py).
    """

    position: Vec3
    color: Vec3 = (1.0, 1.0, 1.0)
    intensity: float = 1.0
    profile: str = "isotropic"
    axis: Vec3 = (0.0, -1.0, 0.0)
    inner_angle_deg: float = 30.0
    outer_angle_deg: float = 45.0
    # The area light this point light stands for (the reference renders the real quad).
    area_quad: tuple[Vec3, Vec3, Vec3, Vec3] | None = None
    area_radiance: Vec3 | None = None

    PROFILES = ("isotropic", "cosine", "spot", "area")


def quad_area_normal(quad: object) -> tuple[float, np.ndarray]:
    """Area and unit normal (right-handed in the corner order) of a planar quad, float64."""
    q = np.asarray(quad, np.float64)
    n = 0.5 * (np.cross(q[1] - q[0], q[2] - q[0]) + np.cross(q[2] - q[0], q[3] - q[0]))
    area = float(np.linalg.norm(n))
    return area, n / max(area, 1e-30)


def area_radiance(light: PointLight) -> np.ndarray:
    """Emitted radiance of a light's ``area_quad``: ``area_radiance``, else intensity * colour / area."""
    if light.area_radiance is not None:
        return np.asarray(light.area_radiance, np.float64)
    area, _ = quad_area_normal(light.area_quad)
    return np.asarray(light.color, np.float64) * light.intensity / max(area, 1e-30)


def light_defines(scene: Scene) -> dict[str, object]:
    """Defines for programs that include shaders/common/lights.glsl: AREA_LIGHTS only when a light is an area
    light, NO_POINT_LIGHTS when there is no point light at all (llvmpipe executes an untaken branch under a
    mask, so the area path costs every pixel otherwise, and the point-light path with its 9 PCF taps took a
    third of Sponza's direct pass: 57 -> 39 CPU ms)."""
    if not scene.point_lights:
        return {"NO_POINT_LIGHTS": 1}
    return {"AREA_LIGHTS": 1} if any(p.profile == "area" for p in scene.point_lights) else {}


@dataclass
class Camera:
    eye: Vec3
    target: Vec3
    up: Vec3 = (0.0, 1.0, 0.0)
    fov_y_deg: float = 60.0
    near: float = 0.1
    far: float = 1000.0


@dataclass
class CameraKey:
    time: float
    eye: Vec3
    target: Vec3
    fov_y_deg: float


@dataclass
class CameraPath:
    """Scripted camera: keyframes interpolated linearly (eye, target, fov); shared by bench and viewer."""

    keys: list[CameraKey]
    loop: bool = False

    @property
    def duration(self) -> float:
        return self.keys[-1].time - self.keys[0].time

    def at(self, t: float, base: Camera) -> Camera:
        keys = self.keys
        if len(keys) == 1:
            a = b = keys[0]
            w = 0.0
        else:
            i, w = _segment([k.time for k in keys], t, self.loop)
            a, b = keys[i], keys[i + 1]
        return Camera(_lerp(a.eye, b.eye, w), _lerp(a.target, b.target, w), base.up,
                      a.fov_y_deg + (b.fov_y_deg - a.fov_y_deg) * w, base.near, base.far)


@dataclass
class Scene:
    name: str
    materials: list[Material]
    parts: list[MeshPart]  # static geometry, world space
    camera: Camera
    sun: SunLight | None = None
    point_lights: list[PointLight] = field(default_factory=list)
    dynamic_objects: list[DynamicObject] = field(default_factory=list)
    camera_path: CameraPath | None = None
    ambient: Vec3 = (0.0, 0.0, 0.0)  # constant sky radiance; the only term AO multiplies (only without ``sky``)
    # The sky (vbct/scene/sky.py): traced by every cone with its visibility; replaces ``ambient`` x AO.
    sky: Sky | None = None
    # Emissive surfaces already represented by a point light are drawn as emissive but never injected
    # into voxels (so their light is not counted twice).
    emission_is_light_proxy: bool = False
    source: Path | None = None  # scene file, for error messages and relative paths

    @property
    def triangle_count(self) -> int:
        return sum(p.triangle_count for p in self.parts) + sum(
            p.triangle_count for d in self.dynamic_objects for p in d.parts)

    def bounds(self, time: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds of the static geometry, and of dynamic objects over their whole animation
        (``time=None``) or at one time."""
        lo = np.full(3, np.inf)
        hi = np.full(3, -np.inf)
        for p in self.parts:
            a, b = p.bounds()
            lo, hi = np.minimum(lo, a), np.maximum(hi, b)
        for obj in self.dynamic_objects:
            times = [k.time for k in obj.animation.keyframes] if time is None else [time]
            if time is None:  # sample densely between keys so rotations are covered
                times = np.linspace(min(times), max(times), 33).tolist()
            for t in times:
                m = obj.animation.matrix(t)
                for p in obj.parts:
                    w = p.world_positions() @ m[:3, :3].T + m[:3, 3]
                    lo, hi = np.minimum(lo, w.min(axis=0)), np.maximum(hi, w.max(axis=0))
        return lo.astype(np.float64), hi.astype(np.float64)
