"""Voxel structures. Each is a plug-in registered here (vbct/structures/registry.py): a class, one GLSL sampling
file and a typed settings dataclass. A new structure is its module, its GLSL file and one ``register`` call."""

from __future__ import annotations

from vbct.structures.registry import (
    StructureSpec,
    Variant,
    available,
    choices,
    names,
    register,
    report_variants,
    spec,
)
from vbct.structures.settings import ClipmapSettings, DenseSettings, SvoSettings

register(StructureSpec("dense", "vbct.structures.dense:DenseStructure", DenseSettings, "structures/dense.glsl",
                       "one N^3 RGBA16F 3D texture over the scene bounds with a mip chain", "tab:blue",
                       (Variant("dense-aniso", "dense", {"voxel_model": "crassin"}, "tab:cyan"),)))
register(StructureSpec("clipmap", "vbct.structures.clipmap:ClipmapStructure", ClipmapSettings,
                       "structures/clipmap.glsl", "L nested N^3 levels centred on the camera, toroidally updated",
                       "tab:orange"))
register(StructureSpec("svo", "vbct.structures.svo:SvoStructure", SvoSettings, "structures/svo.glsl",
                       "sparse voxel octree (8-node chunks; 3x3x3 bricks, 2x2x2 per face when directional) "
                       "with leaves at N^3", "tab:green"))


def structure_class(name: str) -> type:
    return spec(name).load()


def available_structures() -> list[str]:
    return available()


__all__ = ["StructureSpec", "Variant", "available", "available_structures", "choices", "names", "register",
           "report_variants", "spec", "structure_class"]
