"""Path-traced reference images (Mitsuba 3) of our scene model, with an on-disk cache.

``render_reference(scene, w, h, spp, bounces)`` returns (H, W, 3) float32 linear radiance, row 0 = top,
in the same units as the rasterizer. Variant: ``llvm_ad_rgb`` when Dr.Jit's LLVM backend loads (we point
DRJIT_LIBLLVM_PATH at a system libLLVM when it is unset; Debian: ``apt-get install libllvm19``), else
``scalar_rgb`` (~2.7x slower on 2 cores); $VBCT_MITSUBA_VARIANT forces one. The variant used is recorded
in the cache sidecar JSON and is part of the cache key (the two variants draw different samples).

Translation of the scene model (see vbct/scene/model.py):
- Meshes: one mi.Mesh per MeshPart (positions, vertex normals as shading normals, UVs with v -> 1 - v:
  Mitsuba's bitmap v = 0 is the *top* row, OBJ's v = 0 the bottom; checked by tests). Dynamic objects are
  placed by ``animation.matrix(time)`` (normals by the inverse transpose).
- BSDF, exactly f = albedo/pi + specular * D_GGX G_Smith / (4 |n.wi| |n.wo|), alpha = roughness^2:
  blendbsdf(w, diffuse(albedo / (1 - w)), roughconductor(material='none' (F = 1), ggx, alpha,
  specular_reflectance = specular / w)). Any w in (0, 1) is exact; w = clip(s / (s + a), 0.05, 0.95)
  (s, a: mean specular and mean albedo) only steers importance sampling. Reflectances > 1 are passed as raw
  float bitmaps (Mitsuba's 'rgb' rejects them). Plain diffuse when specular == 0. Roughness is clamped as
  in shaders/common/material.glsl (r in [0.02, 1], alpha >= 1e-3). tests/test_reference.py compares
  Mitsuba's BSDF eval with a NumPy implementation of the model.
- Colour spaces: 8-bit base colour textures are sRGB-encoded (decoded exactly by the sRGB EOTF here, as
  GL's SRGB8_ALPHA8 does); specular, alpha and normal maps are linear. Textures are baked into float
  bitmaps (base_color * texture / (1 - w)), bilinear, repeat, at full resolution.
- Normal maps: Mitsuba's ``normalmap`` BSDF (tangent frame s = dp/du, t = n x s: OpenGL convention,
  green = +v); DirectX maps (normal_green_down) get G inverted first.
- Cut-outs: ``mask`` BSDF with the alpha (base colour alpha, or alpha_texture channel 0) as opacity.
  two_sided -> ``twosided``. Nesting: mask(twosided(normalmap(blend))).
- Emission: an area emitter per emissive part (radiance = emission). A PointLight with ``area_quad`` is
  rendered as that real area light (radiance ``area_radiance``, or I / area when None) instead of a point:
  the part whose bounds match the quad becomes the emitter once (no double counting); without such a part
  a separate non-reflecting quad is added. With ``scene.emission_is_light_proxy`` other emissive parts do
  not emit (their light is the point light's).
- Lights: Sun -> ``directional`` (irradiance = intensity * colour, direction = -sun.direction). Point
  'isotropic' -> ``point``; 'spot' -> ``spot`` (cutoff_angle = outer, beam_width = inner); 'cosine' without
  a quad -> a tiny one-sided square area light facing ``axis`` (side 1e-4 of the scene diagonal, radiance
  I / side^2), which has exactly I(theta) = I cos(theta) in the far field. scene.ambient -> ``constant``
  environment (omitted when 0).
- Camera: ``perspective``, fov_axis 'y', look_at(eye, target, up), near/far clip; box pixel filter (each
  pixel is its area average). Integrator: ``path``, or ``volpath`` when any material has an alpha mask
  (``path`` treats cut-out texels as solid for shadow rays); hide_emitters False. Bounces: 0 = direct only
  (max_depth 2), n = direct + n indirect bounces (max_depth n + 2), 'many' = unlimited with Russian roulette
  from depth 5 (max_depth -1). Sampler 'independent'; spp is split into passes of <= 2^23 samples (memory),
  each with its own seed, and averaged.

Known mismatches with the rasterizer (part of what the comparison measures, or documented limits):
- Alpha: Mitsuba's opacity is fractional (stochastic) with bilinear alpha; the rasterizer thresholds the
  filtered alpha at ``alpha_cutoff``. Edges of cut-outs are soft here, hard there; mean coverage agrees when
  the mask is mostly 0/1.
- Texture filtering: full-resolution bilinear, antialiased by spp here; the rasterizer resizes every texture
  to its array layer size and uses mipmapped (trilinear) lookups at one sample per pixel.
- Normal maps: Mitsuba's per-triangle dp/du tangent frame vs the rasterizer's screen-derivative cotangent
  frame; they agree for undistorted UV mappings.
- Lights: the Cornell ceiling light is the real 130 x 105 mm area light here, a cosine point light in the
  rasterizer (soft vs hard shadows, near-field falloff). Spot falloff is linear in angle (Mitsuba) vs a
  smoothstep in cos(theta) (rasterizer). Shadow-map bias, PCF and resolution have no counterpart here.
- Emission: Mitsuba area emitters emit only on the side of their normal.
- One-sided materials (two_sided False) are black seen from behind here.
- Background: camera rays that miss show the ``constant`` ambient radiance (black without ambient).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time as _time
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

import numpy as np

from vbct.errors import VbctError
from vbct.metrics import srgb_to_linear
from vbct.progress import bar
from vbct.scene.model import Camera, Material, MeshPart, PointLight, Scene, Texture

log = logging.getLogger(__name__)

REFERENCE_VERSION = 1  # bump when the translation changes: invalidates cached references
MAX_SAMPLES_PER_PASS = 1 << 23  # pixels * spp per mi.render call (llvm wavefront memory)
_LLVM_CANDIDATES = (
    "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1", "/usr/lib/x86_64-linux-gnu/libLLVM-19.so",
    "/usr/lib/x86_64-linux-gnu/libLLVM-18.so", "/usr/lib/x86_64-linux-gnu/libLLVM-17.so",
    "/usr/lib/x86_64-linux-gnu/libLLVM-16.so", "/usr/lib/x86_64-linux-gnu/libLLVM-15.so",
    "/usr/lib/x86_64-linux-gnu/libLLVM-14.so", "/usr/lib/aarch64-linux-gnu/libLLVM.so.19.1",
    "/usr/lib/aarch64-linux-gnu/libLLVM-19.so",
)

render_count = 0  # number of actual Mitsuba renders in this process (cache hits do not count)
_variant: str | None = None


# ------------------------------------------------------------------------------------------------ Mitsuba
def _mi() -> Any:
    """Import Mitsuba and select the variant once (llvm_ad_rgb when its backend loads, else scalar_rgb)."""
    global _variant
    try:
        import drjit as dr
        import mitsuba as mi
    except ImportError as e:
        raise VbctError(f"the path-traced reference needs Mitsuba 3 ({e}); install it: pip install 'vbct[reference]'"
                        ) from None
    if _variant is None:
        wanted = os.environ.get("VBCT_MITSUBA_VARIANT")
        if wanted:
            if wanted not in mi.variants():
                raise VbctError(f"VBCT_MITSUBA_VARIANT={wanted!r} is not a Mitsuba variant; "
                                f"choose one of {', '.join(mi.variants())}")
            mi.set_variant(wanted)
        else:
            if "DRJIT_LIBLLVM_PATH" not in os.environ:  # Dr.Jit only finds an unversioned libLLVM.so itself
                for cand in _LLVM_CANDIDATES:
                    if os.path.exists(cand):
                        os.environ["DRJIT_LIBLLVM_PATH"] = cand
                        break
            llvm_ok = "llvm_ad_rgb" in mi.variants() and dr.has_backend(dr.JitBackend.LLVM)
            mi.set_variant("llvm_ad_rgb" if llvm_ok else "scalar_rgb")
        _variant = str(mi.variant())
    elif mi.variant() != _variant:
        mi.set_variant(_variant)
    return mi


def mitsuba_variant() -> str:
    _mi()
    assert _variant is not None
    return _variant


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


def _quad_area_normal(quad: tuple) -> tuple[float, np.ndarray]:
    q = np.asarray(quad, np.float64)
    n = 0.5 * (np.cross(q[1] - q[0], q[2] - q[0]) + np.cross(q[2] - q[0], q[3] - q[0]))
    area = float(np.linalg.norm(n))
    return area, n / max(area, 1e-30)


def _area_radiance(light: PointLight) -> np.ndarray:
    if light.area_radiance is not None:
        return np.asarray(light.area_radiance, np.float64)
    area, _ = _quad_area_normal(light.area_quad)
    return np.asarray(light.color, np.float64) * light.intensity / max(area, 1e-30)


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


def build_mitsuba_scene(scene: Scene, width: int, height: int, bounces: int | str, time: float = 0.0,
                        camera: Camera | None = None) -> tuple[Any, dict]:
    """The mi.Scene for ``scene`` at ``time`` and a dict of facts about the translation (notes, integrator)."""
    mi = _mi()
    cam = camera or scene.camera
    lo, hi = scene.bounds(time)
    diag = float(np.linalg.norm(hi - lo)) if np.all(np.isfinite([lo, hi])) else 1.0
    notes: list[str] = []
    bsdfs = [mi.load_dict(material_bsdf_dict(mi, m)) for m in scene.materials]
    black = mi.load_dict({"type": "diffuse", "reflectance": _rgb((0.0, 0.0, 0.0))})

    parts = _world_parts(scene, time)
    # Point lights standing for a real area light: find the part that *is* that quad (bounds match).
    quad_lights = [pl for pl in scene.point_lights if pl.area_quad is not None]
    tol = 1e-3 * max(diag, 1e-9)
    part_light: dict[int, PointLight] = {}
    for pl in quad_lights:
        q = np.asarray(pl.area_quad, np.float64)
        for i, (_, _, P, _) in enumerate(parts):
            if i in part_light:
                continue
            if np.all(np.abs(P.min(axis=0) - q.min(axis=0)) <= tol) and np.all(np.abs(P.max(axis=0) - q.max(axis=0))
                                                                                 <= tol):
                part_light[i] = pl
                break

    d: dict[str, Any] = {"type": "scene"}
    for i, (name, part, P, N) in enumerate(parts):
        mat = scene.materials[part.material]
        emitter = None
        if i in part_light:
            emitter = mi.load_dict({"type": "area", "radiance": _rgb(_area_radiance(part_light[i]))})
        elif _emissive(mat.emission):
            if scene.emission_is_light_proxy:
                notes.append(f"emissive part {name!r} is a light proxy without a matching area light: not emitting")
            else:
                emitter = mi.load_dict({"type": "area", "radiance": _rgb(mat.emission)})
        d[f"m{i:04d}"] = _mesh(mi, name, P, N, part.uvs, part.indices, bsdfs[part.material], emitter)

    for k, pl in enumerate(scene.point_lights):
        I = [float(c) * float(pl.intensity) for c in pl.color]
        pos = np.asarray(pl.position, np.float64)
        axis = np.asarray(pl.axis, np.float64)
        axis = axis / max(float(np.linalg.norm(axis)), 1e-30)
        if pl.area_quad is not None:
            if any(pl is v for v in part_light.values()):
                continue
            q = np.asarray(pl.area_quad, np.float64)
            _, n = _quad_area_normal(pl.area_quad)
            face = axis if pl.profile == "cosine" else n
            P = q if np.dot(n, face) >= 0 else q[[0, 3, 2, 1]]
            F = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)
            em = mi.load_dict({"type": "area", "radiance": _rgb(_area_radiance(pl))})
            d[f"light{k}"] = _mesh(mi, f"light{k}", P, np.repeat((face / np.linalg.norm(face))[None], 4, axis=0),
                                   np.zeros((4, 2)), F, black, em)
            notes.append(f"point light {k}: rendered as its area quad (no scene part matched it)")
        elif pl.profile == "isotropic":
            d[f"light{k}"] = {"type": "point", "position": pos.tolist(), "intensity": _rgb(I)}
        elif pl.profile == "spot":
            up = [0.0, 1.0, 0.0] if abs(axis[1]) < 0.99 else [1.0, 0.0, 0.0]
            d[f"light{k}"] = {"type": "spot", "intensity": _rgb(I), "cutoff_angle": float(pl.outer_angle_deg),
                              "beam_width": float(min(pl.inner_angle_deg, pl.outer_angle_deg)),
                              "to_world": mi.ScalarTransform4f().look_at(origin=pos.tolist(),
                                                                         target=(pos + axis).tolist(), up=up)}
        elif pl.profile == "cosine":
            side = 1e-4 * max(diag, 1e-9)
            P, N, F = _square(pos, axis, side)
            em = mi.load_dict({"type": "area", "radiance": _rgb([c / (side * side) for c in I])})
            d[f"light{k}"] = _mesh(mi, f"light{k}", P, N, np.zeros((4, 2)), F, black, em)
        else:
            raise VbctError(f"point light {k}: unknown profile {pl.profile!r}; use one of {PointLight.PROFILES}")

    if scene.sun is not None:
        s = scene.sun
        d["sun"] = {"type": "directional", "direction": [-float(c) for c in s.direction],
                    "irradiance": _rgb([float(c) * float(s.intensity) for c in s.color])}
    if _emissive(scene.ambient):
        d["ambient"] = {"type": "constant", "radiance": _rgb(scene.ambient)}

    d["sensor"] = {
        "type": "perspective", "fov": float(cam.fov_y_deg), "fov_axis": "y",
        "near_clip": float(cam.near), "far_clip": float(cam.far),
        "to_world": mi.ScalarTransform4f().look_at(origin=[float(c) for c in cam.eye],
                                                   target=[float(c) for c in cam.target],
                                                   up=[float(c) for c in cam.up]),
        "film": {"type": "hdrfilm", "width": int(width), "height": int(height), "pixel_format": "rgb",
                 "rfilter": {"type": "box"}},
        "sampler": {"type": "independent", "sample_count": 1},
    }
    integrator = "volpath" if _needs_volpath(scene) else "path"
    d["integrator"] = {"type": integrator, "max_depth": max_depth_for(bounces), "hide_emitters": False}
    return mi.load_dict(d), {"integrator": integrator, "notes": notes}


# ------------------------------------------------------------------------------------------------ cache
def _default_cache_dir() -> Path:
    env = os.environ.get("VBCT_CACHE")
    return (Path(env) if env else Path.home() / ".cache" / "vbct") / "reference"


def _hash_texture(h: Any, tex: Texture | None) -> None:
    if tex is None:
        h.update(b"none")
    elif tex.path is not None:
        p = Path(tex.path)
        try:
            st = p.stat()
            h.update(f"file:{p.resolve()}:{st.st_mtime_ns}:{st.st_size}".encode())
        except OSError:
            h.update(f"missing:{p}".encode())
    else:
        px = np.ascontiguousarray(tex.pixels)
        h.update(f"pixels:{px.shape}:{px.dtype}".encode())
        h.update(px.tobytes())


def _hash_part(h: Any, name: str, part: MeshPart, P: np.ndarray, N: np.ndarray) -> None:
    h.update(f"part:{name}:{part.material}".encode())
    for a in (P, N, part.uvs, part.indices):
        a = np.ascontiguousarray(a)
        h.update(f"{a.shape}{a.dtype}".encode())
        h.update(a.tobytes())


def reference_cache_key(scene: Scene, width: int, height: int, spp: int, bounces: int | str, seed: int = 0,
                        time: float = 0.0, camera: Camera | None = None) -> str:
    """sha256 of everything that determines the reference image (scene content at ``time``, camera, lights,
    materials incl. texture files' mtimes or procedural pixels, size, spp, bounces, seed, Mitsuba version and
    variant, this module's translation version)."""
    mi = _mi()
    h = hashlib.sha256()
    head = {"v": REFERENCE_VERSION, "mitsuba": mi.__version__, "variant": mitsuba_variant(),
            "size": [int(width), int(height)], "spp": int(spp), "max_depth": max_depth_for(bounces),
            "seed": int(seed), "camera": asdict(camera or scene.camera), "ambient": list(scene.ambient),
            "proxy": scene.emission_is_light_proxy, "sun": asdict(scene.sun) if scene.sun else None,
            "points": [asdict(p) for p in scene.point_lights],
            "materials": [{f.name: getattr(m, f.name) for f in fields(m) if not f.name.endswith("_texture")}
                          for m in scene.materials]}
    h.update(json.dumps(head, sort_keys=True, default=str).encode())
    for m in scene.materials:
        for tex in (m.base_color_texture, m.alpha_texture, m.normal_texture, m.specular_texture):
            _hash_texture(h, tex)
    for name, part, P, N in _world_parts(scene, time):
        _hash_part(h, name, part, P, N)
    return h.hexdigest()


# ------------------------------------------------------------------------------------------------ render
def render_reference_info(scene: Scene, width: int, height: int, spp: int, bounces: int | str, seed: int = 0,
                          time: float = 0.0, cache_dir: Path | None = None, use_cache: bool = True,
                          camera: Camera | None = None) -> tuple[np.ndarray, dict]:
    """``render_reference`` plus its metadata (variant, integrator, timings, cache hit, notes)."""
    global render_count
    if width < 1 or height < 1 or spp < 1:
        raise VbctError(f"reference size {width}x{height} / spp {spp}: all must be >= 1")
    key = reference_cache_key(scene, width, height, spp, bounces, seed, time, camera)
    cdir = Path(cache_dir) if cache_dir is not None else _default_cache_dir()
    npy, meta_path = cdir / f"{key}.npy", cdir / f"{key}.json"
    if use_cache and npy.is_file() and meta_path.is_file():
        try:
            img = np.load(npy)
            meta = json.loads(meta_path.read_text())
            if img.shape == (height, width, 3):
                meta["cache_hit"] = True
                return img, meta
        except (OSError, ValueError):
            pass  # a damaged cache entry: render again and overwrite it

    mi = _mi()
    t0 = _time.perf_counter()
    mscene, info = build_mitsuba_scene(scene, width, height, bounces, time, camera)
    t_build = _time.perf_counter() - t0
    per_pass = max(1, MAX_SAMPLES_PER_PASS // (width * height))
    passes = [min(per_pass, spp - i) for i in range(0, spp, per_pass)]
    loud = width * height * spp >= (1 << 21)  # roughly > 1 s
    label = (f"reference {scene.name} {width}x{height} spp {spp} max_depth {max_depth_for(bounces)} "
             f"({mitsuba_variant()}, {info['integrator']})")
    if loud:
        log.info("%s: rendering in %d pass(es)", label, len(passes))
    acc = np.zeros((height, width, 3), np.float64)
    t1 = _time.perf_counter()
    for k, n in enumerate(bar(passes, desc=f"reference {scene.name} bounces={bounces}", unit="pass")):
        pass_seed = (int(seed) * 1_000_003 + k) & 0xFFFFFFFF  # distinct per (seed, pass)
        img = np.asarray(mi.render(mscene, spp=n, seed=pass_seed), np.float64).reshape(height, width, -1)[..., :3]
        acc += img * n
        render_count += 1
    t_render = _time.perf_counter() - t1
    out = (acc / spp).astype(np.float32)
    bad = ~np.isfinite(out).all(axis=2)
    if bad.any():
        r, c = np.nonzero(bad)
        raise VbctError(f"{label}: Mitsuba returned {r.size} non-finite pixel(s), first at row {r[0]} col {c[0]}; "
                        "check the scene for degenerate normals or NaN vertices")
    if loud:
        log.info("%s: done in %.1f s (scene build %.1f s)", label, t_render, t_build)
    meta = {"key": key, "scene": scene.name, "width": width, "height": height, "spp": spp, "bounces": bounces,
            "max_depth": max_depth_for(bounces), "seed": seed, "time": time, "variant": mitsuba_variant(),
            "mitsuba_version": mi.__version__, "integrator": info["integrator"], "notes": info["notes"],
            "build_s": round(t_build, 3), "render_s": round(t_render, 3), "passes": len(passes),
            "reference_version": REFERENCE_VERSION, "cache_hit": False}
    if use_cache:
        try:
            from vbct.outputs import save_json, save_npy

            save_npy(npy, out)  # atomic (vbct.outputs): a reader never sees half an entry
            save_json(meta_path, meta)
        except (OSError, VbctError) as e:
            log.warning("could not write the reference cache in %s: %s", cdir, e)
    return out, meta


def render_reference(scene: Scene, width: int, height: int, spp: int, bounces: int | str, seed: int = 0,
                     time: float = 0.0, cache_dir: Path | None = None, use_cache: bool = True,
                     camera: Camera | None = None) -> np.ndarray:
    """Path-traced (H, W, 3) float32 linear radiance, row 0 = top. Cached by ``reference_cache_key`` as
    <key>.npy + <key>.json in ``cache_dir`` (default $VBCT_CACHE/reference or ~/.cache/vbct/reference)."""
    return render_reference_info(scene, width, height, spp, bounces, seed, time, cache_dir, use_cache, camera)[0]


# ------------------------------------------------------------------------------------------------ HDR files
def save_hdr(path: str | os.PathLike[str], img: np.ndarray) -> None:
    """Write a linear (H, W, 3) image as .npy (float32) or .exr / .hdr / .pfm (through Mitsuba's Bitmap)."""
    p = Path(path)
    a = np.ascontiguousarray(np.asarray(img, np.float32))
    if a.ndim != 3 or a.shape[2] not in (1, 3, 4):
        raise VbctError(f"{p}: expected an (H, W, 3) image, got shape {a.shape}")
    ext = p.suffix.lower()
    if ext == ".npy":
        np.save(p, a)
    elif ext in (".exr", ".hdr", ".pfm"):
        mi = _mi()
        mi.Bitmap(a).write(str(p))
    else:
        raise VbctError(f"{p}: unknown HDR image extension {ext!r}; use .npy or .exr")


def load_hdr(path: str | os.PathLike[str]) -> np.ndarray:
    """Read an image written by ``save_hdr`` (or any EXR/HDR/PFM Mitsuba reads) as (H, W, 3) float32."""
    p = Path(path)
    if not p.is_file():
        raise VbctError(f"{p}: HDR image not found")
    ext = p.suffix.lower()
    if ext == ".npy":
        a = np.load(p)
    elif ext in (".exr", ".hdr", ".pfm"):
        mi = _mi()
        a = np.asarray(mi.Bitmap(str(p)), np.float32)
    else:
        raise VbctError(f"{p}: unknown HDR image extension {ext!r}; use .npy or .exr")
    if a.ndim == 2:
        a = a[:, :, None]
    if a.shape[2] == 1:
        a = np.repeat(a, 3, axis=2)
    return np.ascontiguousarray(a[..., :3].astype(np.float32))


__all__ = ["build_mitsuba_scene", "load_hdr", "material_bsdf_dict", "max_depth_for", "mitsuba_variant",
           "reference_cache_key", "render_reference", "render_reference_info", "save_hdr"]
