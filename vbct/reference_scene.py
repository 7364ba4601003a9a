"""Translation of the scene model into a Mitsuba 3 scene (the rules are in vbct.reference's docstring)."""

from __future__ import annotations

from typing import Any

import numpy as np

from vbct.errors import VbctError
from vbct.metrics import srgb_to_linear
from vbct.mitsuba_probe import mitsuba as _mi
from vbct.reference_sky import sky_emitter_dict
from vbct.scene.emitters import check_emitters, quad_matches
from vbct.scene.materials import with_materials
from vbct.scene.model import Camera, Material, MeshPart, PointLight, Scene, Texture, area_radiance, quad_area_normal


def max_depth_for(bounces: int | str) -> int:
    """Mitsuba path max_depth: 0 -> 2 (direct only), n -> n + 2, 'many' -> -1 (unlimited, Russian roulette)."""
    if isinstance(bounces, str):
        if bounces.strip().lower() in ("many", "inf", "infinite", "-1"):
            return -1
        try:
            bounces = int(bounces)
        except ValueError:
            raise VbctError(f"bounces {bounces!r}: use a number >= 0 or 'many'") from None
    if int(bounces) < 0:
        raise VbctError(f"bounces {bounces}: use a number >= 0 or 'many'")
    return int(bounces) + 2


def _needs_volpath(scene: Scene) -> bool:
    return any(m.has_alpha_mask for m in scene.materials)


# ------------------------------------------------------------------------------------------------ materials
def _bitmap(mi: Any, data: np.ndarray) -> dict:
    """A raw (no colour conversion, no range check) bilinear float bitmap; data (H, W, C), row 0 = top."""
    arr = np.ascontiguousarray(np.asarray(data, np.float32))
    if arr.ndim == 2:
        arr = arr[:, :, None]
    return {"type": "bitmap", "data": mi.TensorXf(arr), "raw": True, "filter_type": "bilinear",
            "wrap_mode": "repeat"}


def _pixels(tex: Texture) -> np.ndarray:
    px = np.asarray(tex.load())
    return px[:, :, None] if px.ndim == 2 else px


_SRGB_LUT = srgb_to_linear(np.arange(256) / 255.0).astype(np.float32)  # exact sRGB EOTF of each 8-bit code


def _linear_colour(tex: Texture) -> np.ndarray:
    """Base colour texture -> linear RGB float (H, W, 3): 8-bit values are sRGB-encoded."""
    px = _pixels(tex)
    rgb = np.repeat(px[..., :1], 3, axis=2) if px.shape[2] < 3 else px[..., :3]
    return _SRGB_LUT[rgb.astype(np.uint8)]


def _alpha(mat: Material) -> np.ndarray | None:
    """Coverage alpha in [0, 1] (H, W): alpha_texture channel 0, else the base colour's alpha channel."""
    if mat.alpha_texture is not None:
        return _pixels(mat.alpha_texture)[..., 0].astype(np.float32) / 255.0
    if mat.base_color_texture is not None:
        px = _pixels(mat.base_color_texture)
        if px.shape[2] == 4:
            return px[..., 3].astype(np.float32) / 255.0
        if px.shape[2] == 2:
            return px[..., 1].astype(np.float32) / 255.0
    return None


def model_alpha(roughness: float) -> float:
    """GGX alpha exactly as the rasterizer uses it (shaders/common/material.glsl, brdf.glsl)."""
    r = min(max(float(roughness), 0.02), 1.0)
    return max(r * r, 1e-3)


def blend_weight(mat: Material, linear_colour: np.ndarray | None = None) -> float:
    """Weight of the GGX lobe in the blendbsdf: any value in (0, 1) is exact; this one samples well."""
    a = float(np.mean(mat.base_color))
    if mat.base_color_texture is not None:
        lin = _linear_colour(mat.base_color_texture) if linear_colour is None else linear_colour
        a *= float(lin.mean())
    s = float(mat.specular)
    if mat.specular_texture is not None:
        s *= float(_pixels(mat.specular_texture)[..., 0].mean()) / 255.0
    return min(max(s / max(s + a, 1e-9), 0.05), 0.95)


