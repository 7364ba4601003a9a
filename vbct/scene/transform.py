"""Move and resize a whole scene: the same picture at another place and scale (precision tests, scene files).

``transform_scene(scene, scale=s, translate=t)`` maps every world point p to s * p + t: static meshes (their
float64 origins move, float32 vertices are only scaled), dynamic objects (keyframes), lights, camera and its
path. Point/spot intensities are multiplied by s^2, so irradiance I / r^2 (and so the image) is unchanged;
sun irradiance, emitted radiance, materials and the ambient sky stay as they are.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from vbct.scene.model import (
    Animation,
    Camera,
    CameraPath,
    DynamicObject,
    Keyframe,
    MeshPart,
    PointLight,
    Scene,
    Vec3,
)


def _point(p: object, scale: float, translate: np.ndarray) -> Vec3:
    q = np.asarray(p, np.float64) * scale + translate
    return (float(q[0]), float(q[1]), float(q[2]))


def _part(part: MeshPart, scale: float, translate: np.ndarray) -> MeshPart:
    positions = np.ascontiguousarray(np.asarray(part.positions, np.float64) * scale, dtype=np.float32)
    origin = np.asarray(part.origin, np.float64) * scale + translate
    return replace(part, positions=positions, origin=origin)


def _light(light: PointLight, scale: float, translate: np.ndarray) -> PointLight:
    quad = None if light.area_quad is None else tuple(_point(c, scale, translate) for c in light.area_quad)
    return replace(light, position=_point(light.position, scale, translate), intensity=light.intensity * scale ** 2,
                   area_quad=quad)  # type: ignore[arg-type]


def _object(obj: DynamicObject, scale: float, translate: np.ndarray) -> DynamicObject:
    # world = T(k) R(k) S(k) p  ->  s * world + t = T(s k + t) R(k) S(s S(k)) p: object space is untouched.
    keys = [Keyframe(k.time, _point(k.translation, scale, translate), k.rotation_deg, k.scale * scale)
            for k in obj.animation.keyframes]
    return DynamicObject(obj.name, obj.parts, Animation(keys, obj.animation.loop))


def _camera(cam: Camera, scale: float, translate: np.ndarray) -> Camera:
    return replace(cam, eye=_point(cam.eye, scale, translate), target=_point(cam.target, scale, translate),
                   near=cam.near * scale, far=cam.far * scale)


def transform_scene(scene: Scene, scale: float = 1.0, translate: Vec3 | np.ndarray = (0.0, 0.0, 0.0)) -> Scene:
    """A copy of ``scene`` with every world point p moved to scale * p + translate (scale > 0)."""
    if not scale > 0.0:
        raise ValueError(f"scale {scale}: a scene can only be resized by a positive factor")
    t = np.asarray(translate, np.float64)
    path = scene.camera_path
    if path is not None:
        path = CameraPath([replace(k, eye=_point(k.eye, scale, t), target=_point(k.target, scale, t))
                           for k in path.keys], path.loop)
    return replace(scene, parts=[_part(p, scale, t) for p in scene.parts], camera=_camera(scene.camera, scale, t),
                   point_lights=[_light(lt, scale, t) for lt in scene.point_lights],
                   dynamic_objects=[_object(o, scale, t) for o in scene.dynamic_objects], camera_path=path)
