"""TOML scene files -> model.Scene.

Schema (every key is checked: unknown keys, wrong types and wrong lengths are SceneErrors naming the file
and the key path, e.g. ``sun.colour`` or ``dynamic_objects[1].keys[0].rotate``)::

    name = "sponza"                      # optional, default: the file's stem
    camera_path = "sponza_path.json"     # optional camera-path JSON (vbct.scene.camera_path)
    ambient = [0, 0, 0]                  # optional constant radiance x AO (scenes without [sky] only)
    emission_is_light_proxy = false      # optional: emissive surfaces stand for the point lights

    [camera]                             # required
    eye = [x, y, z]                      # required
    target = [x, y, z]                   # required
    up = [0, 1, 0]                       # optional
    fov = 60.0                           # vertical, degrees
    near = 0.1
    far = 1000.0

    [sun]                                # optional
    direction = [x, y, z]                # towards the sun; normalised at load
    color = [1, 1, 1]
    intensity = 1.0                      # irradiance at normal incidence = intensity * color

    [sky]                                # optional (vbct/scene/sky.py); replaces ambient
    kind = "gradient"                    # "none" | "constant" | "gradient"
    radiance = [r, g, b]                 # constant: the radiance from every direction
    zenith = [r, g, b]                   # gradient: straight up              } linear in the direction's y
    horizon = [r, g, b]                  # gradient: at the horizon           } between them
    ground = [r, g, b]                   # gradient, optional: straight down (default: horizon)

    [[point_lights]]                     # any number
    position = [x, y, z]                 # required
    color = [1, 1, 1]
    intensity = 1.0                      # radiant intensity (per steradian)
    profile = "isotropic"                # "isotropic" | "cosine" | "spot" | "area" (the real area_quad)
    axis = [0, -1, 0]                    # for cosine / spot; normalised at load
    inner_angle = 30.0                   # spot, degrees
    outer_angle = 45.0
    area_quad = [[x,y,z], [x,y,z], [x,y,z], [x,y,z]]   # optional: the area light it stands for
    area_radiance = [r, g, b]

    [[meshes]]                           # static geometry, any number
    path = "@assets/sponza/sponza.obj"   # relative to this file, absolute, or @assets/... (asset root)
    scale = 1.0                          # number or [x, y, z]      } applied at load: scale, then
    rotate_deg = [0, 0, 0]               # Euler X then Y then Z    } rotate, then translate
    translate = [0, 0, 0]                #                          } (positions and normals)
    material = { base_color = [..], roughness = .., specular = .., emission = [..], two_sided = true }
                                         # optional override: ONE plain material for every part of the mesh

    [[dynamic_objects]]                  # any number
    name = "bunny"                       # optional, default: the file's stem
    path = "@assets/objects/bun_zipper_res2.ply"
    scale = 1500.0                       # optional object-space placement baked into the mesh
    rotate_deg = [0, 0, 0]               # (same rules as for meshes)
    translate = [0, 0, 0]
    material = { base_color = [0.8, 0.2, 0.2] }        # optional override (as above)
    loop = true                          # animation loops with the last key's time as period
    [[dynamic_objects.keys]]             # >= 1, sorted by t
    t = 0.0                              # seconds, required
    translate = [x, y, z]
    rotate_deg = [x, y, z]
    scale = 1.0

Validation is hand-written (``_Table``) rather than pydantic: pydantic's messages drop the list of allowed keys
("Extra inputs are not permitted") and the domain advice (sort keys by t, zero direction), its lax mode
coerces strings to numbers and allows NaN unless each field says otherwise, and importing and defining the
models costs ~0.4 s per run; the checks here are not longer than the models plus an error formatter would be.

``@assets/`` paths need an asset root: the caller passes ``assets`` (usually ``vbct.paths.asset_root(--assets)``);
``None`` means there is none and such paths raise a SceneError telling the user to pass --assets or set
VBCT_ASSETS.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

from vbct.errors import SceneError
from vbct.scene.camera_path import load_camera_path
from vbct.scene.loading import load_mesh_file
from vbct.scene.mesh_checks import FLOAT32_MAX, check_range
from vbct.scene.model import (
    Animation,
    Camera,
    DynamicObject,
    Keyframe,
    Material,
    MeshPart,
    PointLight,
    Scene,
    SunLight,
)
from vbct.scene.sky import Sky
from vbct.transforms import trs

ASSET_PREFIX = "@assets/"
MAX_POINT_LIGHTS = 4  # shaders/common/lights.glsl (vbct.passes.shadow.MAX_POINT_LIGHTS)

_TOP = ("name", "camera", "camera_path", "ambient", "emission_is_light_proxy", "sun", "sky", "point_lights",
        "meshes", "dynamic_objects")
_CAMERA = ("eye", "target", "up", "fov", "near", "far")
_SUN = ("direction", "color", "intensity")
_SKY = ("kind", "radiance", "zenith", "horizon", "ground")
_SKY_KEYS = {"none": (), "constant": ("radiance",), "gradient": ("zenith", "horizon", "ground")}
_POINT = ("position", "color", "intensity", "profile", "axis", "inner_angle", "outer_angle", "area_quad",
          "area_radiance")
_TRANSFORM = ("scale", "rotate_deg", "translate")
_MESH = ("path", *_TRANSFORM, "material")
_DYNAMIC = ("name", "path", *_TRANSFORM, "material", "loop", "keys")
_KEY = ("t", "translate", "rotate_deg", "scale")
_MATERIAL = ("name", "base_color", "roughness", "specular", "emission", "two_sided")

_REQUIRED = object()


class _Table:
    """One TOML table with its key path; rejects unknown keys up front and reads typed values."""

    def __init__(self, file: Path, data: object, where: str, allowed: tuple[str, ...]) -> None:
        self.file, self.where = file, where
        if not isinstance(data, dict):
            raise self.error(where or "<top level>", f"expected a table with keys {', '.join(allowed)}, got {data!r}")
        self.data = data
        for key in data:
            if key not in allowed:
                section = f"[{where}]" if where else "the top level"
                raise SceneError(f"{file}: unknown key '{self.path(key)}'; allowed in {section}: {', '.join(allowed)}")

    def path(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def error(self, key_path: str, what: str) -> SceneError:
        return SceneError(f"{self.file}: '{key_path}': {what}")

    def has(self, key: str) -> bool:
        return key in self.data

    def _raw(self, key: str, default: object) -> object:
        if key not in self.data:
            if default is _REQUIRED:
                raise SceneError(f"{self.file}: missing required key '{self.path(key)}'")
            return default
        return self.data[key]

    def number(self, key: str, default: object = _REQUIRED, lo: float | None = None, hi: float | None = None,
               lo_open: bool = False) -> float:
        v = self._raw(key, default)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.error(self.path(key), f"expected a number, got {v!r}")
        v = float(v)
        if abs(v) > FLOAT32_MAX:
            raise self.error(self.path(key), f"{v:g} overflows 32-bit floats (|x| <= {FLOAT32_MAX:.3g})")
        if lo is not None and (v < lo or (lo_open and v == lo)):
            raise self.error(self.path(key), f"{v} must be {'>' if lo_open else '>='} {lo}")
        if hi is not None and v > hi:
            raise self.error(self.path(key), f"{v} must be <= {hi}")
        return v

    def string(self, key: str, default: object = _REQUIRED) -> str:
        v = self._raw(key, default)
        if not isinstance(v, str) or not v:
            raise self.error(self.path(key), f"expected a non-empty string, got {v!r}")
        return v

    def boolean(self, key: str, default: object = _REQUIRED) -> bool:
        v = self._raw(key, default)
        if not isinstance(v, bool):
            raise self.error(self.path(key), f"expected true or false, got {v!r}")
        return v

    def vec3(self, key: str, default: object = _REQUIRED, unit: bool = False) -> tuple[float, float, float]:
        v = self._raw(key, default)
        out = _vec3(v, lambda what: self.error(self.path(key), what))
        if unit:
            n = math.sqrt(sum(c * c for c in out))
            if n < 1e-12:
                raise self.error(self.path(key), "a direction must not be the zero vector")
            out = (out[0] / n, out[1] / n, out[2] / n)
        return out

    def scale3(self, key: str) -> tuple[float, float, float]:
        """A uniform (number) or per-axis ([x, y, z]) scale, all non-zero."""
        v = self._raw(key, 1.0)
        if isinstance(v, int | float) and not isinstance(v, bool):
            out = (float(v),) * 3
        else:
            out = _vec3(v, lambda what: self.error(self.path(key), f"{what} (or one number)"))
        if any(not math.isfinite(c) or c == 0.0 for c in out):
            raise self.error(self.path(key), f"scale must be finite and non-zero, got {v!r}")
        return out  # type: ignore[return-value]

    def tables(self, key: str, allowed: tuple[str, ...]) -> list[_Table]:
        v = self._raw(key, [])
        if not isinstance(v, list):
            raise self.error(self.path(key), f"expected an array of tables ([[{self.path(key)}]]), got {v!r}")
        return [_Table(self.file, item, f"{self.path(key)}[{i}]", allowed) for i, item in enumerate(v)]

    def table(self, key: str, allowed: tuple[str, ...]) -> _Table | None:
        if key not in self.data:
            return None
        return _Table(self.file, self.data[key], self.path(key), allowed)


def _vec3(v: object, error) -> tuple[float, float, float]:  # error: Callable[[str], SceneError]
    if not isinstance(v, list) or len(v) != 3:
        raise error(f"expected a list of 3 numbers [x, y, z], got {v!r}")
    if any(isinstance(c, bool) or not isinstance(c, int | float) or not math.isfinite(c) for c in v):
        raise error(f"expected 3 finite numbers, got {v!r}")
    if any(abs(float(c)) > FLOAT32_MAX for c in v):
        raise error(f"{v!r} overflows 32-bit floats (|x| <= {FLOAT32_MAX:.3g})")
    return (float(v[0]), float(v[1]), float(v[2]))


def resolve_path(raw: str, scene_file: Path, assets: Path | None, key_path: str) -> Path:
    """``@assets/x`` -> asset root / x; relative paths -> beside the scene file; absolute paths as they are."""
    if raw.startswith(ASSET_PREFIX) or raw == ASSET_PREFIX.rstrip("/"):
        if assets is None:
            raise SceneError(f"{scene_file}: '{key_path}' = {raw!r} needs the external asset root, but none was "
                             "found; pass --assets DIR or set VBCT_ASSETS (e.g. to ../shared/scenes)")
        return Path(assets) / raw[len(ASSET_PREFIX):]
    p = Path(raw).expanduser()
    return p if p.is_absolute() else scene_file.parent / p


def transform_matrix(scale: tuple[float, float, float], rotate_deg: tuple[float, float, float],
                     translate: tuple[float, float, float]) -> np.ndarray:
    """4x4 world = T @ Rz @ Ry @ Rx @ S (the same Euler order as model.Animation: vbct.transforms.trs)."""
    return trs(translate, rotate_deg, scale)


def transform_part(part: MeshPart, m: np.ndarray, where: str = "transform") -> MeshPart:
    """A copy of ``part`` with positions and normals (inverse transpose) transformed by the 4x4 ``m``;
    ``where`` names the transform in the error raised when positions leave float32 range."""
    linear = m[:3, :3]
    pos = part.world_positions() @ linear.T + m[:3, 3]
    check_range(Path(where), pos, "transformed vertex")
    # Positions stay relative to the part's (float64) bounds centre: a large translate keeps its precision.
    origin = (pos.min(axis=0) + pos.max(axis=0)) / 2 if len(pos) else np.zeros(3)
    pos = pos - origin
    nrm = part.normals.astype(np.float64) @ np.linalg.inv(linear)  # rows: n' = inv(L).T @ n
    length = np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm = np.where(length > 1e-20, nrm / np.maximum(length, 1e-30), (0.0, 1.0, 0.0))
    idx = part.indices[:, ::-1] if np.linalg.det(linear) < 0 else part.indices  # mirroring flips winding
    return MeshPart(positions=np.ascontiguousarray(pos, dtype=np.float32),
                    normals=np.ascontiguousarray(nrm, dtype=np.float32), uvs=part.uvs,
                    indices=np.ascontiguousarray(idx), material=part.material, name=part.name,
                    origin=origin)


def _read_transform(t: _Table) -> np.ndarray | None:
    if not any(t.has(k) for k in _TRANSFORM):
        return None
    return transform_matrix(t.scale3("scale"), t.vec3("rotate_deg", [0.0, 0.0, 0.0]),
                            t.vec3("translate", [0.0, 0.0, 0.0]))


def _override_material(t: _Table, default_name: str) -> Material:
    return Material(
        name=t.string("name", default_name),
        base_color=t.vec3("base_color", [0.8, 0.8, 0.8]),
        roughness=t.number("roughness", 0.5, lo=0.0, hi=1.0),
        specular=t.number("specular", 0.0, lo=0.0, hi=1.0),
        emission=t.vec3("emission", [0.0, 0.0, 0.0]),
        two_sided=t.boolean("two_sided", True),
    )


def _load_mesh(t: _Table, file: Path, assets: Path | None, materials: list[Material],
               name: str | None = None, strict: bool = False) -> list[MeshPart]:
    """Load ``path`` (with optional material override and transform), appending its materials."""
    raw = t.string("path")
    mesh_path = resolve_path(raw, file, assets, t.path("path"))
    transform = _read_transform(t)
    override = t.table("material", _MATERIAL)
    try:
        parts, mats = load_mesh_file(mesh_path, material_offset=len(materials), strict=strict)
    except SceneError as e:
        raise SceneError(f"{e} (referenced by {file}: '{t.path('path')}')") from e
    if override is not None:
        mats = [_override_material(override, name or mesh_path.stem)]
        for p in parts:
            p.material = len(materials)
    materials.extend(mats)
    if transform is not None:
        parts = [transform_part(p, transform, f"{file}: '{t.path('scale')}' on {mesh_path.name}") for p in parts]
    return parts


def _read_toml(file: Path) -> dict:
    try:
        with file.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError as e:
        raise SceneError(f"{file}: scene file not found; check the path or the scene name") from e
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"{file}: not valid TOML ({e})") from e
    except UnicodeDecodeError as e:
        raise SceneError(f"{file}: not a text TOML file (invalid UTF-8 at byte {e.start}); the file is corrupt") from e
    except OSError as e:
        raise SceneError(f"{file}: cannot read scene file ({e})") from e


def _camera(top: _Table) -> Camera:
    cam_t = top.table("camera", _CAMERA)
    if cam_t is None:
        raise SceneError(f"{top.file}: missing required table [camera] (eye, target, fov, ...)")
    camera = Camera(eye=cam_t.vec3("eye"), target=cam_t.vec3("target"), up=cam_t.vec3("up", [0.0, 1.0, 0.0], unit=True),
                    fov_y_deg=cam_t.number("fov", 60.0, lo=0.0, lo_open=True, hi=179.0),
                    near=cam_t.number("near", 0.1, lo=0.0, lo_open=True), far=cam_t.number("far", 1000.0))
    if camera.far <= camera.near:
        raise cam_t.error(cam_t.path("far"), f"far ({camera.far}) must be greater than near ({camera.near})")
    if camera.eye == camera.target:
        raise cam_t.error("camera", "eye and target are the same point")
    return camera


def _sun(top: _Table) -> SunLight | None:
    sun_t = top.table("sun", _SUN)
    if sun_t is None:
        return None
    return SunLight(direction=sun_t.vec3("direction", unit=True), color=sun_t.vec3("color", [1.0, 1.0, 1.0]),
                    intensity=sun_t.number("intensity", 1.0, lo=0.0))


def _sky(top: _Table) -> Sky | None:
    sky_t = top.table("sky", _SKY)
    if sky_t is None:
        return None
    if not sky_t.has("kind"):
        raise sky_t.error("sky.kind", f"missing; set kind = one of {', '.join(_SKY_KEYS)}")
    kind = sky_t.string("kind")
    if kind not in _SKY_KEYS:
        raise sky_t.error("sky.kind", f"{kind!r} is not one of {', '.join(_SKY_KEYS)}")
    for key in sky_t.data:
        if key != "kind" and key not in _SKY_KEYS[kind]:
            takes = ", ".join(_SKY_KEYS[kind]) or "no other key"
            raise sky_t.error(sky_t.path(key), f"not used by kind = {kind!r}, which takes {takes}; remove it")
    if kind != "none" and top.has("ambient"):
        raise top.error("ambient", "a scene with a [sky] has no ambient term (the cones see the sky); remove "
                                   "'ambient' or set sky.kind = \"none\"")

    def radiance(key: str) -> tuple[float, float, float]:
        v = sky_t.vec3(key)
        if min(v) < 0.0:
            raise sky_t.error(sky_t.path(key), f"{list(v)}: a radiance must not be negative")
        return v

    if kind == "none":
        return None
    if kind == "constant":
        return Sky.constant(radiance("radiance"))
    return Sky.gradient(radiance("zenith"), radiance("horizon"), radiance("ground") if sky_t.has("ground") else None)


def _point_light(lt: _Table) -> PointLight:
    profile = lt.string("profile", "isotropic")
    if profile not in PointLight.PROFILES:
        raise lt.error(lt.path("profile"), f"{profile!r} is not one of {', '.join(PointLight.PROFILES)}")
    inner = lt.number("inner_angle", 30.0, lo=0.0, hi=180.0)
    outer = lt.number("outer_angle", 45.0, lo=0.0, hi=180.0)
    if profile == "spot" and outer <= inner:
        raise lt.error(lt.path("outer_angle"), f"outer_angle ({outer}) must exceed inner_angle ({inner})")
    quad = None
    if lt.has("area_quad"):
        raw_quad = lt.data["area_quad"]
        if not isinstance(raw_quad, list) or len(raw_quad) != 4:
            raise lt.error(lt.path("area_quad"), f"expected 4 corners [[x,y,z], ...], got {raw_quad!r}")
        quad_key = lt.path("area_quad")
        quad = tuple(_vec3(c, lambda what, t=lt, k=quad_key: t.error(k, what)) for c in raw_quad)
    if profile == "area" and quad is None:
        raise lt.error(lt.path("profile"), "an 'area' light needs its area_quad (4 corners)")
    return PointLight(position=lt.vec3("position"), color=lt.vec3("color", [1.0, 1.0, 1.0]),
                      intensity=lt.number("intensity", 1.0, lo=0.0), profile=profile,
                      axis=lt.vec3("axis", [0.0, -1.0, 0.0], unit=True), inner_angle_deg=inner,
                      outer_angle_deg=outer, area_quad=quad,  # type: ignore[arg-type]
                      area_radiance=lt.vec3("area_radiance") if lt.has("area_radiance") else None)


def _point_lights(top: _Table) -> list[PointLight]:
    tables = top.tables("point_lights", _POINT)
    if len(tables) > MAX_POINT_LIGHTS:
        raise top.error("point_lights", f"{len(tables)} point lights; at most {MAX_POINT_LIGHTS} are supported "
                                        "(shaders/common/lights.glsl), remove some")
    return [_point_light(lt) for lt in tables]


def _animation(dt: _Table) -> Animation:
    keys: list[Keyframe] = []
    for kt in dt.tables("keys", _KEY):
        k = Keyframe(time=kt.number("t"), translation=kt.vec3("translate", [0.0, 0.0, 0.0]),
                     rotation_deg=kt.vec3("rotate_deg", [0.0, 0.0, 0.0]),
                     scale=kt.number("scale", 1.0, lo=0.0, lo_open=True))
        if keys and k.time < keys[-1].time:
            raise kt.error(kt.path("t"), f"{k.time} is before the previous key's {keys[-1].time}; sort keys by t")
        keys.append(k)
    if not keys:
        raise SceneError(f"{dt.file}: '{dt.path('keys')}' needs at least one [[{dt.where.split('[')[0]}.keys]] entry")
    return Animation(keys, loop=dt.boolean("loop", True))


def _geometry(file: Path, assets: Path | None, mesh_tables: list[_Table], dyn_tables: list[_Table],
              animations: list[Animation], strict: bool) -> tuple[list[Material], list[MeshPart], list[DynamicObject]]:
    materials: list[Material] = []
    parts: list[MeshPart] = []
    for mt in mesh_tables:
        parts.extend(_load_mesh(mt, file, assets, materials, strict=strict))
    dynamic: list[DynamicObject] = []
    for dt, anim in zip(dyn_tables, animations, strict=True):
        name = dt.string("name", Path(dt.string("path")).stem)
        obj_parts = _load_mesh(dt, file, assets, materials, name, strict=strict)
        dynamic.append(DynamicObject(name=name, parts=obj_parts, animation=anim))
    if not parts and not dynamic:
        raise SceneError(f"{file}: the scene has no geometry; add at least one [[meshes]] or [[dynamic_objects]]")
    return materials, parts, dynamic


def load_scene_file(path: Path, assets: Path | None = None, strict: bool = False) -> Scene:
    """Load a TOML scene file (schema in the module docstring); ``assets`` is the asset root or None.
    ``strict``: a missing texture is an error (default: a warning, the material keeps its colour)."""
    file = Path(path)
    top = _Table(file, _read_toml(file), "", _TOP)
    # Validate every table before loading meshes, so a typo is reported in milliseconds, not after Sponza.
    camera, sun, sky, lights = _camera(top), _sun(top), _sky(top), _point_lights(top)
    mesh_tables = top.tables("meshes", _MESH)
    dyn_tables = top.tables("dynamic_objects", _DYNAMIC)
    for t in (*mesh_tables, *dyn_tables):  # check nested tables and paths up front too
        t.table("material", _MATERIAL)
        resolve_path(t.string("path"), file, assets, t.path("path"))
    animations = [_animation(dt) for dt in dyn_tables]
    camera_path = None
    if top.has("camera_path"):
        camera_path = load_camera_path(resolve_path(top.string("camera_path"), file, assets, "camera_path"))
    ambient = top.vec3("ambient", [0.0, 0.0, 0.0])
    proxy = top.boolean("emission_is_light_proxy", False)
    name = top.string("name", file.stem)
    materials, parts, dynamic = _geometry(file, assets, mesh_tables, dyn_tables, animations, strict)
    return Scene(name=name, materials=materials, parts=parts, camera=camera, sun=sun, point_lights=lights,
                 dynamic_objects=dynamic, camera_path=camera_path, ambient=ambient, sky=sky,
                 emission_is_light_proxy=proxy, source=file)
