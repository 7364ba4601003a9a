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

Bad and odd files (vbct.scene.mesh_checks): truncated or malformed statements, junk and out-of-range
coordinates are SceneErrors; NaN/Inf vertices are dropped with a warning. A missing texture is a warning and
the material keeps its own colour (Kd / baseColorFactor) without that map, or with ``strict`` an error.
"""

from __future__ import annotations

import logging
import math
import re
import time
from contextlib import nullcontext
from pathlib import Path

import numpy as np

from vbct.errors import SceneError
from vbct.progress import task
from vbct.scene import mesh_checks
from vbct.scene.model import Material, MeshPart, Texture
from vbct.scene.mtl import (  # noqa: F401  (re-exported: the MTL API is part of the loader's)
    ROUGHNESS_MIN,
    SPECULAR_SCALE,
    MtlMaterial,
    TextureLookup,
    _map_file,
    material_from_mtl,
    parse_mtl,
    roughness_from_ns,
)

log = logging.getLogger(__name__)

CREASE_ANGLE_DEG = 30.0  # for files without normals: sharper edges than this are shaded flat
MESH_SUFFIXES = (".obj", ".gltf", ".glb", ".ply")

def _mtllibs(obj_path: Path, data: bytes) -> list[Path]:
    """Material libraries named by an OBJ (scanned with a regex: a full parse would double the load time)."""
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


def load_mesh_file(path: Path, material_offset: int = 0, quiet: bool = False,
                   strict: bool = False) -> tuple[list[MeshPart], list[Material]]:
    """Load a mesh file into parts (world = file space) and the materials they use.

    ``MeshPart.material`` indices start at ``material_offset`` (the caller appends the materials to a
    scene-wide list). A missing texture is one warning (the material keeps its colour) unless ``strict``.
    A load over a second is logged (INFO) unless ``quiet``.
    """
    path = Path(path)
    if not path.is_file():
        raise SceneError(f"{path}: mesh file not found; check the path (or the asset root: --assets / VBCT_ASSETS)")
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise SceneError(f"{path}: unsupported mesh format {suffix!r}; use one of {', '.join(MESH_SUFFIXES)}")
    if path.stat().st_size == 0:
        raise SceneError(f"{path}: the file is empty; re-export the mesh")
    t0 = time.perf_counter()
    lookup = TextureLookup(strict=strict)
    with nullcontext() if quiet else task(f"load {path.name}"):
        parts, materials = _load(path, suffix, material_offset, lookup)
    if lookup.missing:
        more = f" (and {len(lookup.missing) - 1} more missing)" if len(lookup.missing) > 1 else ""
        log.warning("%s%s; rendering without it, in the material's own colour (--strict: an error)",
                    lookup.missing[0], more)
    seconds = time.perf_counter() - t0
    if not quiet and seconds > 1.0:
        tris = sum(p.triangle_count for p in parts)
        log.info("loaded %s: %s triangles, %d material%s (%.1f s)", path.name, f"{tris:,}", len(materials),
                 "s" if len(materials) != 1 else "", seconds)
    return parts, materials


def _parse(path: Path, suffix: str, mtl: dict[str, MtlMaterial]):
    """trimesh's scene of the file, unprocessed (NaN/Inf vertices still in, so they can be counted)."""
    import trimesh

    try:
        if suffix == ".obj":
            return trimesh.load(str(path), force="scene", resolver=_names_only_resolver(path, mtl), process=False)
        return trimesh.load(str(path), force="scene", process=False)
    except Exception as e:  # trimesh raises many types (ValueError, KeyError, JSONDecodeError, struct.error ...)
        message = " ".join(f"{type(e).__name__}: {e}".split())[:200]
        raise SceneError(f"{path}: cannot parse mesh file ({message}); the file is corrupt or not a valid "
                         f"{suffix[1:].upper()} file, re-export it") from e


