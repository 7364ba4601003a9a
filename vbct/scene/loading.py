"""Mesh and material loading (OBJ + MTL, glTF/glb, PLY) into the scene model.

Geometry comes from trimesh (``force='scene'``); one MeshPart per (geometry node, material). trimesh keeps
only ``map_Kd`` of an MTL as an image (the rest lands in ``material.kwargs`` as raw strings), so the MTL
files named by ``mtllib`` are parsed here and mapped like this:

    albedo (base_color)   = Kd                          (multiplied by map_Kd in the shaders)
    base_color_texture    = map_Kd                      (RGBA PNG: its alpha is the cut-out mask)
    alpha_texture         = map_d                       (greyscale cut-out mask, alpha_cutoff 0.5)
    normal_texture        = norm, else map_bump / bump  (always read as tangent-space *normal* maps)
    normal_green_down     = the normal map's file stem ends in "_ddn" (case-insensitive): Crytek's
                            DirectX-style maps (green = -Y). Every other normal map is OpenGL-style.
    specular              = mean(Ks) * SPECULAR_SCALE   (Ks = 1 gives a dielectric-like 0.04 lobe)
    specular_texture      = map_Ks                      (greyscale multiplier of specular)
    roughness             = sqrt(a), a = sqrt(2 / (Ns + 2)) (Beckmann-equivalent GGX alpha of the Phong
                            exponent; perceptual roughness = sqrt(alpha)), clamped to [ROUGHNESS_MIN, 1];
                            the model default (0.5) when Ns is absent
    emission              = Ke
Parsed but not represented in the model: Ka, Ni, illum, map_Ns (no roughness texture), d / Tr (no blending;
use map_d for cut-outs). Texture options (-bm, -s, -o, ...) are skipped; only the file name is used.

glTF materials (trimesh PBRMaterial): base_color = baseColorFactor * (1 - metallic), specular =
SPECULAR_SCALE * (1 - metallic) + metallic * mean(baseColorFactor), roughness = roughnessFactor, normal
map OpenGL-style, emission = emissiveFactor; the base-colour alpha is kept only for alphaMode MASK/BLEND
(BLEND is treated as a cut-out). metallicRoughness / occlusion textures are ignored.

Files without materials (PLY, bare OBJ) get one default material named after the file.

UVs are kept as stored: OBJ's v = 0 is the bottom row, which is the model's convention (trimesh already
flips glTF's top-left origin to it).

Normals: normals from the file are kept; zero or NaN ones are replaced by the area-weighted normal of the
faces using that vertex (+Y if those are all degenerate). When the file has no normals, smooth vertex
normals are computed and every triangle corner whose smooth normal is more than CREASE_ANGLE_DEG away from
its face normal uses the face normal instead (boxes and walls stay flat, bunnies stay smooth). Output normals
are always unit length and finite. Degenerate (zero-area) triangles are kept so that triangle counts match
the published figures (Sponza: 262,267); rasterizers drop them and they carry no area.
"""

from __future__ import annotations

import logging
import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vbct.errors import SceneError
from vbct.scene.model import Material, MeshPart, Texture

log = logging.getLogger(__name__)

SPECULAR_SCALE = 0.04  # Ks = 1 -> specular weight 0.04, the F0 of a common dielectric (glTF's default)
ROUGHNESS_MIN = 0.05  # below this GGX becomes a near-delta lobe that neither rasterizer nor voxel cones resolve
CREASE_ANGLE_DEG = 30.0  # for files without normals: sharper edges than this are shaded flat
MESH_SUFFIXES = (".obj", ".gltf", ".glb", ".ply")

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
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise SceneError(f"{path}: cannot read material library ({e})") from e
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
    if n == 3 and len(vals) == 1:  # "Kd 0.5" means grey
        vals = vals * 3
    return tuple(vals[:n])


def _texture(m: MtlMaterial, keys: tuple[str, ...]) -> Texture | None:
    for key in keys:
        raw = m.values.get(key)
        if raw is None:
            continue
        name = _map_file(raw)
        if not name:
            raise SceneError(f"{m.source}: material {m.name!r}: '{key}' names no file")
        p = (m.source.parent / name)
        if not p.is_file():
            raise SceneError(f"{m.source}: material {m.name!r}: texture {name!r} ({key}) not found at {p}; "
                             "restore the file or fix the path in the .mtl")
        return Texture(path=p)
    return None


def roughness_from_ns(ns: float) -> float:
    """Perceptual roughness of a Phong exponent: alpha = sqrt(2 / (Ns + 2)), roughness = sqrt(alpha)."""
    a = math.sqrt(2.0 / (max(ns, 0.0) + 2.0))
    return float(min(max(math.sqrt(a), ROUGHNESS_MIN), 1.0))


