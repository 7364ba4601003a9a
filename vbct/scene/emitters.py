"""The one rule deciding whether an emissive surface is a direct light or a voxel emitter (issue 13), never both.

An emissive material is a **direct light** when a scene light stands for it:
- a point light's ``area_quad`` is one of the material's static parts (their bounds agree to 1e-3 of the scene
  diagonal: the test the reference uses, vbct/reference_scene.py ``_match_area_lights``) -- the Cornell ceiling
  quad, whether its light is the 'area' light or the 'cosine' point proxy; or
- the scene sets ``emission_is_light_proxy`` (every emissive material stands for the point lights: scene files
  whose point lights carry no quad).
Its surfaces are drawn with their emission (the G-buffer, so the camera sees the light) but never injected:
their light enters the voxels through the light's own injection (shaders/common/inject.glsl).

Every other emissive material is a **voxel emitter**: injected as voxel radiance (FLAG_INJECT_EMISSION,
vbct/gpu_scene.py), reaching other surfaces only through the cones; no light stands for it.

A material that is a direct light by its quad must not also have emissive parts no light stands for (they
would be neither light nor emitter here, and emit in the reference): ``check_emitters`` refuses that scene.
"""

from __future__ import annotations

import numpy as np

from vbct.errors import SceneError
from vbct.scene.model import Scene


def quad_matches(part_bounds: tuple[np.ndarray, np.ndarray], quad: object, tol: float) -> bool:
    q = np.asarray(quad, np.float64)
    lo, hi = part_bounds
    return bool(np.all(np.abs(lo - q.min(axis=0)) <= tol) and np.all(np.abs(hi - q.max(axis=0)) <= tol))


def _light_parts(scene: Scene) -> set[int]:
    """Indices of the static parts some point light's ``area_quad`` is."""
    lo, hi = scene.bounds()
    tol = 1e-3 * max(float(np.linalg.norm(hi - lo)), 1e-9)
    quads = [pl.area_quad for pl in scene.point_lights if pl.area_quad is not None]
    bounds = [p.bounds() for p in scene.parts]
    return {i for i, b in enumerate(bounds) if any(quad_matches(b, q, tol) for q in quads)}


def light_materials(scene: Scene) -> set[int]:
    """The emissive materials that are direct lights (see the module's rule)."""
    emissive = {i for i, m in enumerate(scene.materials) if max(m.emission) > 0}
    if scene.emission_is_light_proxy:
        return emissive
    return emissive & {scene.parts[i].material for i in _light_parts(scene)}


def voxel_emitters(scene: Scene) -> set[int]:
    """The emissive materials injected as voxel radiance: every emissive material that is not a direct light."""
    emissive = {i for i, m in enumerate(scene.materials) if max(m.emission) > 0}
    return emissive - light_materials(scene)


def check_emitters(scene: Scene) -> None:
    """Refuse a direct-light material (by its quad) that also covers emissive parts no light stands for."""
    if scene.emission_is_light_proxy:
        return
    lights, matched = light_materials(scene), _light_parts(scene)
    parts = [(p.name or f"part {i}", p.material) for i, p in enumerate(scene.parts) if i not in matched]
    parts += [(f"{d.name}/{p.name}", p.material) for d in scene.dynamic_objects for p in d.parts]
    for name, material in parts:
        if material in lights:
            raise SceneError(f"scene '{scene.name}': material '{scene.materials[material].name}' is a light's area "
                             f"quad and also covers '{name}', which no light stands for; give one of them its own "
                             "material (vbct/scene/emitters.py)")