class _MaterialTable:
    """Model materials of one file, one per distinct source material, indexed from ``offset``."""

    def __init__(self, path: Path, suffix: str, mtl: dict[str, MtlMaterial], offset: int,
                 lookup: TextureLookup) -> None:
        self.path, self.suffix, self.mtl, self.offset, self.lookup = path, suffix, mtl, offset, lookup
        self.materials: list[Material] = []
        self._by_key: dict[object, int] = {}

    def index(self, geom) -> int:
        tm = getattr(geom.visual, "material", None)
        key: object = ("default",) if tm is None else ("mtl", tm.name) if self.suffix == ".obj" else ("obj", id(tm))
        if key not in self._by_key:
            self._by_key[key] = len(self.materials)
            self.materials.append(self._convert(tm))
        return self.offset + self._by_key[key]

    def _convert(self, tm) -> Material:
        import trimesh

        if tm is None:
            return Material(name=self.path.stem)
        if self.suffix == ".obj":
            if tm.name in self.mtl:
                return material_from_mtl(self.mtl[tm.name], self.lookup)
            log.warning("%s: material %r is not defined in any mtllib; using a grey default", self.path, tm.name)
            return Material(name=str(tm.name))
        name = tm.name or f"{self.path.stem}_{len(self.materials)}"
        return _pbr_material(tm if isinstance(tm, trimesh.visual.material.PBRMaterial) else tm.to_pbr(), name)


def _load(path: Path, suffix: str, material_offset: int,
          lookup: TextureLookup) -> tuple[list[MeshPart], list[Material]]:
    import trimesh

    mtl: dict[str, MtlMaterial] = {}
    if suffix == ".obj":
        data = path.read_bytes()
        mesh_checks.check_obj_statements(path, data)
        for lib in _mtllibs(path, data):
            mtl.update(parse_mtl(lib))
    scene = _parse(path, suffix, mtl)
    table = _MaterialTable(path, suffix, mtl, material_offset, lookup)
    parts: list[MeshPart] = []
    dropped = zero_area = 0
    for node in scene.graph.nodes_geometry:
        transform, geom_name = scene.graph[node]
        geom = scene.geometry[geom_name]
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue  # point clouds, lines
        mesh_checks.check_arrays(path, str(geom_name), np.asarray(geom.vertices), np.asarray(geom.faces))
        raw = np.asarray(geom.vertices, dtype=np.float64)
        mesh_checks.check_range(path, raw)  # before trimesh's vertex merge, which would overflow on them
        dropped += mesh_checks.count_nonfinite(raw)
        geom.process()  # what trimesh does at load: drops NaN/Inf vertices (and their faces), merges duplicates
        if len(geom.faces) == 0:
            continue
        positions, normals, uvs, faces = _part_arrays(geom, np.asarray(transform, dtype=np.float64))
        mesh_checks.check_range(path, positions)
        zero_area += mesh_checks.zero_area_count(positions, faces)
        parts.append(MeshPart(
            positions=np.ascontiguousarray(positions, dtype=np.float32),
            normals=np.ascontiguousarray(normals, dtype=np.float32),
            uvs=np.ascontiguousarray(uvs, dtype=np.float32),
            indices=np.ascontiguousarray(faces, dtype=np.uint32),
            material=table.index(geom),
            name=f"{path.stem}:{node}",
        ))
    if not parts:
        raise SceneError(f"{path}: no triangles found; the file is empty, corrupt or holds only points/lines — "
                         f"check that it is a valid {suffix[1:].upper()} mesh with faces")
    triangles = sum(p.triangle_count for p in parts)
    if zero_area == triangles:
        lo = np.min([p.positions.min(axis=0) for p in parts], axis=0)
        hi = np.max([p.positions.max(axis=0) for p in parts], axis=0)
        raise SceneError(f"{path}: every triangle has zero area (extent {float(np.max(hi - lo)):g}); there is no "
                         "surface to render — check the file's vertices")
    mesh_checks.report_mesh_oddities(path, dropped, zero_area, triangles)
    return parts, table.materials
