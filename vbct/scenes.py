"""Scene lookup for the command line: a built-in name, a shipped scene file, or a path.

Order: built-in scenes (vbct.scene.builtin), then ``scenes/<name>.toml`` shipped with vbct, then a path to a
``.toml`` scene file or a mesh file (.obj / .gltf / .glb / .ply). A bare mesh gets a camera framing its
bounds and a default sun, so ``vbct render --scene model.glb`` works without writing a scene file.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from vbct.errors import SceneError
from vbct.paths import asset_root, scene_dir
from vbct.scene.builtin import BUILTIN_SCENES, cornell
from vbct.scene.model import Camera, Scene, SunLight

MESH_FILE_SUFFIXES = (".obj", ".gltf", ".glb", ".ply")
# A bare mesh file: seen from the front-right and a little above, lit by a sun from the same side.
DEFAULT_VIEW_DIR = (0.45, 0.35, 1.0)
DEFAULT_SUN_DIR = (0.35, 1.0, 0.45)
DEFAULT_FOV = 45.0


def shipped_scene_names() -> list[str]:
    d = scene_dir()
    return sorted(p.stem for p in d.glob("*.toml")) if d.is_dir() else []


def scene_names() -> list[str]:
    """Every name ``load_scene`` accepts without a path: built-in scenes, then shipped scene files."""
    return [*BUILTIN_SCENES, *(n for n in shipped_scene_names() if n not in BUILTIN_SCENES)]


def _assets(assets: str | None) -> Path | None:
    if assets is not None and not Path(assets).expanduser().is_dir():
        raise SceneError(f"--assets {assets}: not a directory; pass the folder holding sponza/, cornell/, objects/")
    return asset_root(Path(assets).expanduser() if assets is not None else None)


def frame_bounds_camera(lo: np.ndarray, hi: np.ndarray, fov_y_deg: float = DEFAULT_FOV,
                        aspect: float = 16 / 9) -> Camera:
    """A camera that sees the whole bounding sphere of [lo, hi] from DEFAULT_VIEW_DIR."""
    centre = (lo + hi) / 2.0
    radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-6)
    half = math.radians(fov_y_deg) / 2.0
    half = min(half, math.atan(math.tan(half) * aspect))  # the narrower of the two fields of view
    distance = radius / math.sin(half) * 1.05
    d = np.asarray(DEFAULT_VIEW_DIR, np.float64)
    eye = centre + d / np.linalg.norm(d) * distance
    return Camera(eye=tuple(float(v) for v in eye), target=tuple(float(v) for v in centre), up=(0.0, 1.0, 0.0),
                  fov_y_deg=fov_y_deg, near=max(distance - radius, distance * 1e-3) * 0.5,
                  far=(distance + radius) * 1.5)


def load_mesh_scene(path: Path, strict: bool = False) -> Scene:
    from vbct.scene.loading import load_mesh_file

    parts, materials = load_mesh_file(path, strict=strict)
    lo = np.min([p.bounds()[0] for p in parts], axis=0).astype(np.float64)
    hi = np.max([p.bounds()[1] for p in parts], axis=0).astype(np.float64)
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        raise SceneError(f"{path}: vertex positions are not finite; the mesh is corrupt")
    sun = np.asarray(DEFAULT_SUN_DIR) / np.linalg.norm(DEFAULT_SUN_DIR)
    return Scene(name=path.stem, materials=materials, parts=parts, camera=frame_bounds_camera(lo, hi),
                 sun=SunLight(tuple(float(v) for v in sun), color=(1.0, 0.97, 0.92), intensity=3.0),
                 ambient=(0.08, 0.09, 0.1), source=path)


def load_scene(name_or_path: str, assets: str | None = None, strict: bool = False,
               cornell_light: str | None = None) -> Scene:
    """A built-in name, a shipped scene name, or a path to a .toml scene file or a mesh file.
    ``strict``: a missing texture is an error (default: one warning, the material keeps its colour).
    ``cornell_light`` (``--cornell-light``): the built-in Cornell box's light, 'area' or 'point' (its default
    when None); refused for any other scene."""
    from vbct.scene.scenefile import load_scene_file

    if cornell_light is not None:
        if name_or_path != "cornell":
            raise SceneError(f"--cornell-light {cornell_light}: only the built-in scene cornell has that light; "
                             f"drop it for --scene {name_or_path}")
        return cornell(cornell_light)
    if name_or_path in BUILTIN_SCENES:
        return BUILTIN_SCENES[name_or_path]()
    shipped = scene_dir() / f"{name_or_path}.toml"
    if "/" not in name_or_path and shipped.is_file():
        return load_scene_file(shipped, _assets(assets), strict=strict)
    path = Path(name_or_path).expanduser()
    suffix = path.suffix.lower()
    if suffix == ".toml":
        if not path.is_file():
            raise SceneError(f"{path}: scene file not found; check the path")
        return load_scene_file(path, _assets(assets), strict=strict)
    if suffix in MESH_FILE_SUFFIXES:
        if not path.is_file():
            raise SceneError(f"{path}: mesh file not found; check the path")
        return load_mesh_scene(path, strict=strict)
    if path.exists():
        raise SceneError(f"{path}: not a scene file or mesh; use a .toml scene file or one of "
                         f"{', '.join(MESH_FILE_SUFFIXES)}")
    raise SceneError(f"unknown scene '{name_or_path}': use a built-in scene ({', '.join(BUILTIN_SCENES)}), "
                     f"a shipped scene ({', '.join(shipped_scene_names()) or 'none'}), or a path to a .toml "
                     f"scene file or a mesh ({', '.join(MESH_FILE_SUFFIXES)})")
