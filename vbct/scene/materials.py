"""Material modes (``--materials``): which parts of the scene's materials the rasterizer and the reference render.

``full`` is the scene as loaded. ``diffuse`` keeps what decides where a surface is and what colour it has — base
colour and its texture, cut-out masks (alpha texture or base-colour alpha), emission, two-sidedness — and drops
what only the specular lobe and the shading normal use: the specular weight and map, and the normal map. The
rasterizer (G-buffer, voxels) and the Mitsuba reference (vbct.reference_scene) are both built from the scene
this returns, so the two render the same materials by construction; the reference cache key hashes every
material field and texture, so a diffuse reference never collides with a full one.
"""

from __future__ import annotations

import dataclasses

from vbct.scene.model import Material, Scene

MATERIAL_MODES = ("full", "diffuse")


def diffuse_material(m: Material) -> Material:
    """``m`` as a pure Lambertian with the same albedo (texture included) and the same cut-out."""
    return dataclasses.replace(m, specular=0.0, specular_texture=None, normal_texture=None)


def with_materials(scene: Scene, mode: str) -> Scene:
    """The scene whose materials follow ``mode``; ``full`` returns ``scene`` itself (not a copy), so the default
    path is the loaded scene object, untouched."""
    if mode == "full":
        return scene
    if mode != "diffuse":
        raise ValueError(f"materials mode {mode!r}: choose from {', '.join(MATERIAL_MODES)}")
    return dataclasses.replace(scene, materials=[diffuse_material(m) for m in scene.materials])
