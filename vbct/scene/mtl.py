"""Wavefront MTL material libraries: parsing and the mapping onto the scene model's Material.

The mapping rules are listed in vbct.scene.loading's docstring. A texture file that is missing is an error,
or with a lenient ``TextureLookup`` left out (the material keeps its own colour) and noted for one warning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vbct.errors import SceneError
from vbct.scene import mesh_checks
from vbct.scene.model import Material, Texture

SPECULAR_SCALE = 0.04  # Ks = 1 -> specular weight 0.04, the F0 of a common dielectric (glTF's default)
ROUGHNESS_MIN = 0.05  # below this GGX becomes a near-delta lobe that neither rasterizer nor voxel cones resolve

# MTL texture options and how many arguments each takes (-o/-s/-t take 1 to 3 numbers).
_MAP_OPTIONS = {"-blendu": 1, "-blendv": 1, "-bm": 1, "-boost": 1, "-cc": 1, "-clamp": 1, "-imfchan": 1,
                "-mm": 2, "-texres": 1, "-type": 1, "-o": 3, "-s": 3, "-t": 3}


@dataclass
class MtlMaterial:
    """One ``newmtl`` block: lower-cased keys -> the rest of the line (last occurrence wins)."""

    name: str
    source: Path
    values: dict[str, str] = field(default_factory=dict)


def parse_mtl(path: Path) -> dict[str, MtlMaterial]:
    """Parse an MTL file into materials by name."""
    try:
        data = path.read_bytes()
    except OSError as e:
        raise SceneError(f"{path}: cannot read material library ({e})") from e
    mesh_checks.check_text_file(path, data, "MTL")
    text = data.decode("utf-8", errors="replace")
    out: dict[str, MtlMaterial] = {}
    current: MtlMaterial | None = None
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        key, *rest_list = line.split(None, 1)
        key, rest = key.lower(), (rest_list[0].strip() if rest_list else "")
        if key == "newmtl":
            current = out[rest] = MtlMaterial(rest, path)
        elif current is not None:
            current.values[key] = rest
    if not out:
        raise SceneError(f"{path}: the material library defines no material (no 'newmtl' line); the file is empty "
                         "or corrupt, restore it or remove its mtllib line")
    return out


def _map_file(rest: str) -> str:
    """File name of an MTL ``map_*`` statement, skipping texture options such as ``-bm 0.5``."""
    tokens = rest.split()
    i = 0
    while i < len(tokens) and tokens[i].startswith("-") and tokens[i].lower() in _MAP_OPTIONS:
        n = _MAP_OPTIONS[tokens[i].lower()]
        i += 1
        if n == 3:  # up to three numbers
            for _ in range(3):
                if i < len(tokens) and _is_number(tokens[i]) and i < len(tokens) - 1:
                    i += 1
        else:
            i += n
    return " ".join(tokens[i:]).replace("\\", "/")


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _floats(m: MtlMaterial, key: str, n: int) -> tuple[float, ...] | None:
    raw = m.values.get(key)
    if raw is None:
        return None
    parts = raw.split()
    if parts and parts[0] in ("spectral", "xyz"):
        raise SceneError(f"{m.source}: material {m.name!r}: '{key} {raw}' (spectral/xyz colours) is not supported; "
                         "give RGB values")
    try:
        vals = [float(p) for p in parts]
    except ValueError as e:
        raise SceneError(f"{m.source}: material {m.name!r}: cannot read '{key} {raw}' as numbers") from e
    if not vals:
        raise SceneError(f"{m.source}: material {m.name!r}: '{key}' has no value")
    if not all(math.isfinite(v) for v in vals):
        raise SceneError(f"{m.source}: material {m.name!r}: '{key} {raw}' is not finite")
    if n == 3 and len(vals) == 1:  # "Kd 0.5" means grey
        vals = vals * 3
    if len(vals) < n:
        raise SceneError(f"{m.source}: material {m.name!r}: '{key} {raw}' needs {n} numbers (or one); the file "
                         "is truncated or corrupt")
    return tuple(vals[:n])


@dataclass
class TextureLookup:
    """How missing texture files are handled: ``strict`` raises, else they are collected in ``missing``."""

    strict: bool = False
    missing: list[str] = field(default_factory=list)

    def absent(self, message: str) -> None:
        if self.strict:
            raise SceneError(message + " (or drop --strict to render without it)")
        self.missing.append(message)


def _texture(m: MtlMaterial, keys: tuple[str, ...], lookup: TextureLookup) -> Texture | None:
    for key in keys:
        raw = m.values.get(key)
        if raw is None:
            continue
        name = _map_file(raw)
        if not name:
            raise SceneError(f"{m.source}: material {m.name!r}: '{key}' names no file")
        p = (m.source.parent / name)
        if not p.is_file():
            lookup.absent(f"{m.source}: material {m.name!r}: texture {name!r} ({key}) not found at {p}; "
                          "restore the file or fix the path in the .mtl")
            return None
        return Texture(path=p)
    return None


def roughness_from_ns(ns: float) -> float:
    """Perceptual roughness of a Phong exponent: alpha = sqrt(2 / (Ns + 2)), roughness = sqrt(alpha)."""
    a = math.sqrt(2.0 / (max(ns, 0.0) + 2.0))
    return float(min(max(math.sqrt(a), ROUGHNESS_MIN), 1.0))


def material_from_mtl(m: MtlMaterial, lookup: TextureLookup | None = None) -> Material:
    """Map one MTL material to the model (see the module docstring for the rules). A missing texture file
    raises unless ``lookup`` is lenient (then the map is left out and noted in ``lookup.missing``)."""
    lookup = lookup or TextureLookup(strict=True)
    kd = _floats(m, "kd", 3) or (0.8, 0.8, 0.8)
    ks = _floats(m, "ks", 3) or (0.0, 0.0, 0.0)
    ke = _floats(m, "ke", 3) or (0.0, 0.0, 0.0)
    ns = _floats(m, "ns", 1)
    normal = _texture(m, ("norm", "map_bump", "bump"), lookup)
    return Material(
        name=m.name,
        base_color=(float(kd[0]), float(kd[1]), float(kd[2])),
        base_color_texture=_texture(m, ("map_kd",), lookup),
        alpha_texture=_texture(m, ("map_d",), lookup),
        normal_texture=normal,
        normal_green_down=normal is not None and normal.path is not None
        and normal.path.stem.lower().endswith("_ddn"),
        roughness=roughness_from_ns(ns[0]) if ns is not None else Material("").roughness,
        specular=float(min(max(float(np.mean(ks)) * SPECULAR_SCALE, 0.0), 1.0)),
        specular_texture=_texture(m, ("map_ks",), lookup),
        emission=(float(ke[0]), float(ke[1]), float(ke[2])),
    )
