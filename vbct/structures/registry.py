"""The structure registry: a structure is a plug-in -- its class, its GLSL sampler, its typed settings and its
report variants, registered together. The CLI, settings validation, report and bench read it; nothing else
lists structures.

    register(StructureSpec(name="mine", target="my_package.mine:MyStructure", settings=MySettings,
                           sampler_glsl="structures/mine.glsl"))

``target`` is "module:Class" (imported on first use, so the CLI lists options without GPU code) or the class
itself. ``sampler_glsl`` is a path under shaders/ or an absolute path.
"""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vbct.errors import VbctError

NONE = "none"  # no voxel structure: direct light (+ unoccluded ambient) only


@dataclass(frozen=True)
class Variant:
    """A named setting of a structure for sweeps (``vbct report --sweep structures=...``)."""

    name: str
    structure: str
    changes: dict[str, Any] = field(default_factory=dict)
    colour: str = "tab:purple"


@dataclass(frozen=True)
class StructureSpec:
    name: str
    target: str | type
    settings: type
    sampler_glsl: str
    description: str = ""
    colour: str = "tab:purple"
    variants: tuple[Variant, ...] = ()

    def load(self) -> type:
        """The structure class; VbctError when it is listed but not part of this build."""
        if not isinstance(self.target, str):
            return self.target
        module, cls = self.target.split(":")
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name == module:
                raise VbctError(f"structure '{self.name}' is not built yet in this version of vbct") from None
            raise
        return getattr(mod, cls)

    def available(self) -> bool:
        try:
            self.load()
            return True
        except VbctError:
            return False

    def sources(self) -> list[Path]:
        """The structure's own code: the Python modules of its package part and its GLSL files."""
        from vbct.paths import shader_dir

        cls = self.load()
        module = inspect.getmodule(cls)
        files = [Path(module.__file__)] if module and module.__file__ else []
        stem = files[0].stem if files else self.name
        package = files[0].parent if files else None
        if package is not None and package.name == self.name:  # the class lives in a package of its own
            files += sorted(package.glob("*.py"))
        elif package is not None:  # stage modules beside it: <stem>_*.py or a <stem>/ package
            files += sorted(p for p in package.glob(f"{stem}_*.py"))
            files += sorted((package / stem).glob("*.py")) if (package / stem).is_dir() else []
        glsl = Path(self.sampler_glsl)
        root = shader_dir()
        files.append(glsl if glsl.is_absolute() else root / glsl)
        files += sorted(p for p in root.glob(f"{self.name}_*") if p.is_file())
        files += sorted((root / self.name).glob("*")) if (root / self.name).is_dir() else []
        return sorted(set(files), key=lambda p: str(p))


_REGISTRY: dict[str, StructureSpec] = {}


def register(spec: StructureSpec, replace: bool = False) -> StructureSpec:
    if spec.name == NONE or not spec.name.isidentifier():
        raise ValueError(f"structure name '{spec.name}' is reserved or not an identifier")
    if spec.name in _REGISTRY and not replace:
        raise ValueError(f"structure '{spec.name}' is already registered")
    _REGISTRY[spec.name] = spec
    return spec


def unregister(name: str) -> None:
    _REGISTRY.pop(name, None)


def names() -> list[str]:
    """Every registered structure (built or not), in registration order."""
    return list(_REGISTRY)


def choices() -> list[str]:
    return [NONE, *names()]


def spec(name: str) -> StructureSpec:
    if name not in _REGISTRY:
        raise VbctError(f"unknown structure '{name}' (choose from: {', '.join(choices())})")
    return _REGISTRY[name]


def available() -> list[str]:
    return [n for n, s in _REGISTRY.items() if s.available()]


def settings_classes() -> list[type]:
    return [s.settings for s in _REGISTRY.values()]


def report_variants() -> dict[str, Variant]:
    """Sweep names: every structure as itself plus its registered variants."""
    out: dict[str, Variant] = {}
    for s in _REGISTRY.values():
        out[s.name] = Variant(s.name, s.name, {}, s.colour)
        for v in s.variants:
            out[v.name] = v
    return out
