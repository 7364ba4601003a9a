"""Where shaders, built-in scene files and external assets live."""

from __future__ import annotations

import os
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent
_REPO = _PACKAGE.parent


def _shipped(name: str) -> Path:
    """A top-level folder of the checkout (development) or its copy inside the installed package."""
    for candidate in (_REPO / name, _PACKAGE / name):
        if candidate.is_dir():
            return candidate
    return _REPO / name


def shader_dir() -> Path:
    return _shipped("shaders")


def scene_dir() -> Path:
    return _shipped("scenes")


def asset_root(override: str | os.PathLike[str] | None = None) -> Path | None:
    """External asset root: --assets, else $VBCT_ASSETS, else ../shared/scenes beside the checkout.

    Returns None when none of them exists (built-in scenes still work; asset scenes report it).
    """
    for candidate in (override, os.environ.get("VBCT_ASSETS"), _REPO.parent / "shared" / "scenes",
                      Path.cwd().parent / "shared" / "scenes"):
        if candidate and Path(candidate).is_dir():
            return Path(candidate).resolve()
    return None
