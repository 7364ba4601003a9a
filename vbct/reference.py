"""Path-traced reference images (Mitsuba 3) of our scene model, with an on-disk cache.

``render_reference(scene, w, h, spp, bounces)`` returns (H, W, 3) float32 linear radiance, row 0 = top,
in the same units as the rasterizer. Variant: ``llvm_ad_rgb`` when a probe render in a subprocess succeeds
with the libLLVM Dr.Jit will load (vbct.mitsuba_probe; we point DRJIT_LIBLLVM_PATH at a system libLLVM when
it is unset; Debian: ``apt-get install libllvm19``), else ``scalar_rgb`` (~2.7x slower on 2 cores, with one
warning); $VBCT_MITSUBA_VARIANT forces one. The variant used is recorded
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
- ``materials="diffuse"`` (``--materials diffuse``, vbct.scene.materials) renders the scene with specular weights
  and maps and normal maps dropped, as the rasterizer does: plain ``diffuse`` (with texture), ``twosided`` and
  ``mask`` only, no ``blendbsdf``/``roughconductor``/``normalmap``.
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
  I / side^2), which has exactly I(theta) = I cos(theta) in the far field. scene.sky -> ``constant`` or an
  equirectangular ``envmap`` for the gradient (vbct/reference_sky.py); without a sky, scene.ambient ->
  ``constant`` environment (omitted when 0).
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
- Lights: the Cornell ceiling light is the real 130 x 105 mm area light here; in the rasterizer the same
  (exact irradiance, visibility from 16 shadow samples) or, with --cornell-light point, a cosine point light
  (soft vs hard shadows, near-field falloff). Spot falloff is linear in angle (Mitsuba) vs a
  smoothstep in cos(theta) (rasterizer). Shadow-map bias, PCF and resolution have no counterpart here.
- Emission: Mitsuba area emitters emit only on the side of their normal.
- One-sided materials (two_sided False) are black seen from behind here.
- Background: camera rays that miss show the sky (or the ``constant`` ambient radiance; black without either).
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
from vbct.mitsuba_probe import mitsuba as _mi
from vbct.mitsuba_probe import mitsuba_variant
from vbct.outputs import save_npy, save_text
from vbct.progress import bar
from vbct.reference_scene import (
    _world_parts,
    blend_weight,
    build_mitsuba_scene,
    material_bsdf_dict,
    max_depth_for,
    model_alpha,
)
from vbct.scene.materials import with_materials
from vbct.scene.model import Camera, MeshPart, Scene, Texture

REFERENCE_VERSION = 1  # bump when the translation changes: invalidates cached references
MAX_SAMPLES_PER_PASS = 1 << 23  # pixels * spp per mi.render call (llvm wavefront memory)

log = logging.getLogger(__name__)
render_count = 0  # number of actual Mitsuba renders in this process (cache hits do not count)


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
    if scene.sky is not None:  # only then: the keys of scenes without a sky stay what they were
        head["sky"] = asdict(scene.sky)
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
                          camera: Camera | None = None, materials: str = "full") -> tuple[np.ndarray, dict]:
    """``render_reference`` plus its metadata (variant, integrator, timings, cache hit, notes)."""
    global render_count
    if width < 1 or height < 1 or spp < 1:
        raise VbctError(f"reference size {width}x{height} / spp {spp}: all must be >= 1")
    scene = with_materials(scene, materials)  # the key hashes the materials rendered: no full/diffuse collision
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
            "reference_version": REFERENCE_VERSION, "materials": materials, "cache_hit": False}
    if use_cache:
        _store(npy, meta_path, out, meta)
    return out, meta


def _store(npy: Path, meta_path: Path, image: np.ndarray, meta: dict) -> None:
    """Write a cache entry atomically (vbct.outputs): the image first, its sidecar last, since a lookup needs
    both, so an interrupted write leaves no entry rather than a damaged one."""
    try:
        save_npy(npy, image)
        save_text(meta_path, json.dumps(meta, indent=1, default=str))
    except VbctError as e:
        log.warning("could not write the reference cache: %s", e)


def render_reference(scene: Scene, width: int, height: int, spp: int, bounces: int | str, seed: int = 0,
                     time: float = 0.0, cache_dir: Path | None = None, use_cache: bool = True,
                     camera: Camera | None = None, materials: str = "full") -> np.ndarray:
    """Path-traced (H, W, 3) float32 linear radiance, row 0 = top. Cached by ``reference_cache_key`` as
    <key>.npy + <key>.json in ``cache_dir`` (default $VBCT_CACHE/reference or ~/.cache/vbct/reference).
    ``materials`` as the rasterizer's ``--materials`` (vbct.scene.materials)."""
    return render_reference_info(scene, width, height, spp, bounces, seed, time, cache_dir, use_cache, camera,
                                 materials)[0]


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


__all__ = ["blend_weight", "build_mitsuba_scene", "load_hdr", "material_bsdf_dict", "max_depth_for",
           "mitsuba_variant", "model_alpha", "reference_cache_key", "render_reference", "render_reference_info",
           "save_hdr"]
