"""Voxel structures. Adding one is a class here plus one GLSL sampling file: nothing else changes."""

from __future__ import annotations

import importlib

from vbct.errors import VbctError

# name -> "module:Class"; imported on demand so a structure's import cost is paid only when it is used.
STRUCTURES: dict[str, str] = {
    "dense": "vbct.structures.dense:DenseStructure",
    "clipmap": "vbct.structures.clipmap:ClipmapStructure",
    "svo": "vbct.structures.svo:SvoStructure",
}


def structure_class(name: str) -> type:
    if name not in STRUCTURES:
        raise VbctError(f"unknown structure '{name}' (choose from: none, {', '.join(STRUCTURES)})")
    module, cls = STRUCTURES[name].split(":")
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name == module:
            raise VbctError(f"structure '{name}' is not built yet in this version of vbct") from None
        raise
    return getattr(mod, cls)


def available_structures() -> list[str]:
    out = []
    for name in STRUCTURES:
        try:
            structure_class(name)
            out.append(name)
        except VbctError:
            pass
    return out