def material_from_mtl(m: MtlMaterial) -> Material:
    """Map one MTL material to the model (see the module docstring for the rules)."""
    kd = _floats(m, "kd", 3) or (0.8, 0.8, 0.8)
    ks = _floats(m, "ks", 3) or (0.0, 0.0, 0.0)
    ke = _floats(m, "ke", 3) or (0.0, 0.0, 0.0)
    ns = _floats(m, "ns", 1)
    normal = _texture(m, ("norm", "map_bump", "bump"))
    return Material(
        name=m.name,
        base_color=(float(kd[0]), float(kd[1]), float(kd[2])),
        base_color_texture=_texture(m, ("map_kd",)),
        alpha_texture=_texture(m, ("map_d",)),
        normal_texture=normal,
        normal_green_down=normal is not None and normal.path is not None
        and normal.path.stem.lower().endswith("_ddn"),
        roughness=roughness_from_ns(ns[0]) if ns is not None else Material("").roughness,
        specular=float(min(max(float(np.mean(ks)) * SPECULAR_SCALE, 0.0), 1.0)),
        specular_texture=_texture(m, ("map_ks",)),
        emission=(float(ke[0]), float(ke[1]), float(ke[2])),
    )


def _mtllibs(obj_path: Path) -> list[Path]:
    """Material libraries named by an OBJ (scanned with a regex: a full parse would double the load time)."""
    data = obj_path.read_bytes()
    libs: list[Path] = []
    for raw in re.findall(rb"^[ \t]*mtllib[ \t]+([^\r\n]+)", data, flags=re.M):
        name = raw.decode("utf-8", errors="replace").strip().replace("\\", "/")
        whole = obj_path.parent / name
        # One file name with spaces, or several names separated by spaces.
        candidates = [whole] if whole.is_file() or " " not in name else [obj_path.parent / n for n in name.split()]
        for c in candidates:
            if not c.is_file():
                raise SceneError(f"{obj_path}: material library {c.name!r} (mtllib) not found at {c}; "
                                 "restore the .mtl beside the .obj or remove the mtllib line")
            libs.append(c)
    return libs


def _names_only_resolver(obj_path: Path, mtl: dict[str, MtlMaterial]):
    """A trimesh resolver that answers every .mtl request with just the ``newmtl`` names parsed here.

    trimesh reads only the first mtllib, gives up on (and renames) all materials when a map line carries
    options, and decodes every map_Kd image at load; with names only it still groups faces by ``usemtl``,
    the names match ours, and textures stay lazy (Texture.load).
    """
    from trimesh.resolvers import FilePathResolver

    names = "".join(f"newmtl {name}\n" for name in mtl).encode("utf-8")

    class _Resolver(FilePathResolver):
        def get(self, name: str) -> bytes:
            if name.strip().lower().endswith(".mtl"):
                return names
            raise FileNotFoundError(name)  # images: loaded by us, lazily

    return _Resolver(str(obj_path))