def material_bsdf_dict(mi: Any, mat: Material) -> dict:
    """Mitsuba BSDF dict reproducing f = albedo/pi + specular * GGX (see module docstring)."""
    albedo = np.asarray(mat.base_color, np.float32)
    has_spec = mat.specular > 0.0
    lin = _linear_colour(mat.base_color_texture) if mat.base_color_texture is not None else None
    w = blend_weight(mat, lin) if has_spec else 0.0
    kd = albedo / (1.0 - w)
    if lin is not None:
        diffuse_tex = _bitmap(mi, lin * kd)
    else:
        diffuse_tex = _bitmap(mi, kd.reshape(1, 1, 3))
    bsdf: dict = {"type": "diffuse", "reflectance": diffuse_tex}
    if has_spec:
        ks = float(mat.specular) / w
        if mat.specular_texture is not None:
            spec = _pixels(mat.specular_texture)[..., :1].astype(np.float32) / 255.0 * ks
            spec_tex = _bitmap(mi, np.repeat(spec, 3, axis=2))
        else:
            spec_tex = _bitmap(mi, np.full((1, 1, 3), ks, np.float32))
        bsdf = {"type": "blendbsdf", "weight": w, "bsdf_0": bsdf,
                "bsdf_1": {"type": "roughconductor", "material": "none", "distribution": "ggx",
                           "alpha": model_alpha(mat.roughness), "specular_reflectance": spec_tex}}
    if mat.normal_texture is not None:
        nm = _pixels(mat.normal_texture)[..., :3].astype(np.float32) / 255.0
        if nm.shape[2] < 3:
            raise VbctError(f"{mat.normal_texture.label}: a normal map needs 3 channels, found {nm.shape[2]}")
        if mat.normal_green_down:
            nm = nm.copy()
            nm[..., 1] = 1.0 - nm[..., 1]
        bsdf = {"type": "normalmap", "normalmap": _bitmap(mi, nm), "bsdf": bsdf}
    if mat.two_sided:
        bsdf = {"type": "twosided", "bsdf": bsdf}
    alpha = _alpha(mat)
    if alpha is not None:
        bsdf = {"type": "mask", "opacity": _bitmap(mi, alpha), "bsdf": bsdf}
    return bsdf


# ------------------------------------------------------------------------------------------------ geometry
def _mesh(mi: Any, name: str, P: np.ndarray, N: np.ndarray, UV: np.ndarray, F: np.ndarray,
          bsdf: Any, emitter: Any | None = None) -> Any:
    props = mi.Properties()
    props["bsdf"] = bsdf
    if emitter is not None:
        props["emitter"] = emitter
    mesh = mi.Mesh(name, int(P.shape[0]), int(F.shape[0]), props=props, has_vertex_normals=True,
                   has_vertex_texcoords=True)
    prm = mi.traverse(mesh)
    uv = np.asarray(UV, np.float32).copy()
    uv[:, 1] = 1.0 - uv[:, 1]  # Mitsuba bitmap v = 0 is the top row; ours (OBJ) is the bottom row
    for key, arr, dtype in (("vertex_positions", P, np.float32), ("vertex_normals", N, np.float32),
                            ("vertex_texcoords", uv, np.float32), ("faces", F, np.uint32)):
        prm[key] = type(prm[key])(np.ascontiguousarray(np.asarray(arr, dtype).ravel()))
    prm.update()
    return mesh


def _world_parts(scene: Scene, time: float) -> list[tuple[str, MeshPart, np.ndarray, np.ndarray]]:
    """(name, part, world positions, world normals) for static parts and dynamic objects at ``time``."""
    out = [(p.name or f"part{i}", p, p.world_positions().astype(np.float32), np.asarray(p.normals, np.float32))
           for i, p in enumerate(scene.parts)]
    for obj in scene.dynamic_objects:
        m = obj.animation.matrix(time)
        normal_m = np.linalg.inv(m[:3, :3])  # n' = M^-T n, i.e. row vectors n @ M^-1
        for j, p in enumerate(obj.parts):
            P = (p.world_positions() @ m[:3, :3].T + m[:3, 3]).astype(np.float32)
            N = p.normals.astype(np.float64) @ normal_m
            N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-30)
            out.append((f"{obj.name}_{p.name or j}", p, P, N.astype(np.float32)))
    return out


def _square(centre: np.ndarray, normal: np.ndarray, side: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A square (4 vertices, 2 triangles) centred at ``centre``, wound to face ``normal``."""
    n = normal / np.linalg.norm(normal)
    t = np.cross(n, [0.0, 1.0, 0.0] if abs(n[1]) < 0.9 else [1.0, 0.0, 0.0])
    t /= np.linalg.norm(t)
    b = np.cross(n, t)
    h = side / 2
    P = np.array([centre + h * (-t - b), centre + h * (t - b), centre + h * (t + b), centre + h * (-t + b)])
    return P, np.repeat(n[None], 4, axis=0), np.array([[0, 1, 2], [0, 2, 3]], np.uint32)


def _emissive(v: tuple) -> bool:
    return any(float(c) > 0.0 for c in v)


def _rgb(v: Any) -> dict:
    return {"type": "rgb", "value": [float(c) for c in v]}


def _match_area_lights(scene: Scene, parts: list, diag: float) -> dict[int, PointLight]:
    """Point lights standing for a real area light: the part that *is* that quad (bounds match), by index."""
    tol = 1e-3 * max(diag, 1e-9)
    part_light: dict[int, PointLight] = {}
    for pl in (pl for pl in scene.point_lights if pl.area_quad is not None):
        for i, (_, _, P, _) in enumerate(parts):
            if i not in part_light and quad_matches((P.min(axis=0), P.max(axis=0)), pl.area_quad, tol):
                part_light[i] = pl
                break
    return part_light


def bsdf_dicts(mi: Any, scene: Scene) -> list[dict]:
    """The Mitsuba BSDF dict of every material, in material order: what ``build_mitsuba_scene`` loads."""
    return [material_bsdf_dict(mi, m) for m in scene.materials]


def _mesh_entries(mi: Any, scene: Scene, parts: list, part_light: dict[int, PointLight],
                  notes: list[str]) -> dict[str, Any]:
    bsdfs = [mi.load_dict(d) for d in bsdf_dicts(mi, scene)]
    out: dict[str, Any] = {}
    for i, (name, part, P, N) in enumerate(parts):
        mat = scene.materials[part.material]
        emitter = None
        if i in part_light:
            emitter = mi.load_dict({"type": "area", "radiance": _rgb(area_radiance(part_light[i]))})
        elif _emissive(mat.emission):
            if scene.emission_is_light_proxy:
                notes.append(f"emissive part {name!r} is a light proxy without a matching area light: not emitting")
            else:
                emitter = mi.load_dict({"type": "area", "radiance": _rgb(mat.emission)})
        out[f"m{i:04d}"] = _mesh(mi, name, P, N, part.uvs, part.indices, bsdfs[part.material], emitter)
    return out


def _point_light_entry(mi: Any, k: int, pl: PointLight, diag: float, notes: list[str]) -> Any:
    """The Mitsuba emitter (or emitting mesh) for point light ``k`` that no scene part stands for."""
    I = [float(c) * float(pl.intensity) for c in pl.color]
    pos = np.asarray(pl.position, np.float64)
    axis = np.asarray(pl.axis, np.float64)
    axis = axis / max(float(np.linalg.norm(axis)), 1e-30)
    black = mi.load_dict({"type": "diffuse", "reflectance": _rgb((0.0, 0.0, 0.0))})
    if pl.area_quad is not None:
        q = np.asarray(pl.area_quad, np.float64)
        _, n = quad_area_normal(pl.area_quad)
        face = axis if pl.profile == "cosine" else n
        P = q if np.dot(n, face) >= 0 else q[[0, 3, 2, 1]]
        F = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)
        em = mi.load_dict({"type": "area", "radiance": _rgb(area_radiance(pl))})
        notes.append(f"point light {k}: rendered as its area quad (no scene part matched it)")
        return _mesh(mi, f"light{k}", P, np.repeat((face / np.linalg.norm(face))[None], 4, axis=0),
                     np.zeros((4, 2)), F, black, em)
    if pl.profile == "isotropic":
        return {"type": "point", "position": pos.tolist(), "intensity": _rgb(I)}
    if pl.profile == "spot":
        up = [0.0, 1.0, 0.0] if abs(axis[1]) < 0.99 else [1.0, 0.0, 0.0]
        return {"type": "spot", "intensity": _rgb(I), "cutoff_angle": float(pl.outer_angle_deg),
                "beam_width": float(min(pl.inner_angle_deg, pl.outer_angle_deg)),
                "to_world": mi.ScalarTransform4f().look_at(origin=pos.tolist(), target=(pos + axis).tolist(), up=up)}
    if pl.profile == "cosine":
        side = 1e-4 * max(diag, 1e-9)
        P, N, F = _square(pos, axis, side)
        em = mi.load_dict({"type": "area", "radiance": _rgb([c / (side * side) for c in I])})
        return _mesh(mi, f"light{k}", P, N, np.zeros((4, 2)), F, black, em)
    raise VbctError(f"point light {k}: unknown profile {pl.profile!r}; use one of {PointLight.PROFILES}")


def _sensor(mi: Any, cam: Camera, width: int, height: int) -> dict[str, Any]:
    return {
        "type": "perspective", "fov": float(cam.fov_y_deg), "fov_axis": "y",
        "near_clip": float(cam.near), "far_clip": float(cam.far),
        "to_world": mi.ScalarTransform4f().look_at(origin=[float(c) for c in cam.eye],
                                                   target=[float(c) for c in cam.target],
                                                   up=[float(c) for c in cam.up]),
        "film": {"type": "hdrfilm", "width": int(width), "height": int(height), "pixel_format": "rgb",
                 "rfilter": {"type": "box"}},
        "sampler": {"type": "independent", "sample_count": 1},
    }


def build_mitsuba_scene(scene: Scene, width: int, height: int, bounces: int | str, time: float = 0.0,
                        camera: Camera | None = None, materials: str = "full") -> tuple[Any, dict]:
    """The mi.Scene for ``scene`` at ``time`` and a dict of facts about the translation (notes, integrator);
    ``materials`` as the rasterizer's ``--materials`` (vbct.scene.materials)."""
    mi = _mi()
    scene = with_materials(scene, materials)
    check_emitters(scene)  # the rasterizer's rule (vbct/scene/emitters.py): each emitter a light or a voxel emitter
    lo, hi = scene.bounds(time)
    diag = float(np.linalg.norm(hi - lo)) if np.all(np.isfinite([lo, hi])) else 1.0
    notes: list[str] = []
    parts = _world_parts(scene, time)
    part_light = _match_area_lights(scene, parts, diag)
    d: dict[str, Any] = {"type": "scene", **_mesh_entries(mi, scene, parts, part_light, notes)}
    for k, pl in enumerate(scene.point_lights):
        if not any(pl is v for v in part_light.values()):
            d[f"light{k}"] = _point_light_entry(mi, k, pl, diag, notes)
    if scene.sun is not None:
        s = scene.sun
        d["sun"] = {"type": "directional", "direction": [-float(c) for c in s.direction],
                    "irradiance": _rgb([float(c) * float(s.intensity) for c in s.color])}
    if scene.sky is not None:  # the sky replaces the ambient term (vbct/scene/sky.py)
        d["sky"] = sky_emitter_dict(mi, scene.sky)
    elif _emissive(scene.ambient):
        d["ambient"] = {"type": "constant", "radiance": _rgb(scene.ambient)}
    d["sensor"] = _sensor(mi, camera or scene.camera, width, height)
    integrator = "volpath" if _needs_volpath(scene) else "path"
    d["integrator"] = {"type": integrator, "max_depth": max_depth_for(bounces), "hide_emitters": False}
    return mi.load_dict(d), {"integrator": integrator, "notes": notes}