def _pbr_material(mat, name: str) -> Material:
    from vbct.scene.images import pil_to_array

    def factor(value, n: int, default: float) -> np.ndarray:
        if value is None:
            return np.full(n, default)
        v = np.asarray(value, dtype=np.float64).reshape(-1)
        if np.asarray(value).dtype == np.uint8:  # trimesh stores colour factors as uint8
            v = v / 255.0
        return v[:n] if v.size >= n else np.full(n, float(v[0]) if v.size else default)

    def tex(image, keep_alpha: bool = True) -> Texture | None:
        if image is None:
            return None
        px = pil_to_array(image, f"{name} (embedded image)")
        if not keep_alpha and px.shape[2] == 4:
            px = np.ascontiguousarray(px[:, :, :3])
        return Texture(pixels=px)

    base = factor(mat.baseColorFactor, 4, 1.0)
    metallic = float(mat.metallicFactor) if mat.metallicFactor is not None else 1.0
    roughness = float(mat.roughnessFactor) if mat.roughnessFactor is not None else 1.0
    if mat.metallicFactor is None and mat.metallicRoughnessTexture is None:
        metallic = 0.0  # trimesh leaves it None for plain exports; treat as dielectric
    mode = (mat.alphaMode or "OPAQUE").upper()
    emissive = factor(mat.emissiveFactor, 3, 0.0)
    return Material(
        name=name,
        base_color=tuple(float(c) * (1.0 - metallic) for c in base[:3]),  # type: ignore[arg-type]
        base_color_texture=tex(mat.baseColorTexture, keep_alpha=mode in ("MASK", "BLEND")),
        alpha_cutoff=float(mat.alphaCutoff) if mat.alphaCutoff is not None else 0.5,
        normal_texture=tex(mat.normalTexture, keep_alpha=False),
        roughness=float(min(max(roughness, ROUGHNESS_MIN), 1.0)),
        specular=float(min(SPECULAR_SCALE * (1.0 - metallic) + metallic * float(np.mean(base[:3])), 1.0)),
        emission=(float(emissive[0]), float(emissive[1]), float(emissive[2])),
        two_sided=True,  # the renderers shade both sides of every surface; glTF doubleSided is advisory
    )


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normalised rows and a mask of rows that were zero / not finite."""
    n = np.linalg.norm(v, axis=1)
    bad = ~np.isfinite(n) | (n < 1e-12) | ~np.isfinite(v).all(axis=1)
    out = np.zeros_like(v)
    ok = ~bad
    out[ok] = v[ok] / n[ok, None]
    return out, bad


def _area_weighted_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Sum of (un-normalised, i.e. area-weighted) face normals at each vertex; may contain zero rows."""
    tri = positions[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    cross[~np.isfinite(cross).all(axis=1)] = 0.0
    acc = np.zeros_like(positions)
    for k in range(3):
        np.add.at(acc, faces[:, k], cross)
    return acc


def _repair_normals(positions: np.ndarray, faces: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Replace zero/NaN normals by the area-weighted normal of the faces around the vertex (+Y if none)."""
    out, bad = _unit(normals)
    if bad.any():
        touching = bad[faces].any(axis=1)  # only faces around broken vertices: cheap on big meshes
        acc, _ = _unit(_area_weighted_normals(positions, faces[touching]))
        fixed, still = _unit(acc[bad])
        fixed[still] = (0.0, 1.0, 0.0)  # all adjacent faces degenerate: any unit vector is as good
        out[bad] = fixed
    return out


def _auto_smooth(positions: np.ndarray, faces: np.ndarray, uvs: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Normals for a mesh without any: at each triangle corner, the area-weighted mean of the normals of the
    faces around that vertex that lie within CREASE_ANGLE_DEG of this corner's face (so a cube stays flat
    and a bunny smooth). Vertices are split where their corners end up with different normals."""
    tri = positions[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    cross[~np.isfinite(cross).all(axis=1)] = 0.0
    fn, _ = _unit(cross)
    T = len(faces)
    corner_v = faces.reshape(-1)
    corner_f = np.repeat(np.arange(T), 3)
    order = np.argsort(corner_v, kind="stable")
    _, start, count = np.unique(corner_v[order], return_index=True, return_counts=True)
    # All (corner, corner) pairs that share a vertex: sum(count^2) pairs, small for real meshes.
    pairs = count.astype(np.int64) ** 2
    group = np.repeat(np.arange(len(count)), pairs)
    k = np.arange(int(pairs.sum())) - np.repeat(np.cumsum(pairs) - pairs, pairs)
    ci = order[start[group] + k // count[group]]
    cj = order[start[group] + k % count[group]]
    fi, fj = corner_f[ci], corner_f[cj]
    keep = np.einsum("pc,pc->p", fn[fi], fn[fj]) >= math.cos(math.radians(CREASE_ANGLE_DEG))
    acc = np.zeros((3 * T, 3))
    np.add.at(acc, ci[keep], cross[fj[keep]])
    normals, bad = _unit(acc)
    if bad.any():  # corners of degenerate faces: the plain vertex normal, else +Y
        fallback = _repair_normals(positions, faces, _area_weighted_normals(positions, faces))
        normals[bad] = fallback[corner_v[bad]]
    # Weld corners that share a vertex and (to 1e-5) a normal back into one vertex.
    key = np.column_stack([corner_v, np.round(normals * 1e5).astype(np.int64)])
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    new_faces = inverse.reshape(-1, 3).astype(np.int64)
    return positions[corner_v[first]], normals[first], uvs[corner_v[first]], new_faces


def _part_arrays(geom, transform: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """positions, normals, uvs, faces of one trimesh geometry placed by ``transform`` (consistent lengths)."""
    had_normals = "vertex_normals" in geom._cache  # trimesh caches file normals at load; computed ones come later
    positions = np.asarray(geom.vertices, dtype=np.float64)
    faces = np.asarray(geom.faces, dtype=np.int64)
    uv = getattr(geom.visual, "uv", None)
    uvs = np.asarray(uv, dtype=np.float64)[:, :2] if uv is not None and len(uv) == len(positions) else \
        np.zeros((len(positions), 2))
    uvs = np.where(np.isfinite(uvs), uvs, 0.0)

    if had_normals:
        normals = np.asarray(geom.vertex_normals, dtype=np.float64)
        if normals.shape != positions.shape:
            had_normals = False
    if had_normals:
        normals = _repair_normals(positions, faces, normals)
    else:
        positions, normals, uvs, faces = _auto_smooth(positions, faces, uvs)

    if not np.allclose(transform, np.eye(4)):
        linear = transform[:3, :3]
        positions = positions @ linear.T + transform[:3, 3]
        normals = normals @ np.linalg.inv(linear)  # == (inv(L).T @ n.T).T: normals take the inverse transpose
        normals = _repair_normals(positions, faces, normals)
        if np.linalg.det(linear) < 0:  # mirroring flips the winding
            faces = faces[:, ::-1]
    return positions, normals, uvs, faces


def load_mesh_file(path: Path, material_offset: int = 0, quiet: bool = False) -> tuple[list[MeshPart], list[Material]]:
    """Load a mesh file into parts (world = file space) and the materials they use.

    ``MeshPart.material`` indices start at ``material_offset`` (the caller appends the materials to a
    scene-wide list). Progress: a bar (vbct.progress) and one log line, unless ``quiet``.
    """
    path = Path(path)
    if not path.is_file():
        raise SceneError(f"{path}: mesh file not found; check the path (or the asset root: --assets / VBCT_ASSETS)")
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise SceneError(f"{path}: unsupported mesh format {suffix!r}; use one of {', '.join(MESH_SUFFIXES)}")
    from contextlib import nullcontext

    from vbct.progress import task

    t0 = time.perf_counter()
    with nullcontext() if quiet else task(f"load {path.name}"):
        parts, materials = _load(path, suffix, material_offset)
    if not quiet:
        tris = sum(p.triangle_count for p in parts)
        plural = "s" if len(materials) != 1 else ""
        log.info("loaded %s: %s triangles, %d material%s (%.1f s)", path.name, f"{tris:,}", len(materials), plural,
                 time.perf_counter() - t0)
    return parts, materials


def _load(path: Path, suffix: str, material_offset: int) -> tuple[list[MeshPart], list[Material]]:
    import trimesh

    mtl: dict[str, MtlMaterial] = {}
    if suffix == ".obj":
        for lib in _mtllibs(path):
            mtl.update(parse_mtl(lib))
    try:
        if suffix == ".obj":
            scene = trimesh.load(str(path), force="scene", resolver=_names_only_resolver(path, mtl))
        else:
            scene = trimesh.load(str(path), force="scene")
    except Exception as e:  # trimesh raises many types (ValueError, KeyError, JSONDecodeError, struct.error ...)
        raise SceneError(f"{path}: cannot parse mesh file ({type(e).__name__}: {e}); the file is corrupt or not "
                         f"a valid {suffix[1:].upper()} file, re-export it") from e

    parts: list[MeshPart] = []
    materials: list[Material] = []
    by_key: dict[object, int] = {}

    def material_index(geom) -> int:
        tm = getattr(geom.visual, "material", None)
        if tm is None:
            key: object = ("default",)
        elif suffix == ".obj":
            key = ("mtl", tm.name)
        else:
            key = ("obj", id(tm))
        if key not in by_key:
            if tm is None:
                mat = Material(name=path.stem)
            elif suffix == ".obj":
                if tm.name in mtl:
                    mat = material_from_mtl(mtl[tm.name])
                else:  # usemtl names a material no library defines
                    log.warning("%s: material %r is not defined in any mtllib; using a grey default", path,
                                tm.name)
                    mat = Material(name=str(tm.name))
            elif isinstance(tm, trimesh.visual.material.PBRMaterial):
                mat = _pbr_material(tm, tm.name or f"{path.stem}_{len(materials)}")
            else:
                mat = _pbr_material(tm.to_pbr(), tm.name or f"{path.stem}_{len(materials)}")
            by_key[key] = len(materials)
            materials.append(mat)
        return material_offset + by_key[key]

    for node in scene.graph.nodes_geometry:
        transform, geom_name = scene.graph[node]
        geom = scene.geometry[geom_name]
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue  # point clouds, lines
        positions, normals, uvs, faces = _part_arrays(geom, np.asarray(transform, dtype=np.float64))
        parts.append(MeshPart(
            positions=np.ascontiguousarray(positions, dtype=np.float32),
            normals=np.ascontiguousarray(normals, dtype=np.float32),
            uvs=np.ascontiguousarray(uvs, dtype=np.float32),
            indices=np.ascontiguousarray(faces, dtype=np.uint32),
            material=material_index(geom),
            name=f"{path.stem}:{node}",
        ))
    if not parts:
        raise SceneError(f"{path}: no triangles found; the file is empty, corrupt or holds only points/lines — "
                         f"check that it is a valid {suffix[1:].upper()} mesh with faces")
    return parts, materials
