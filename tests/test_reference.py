"""Path-traced reference (vbct/reference.py, Mitsuba 3): BSDF equivalence, conventions, noise, cache."""

from __future__ import annotations

import glob
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from optional_deps import require_mitsuba

mi = require_mitsuba()

from vbct import reference  # noqa: E402
from vbct.metrics import srgb_to_linear  # noqa: E402
from vbct.scene.builtin import builtin_scene  # noqa: E402
from vbct.scene.model import Camera, Material, MeshPart, PointLight, Scene, SunLight, Texture  # noqa: E402


# ------------------------------------------------------------------------------------------------ BSDF
def _model_brdf(mat: Material, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
    """NumPy implementation of the shading model in vbct/scene/model.py (local frame, n = +z)."""
    albedo = np.asarray(mat.base_color, np.float64)
    f = albedo / np.pi
    if mat.specular <= 0:
        return f
    a = reference.model_alpha(mat.roughness)
    ci, co = abs(wi[2]), abs(wo[2])
    h = wi + wo
    h /= np.linalg.norm(h)
    ch = abs(h[2])
    D = a * a / (np.pi * (ch * ch * (a * a - 1) + 1) ** 2)

    def g1(c: float) -> float:
        return 2 * c / (c + np.sqrt(a * a + (1 - a * a) * c * c))

    return f + mat.specular * D * g1(ci) * g1(co) / (4 * ci * co)


def _eval(bsdf, wi: np.ndarray, wo: np.ndarray, uv=(0.5, 0.5)) -> np.ndarray:
    import drjit as dr

    si = dr.zeros(mi.SurfaceInteraction3f)
    si.wi = mi.Vector3f(*(float(c) for c in wi))
    si.n = mi.Normal3f(0.0, 0.0, 1.0)
    si.sh_frame = mi.Frame3f(mi.Vector3f(0.0, 0.0, 1.0))
    si.uv = mi.Point2f(float(uv[0]), float(uv[1]))
    v = bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(*(float(c) for c in wo)))
    return np.asarray(v, np.float64).ravel()[:3] / abs(wo[2])  # Mitsuba's eval includes cos(theta_o)


@pytest.mark.parametrize("mat", [
    Material("plastic", (0.6, 0.3, 0.1), roughness=0.5, specular=0.4),
    Material("glossy_bright", (0.95, 0.9, 0.85), roughness=0.2, specular=0.9),  # albedo + specular > 1
    Material("rough_low_spec", (0.5, 0.5, 0.5), roughness=0.9, specular=0.03),
    Material("diffuse", (0.725, 0.71, 0.68), roughness=1.0, specular=0.0),
])
def test_bsdf_equals_model(mat: Material) -> None:
    reference.mitsuba_variant()
    bsdf = mi.load_dict(reference.material_bsdf_dict(mi, mat))
    rng = np.random.default_rng(7)
    for _ in range(24):
        wi, wo = rng.normal(size=3), rng.normal(size=3)
        wi[2], wo[2] = abs(wi[2]) + 0.05, abs(wo[2]) + 0.05  # upper hemisphere, away from exact grazing
        wi, wo = wi / np.linalg.norm(wi), wo / np.linalg.norm(wo)
        want = _model_brdf(mat, wi, wo)
        # float32 evaluation in Mitsuba vs float64 here: 1e-4 relative is ~100 float32 ulps
        np.testing.assert_allclose(_eval(bsdf, wi, wo), want, rtol=1e-4, atol=1e-7)
        # two_sided: the back side (both directions below) sees the same BRDF
        np.testing.assert_allclose(_eval(bsdf, -wi, -wo), want, rtol=1e-4, atol=1e-7)


def test_texture_uv_and_srgb_convention() -> None:
    """End to end: a textured quad under a constant white sky; OBJ v = 1 is the image's top row and 8-bit
    base colour is sRGB-decoded. A lone two-sided quad sees the whole sky: radiance = albedo * L_sky."""
    tex = np.zeros((4, 4, 3), np.uint8)
    tex[:2] = (255, 0, 0)  # top half of the image: red
    tex[2:] = (0, 128, 0)  # bottom half: sRGB 128 green
    mat = Material("tex", (1.0, 1.0, 1.0), base_color_texture=Texture(pixels=tex), roughness=1.0)
    P = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    part = MeshPart(P, np.tile(np.float32([0, 0, 1]), (4, 1)), np.float32([[0, 0], [1, 0], [1, 1], [0, 1]]),
                    np.uint32([[0, 1, 2], [0, 2, 3]]), 0, "quad")
    scene = Scene("texquad", [mat], [part], Camera(eye=(0, 0, 6), target=(0, 0, 0), fov_y_deg=30.0, near=0.1,
                                                    far=20.0), ambient=(1.0, 1.0, 1.0))
    img = reference.render_reference(scene, 16, 16, 256, 0, use_cache=False)
    # the quad covers rows ~3..12; rows 5 / 10 lie between the centres of texel rows 0-1 / 2-3, so bilinear
    # filtering returns pure red / pure green there. 2 % covers the MIS noise of the sky at 256 spp (measured ~0.5 %).
    np.testing.assert_allclose(img[5, 6:10].mean(axis=0), (1.0, 0.0, 0.0), atol=0.02)
    np.testing.assert_allclose(img[10, 6:10].mean(axis=0), (0.0, srgb_to_linear(128 / 255), 0.0), atol=0.02)
    assert img[5, 6:10, 1].max() == 0.0 and img[10, 6:10, 0].max() == 0.0  # no texel of the other half leaks in


def _quad(y: float, half: float, mat: int) -> MeshPart:
    P = np.float32([[-half, y, -half], [half, y, -half], [half, y, half], [-half, y, half]])
    return MeshPart(P, np.tile(np.float32([0, 1, 0]), (4, 1)), np.float32([[0, 0], [1, 0], [1, 1], [0, 1]]),
                    np.uint32([[0, 2, 1], [0, 3, 2]]), mat, f"quad{mat}")


@pytest.mark.parametrize("alpha", [0, 255])
def test_cut_out_texels_pass_shadow_rays(alpha: int) -> None:
    """A sun-lit floor under a masked canopy: fully cut out (alpha 0) the floor is lit as if the canopy were not
    there (needs volpath: path treats cut-outs as solid for shadow rays), opaque it is black (no ambient)."""
    rgba = np.full((4, 4, 4), 255, np.uint8)
    rgba[..., 3] = alpha
    mats = [Material("floor", (0.5, 0.5, 0.5), roughness=1.0),
            Material("canopy", (0.8, 0.8, 0.8), base_color_texture=Texture(pixels=rgba), roughness=1.0)]
    scene = Scene("canopy", mats, [_quad(0.0, 10.0, 0), _quad(1.0, 10.0, 1)],
                  Camera(eye=(0, 0.5, 3), target=(0, 0, 0), fov_y_deg=30.0, near=0.01, far=50.0),
                  sun=SunLight((0.0, 1.0, 0.0), intensity=2.0))
    img, meta = reference.render_reference_info(scene, 16, 16, 16, 0, use_cache=False)
    assert meta["integrator"] == "volpath"
    want = 0.5 * 2.0 / np.pi if alpha == 0 else 0.0  # E * albedo / pi, directional light: no noise
    np.testing.assert_allclose(img[7:9, 7:9], want, atol=1e-4)


@pytest.mark.parametrize("profile", ["isotropic", "cosine", "spot"])
def test_point_light_units(profile: str) -> None:
    """Radiant intensity I straight above a floor point at height 1: E = I, so L = albedo * I / pi for every
    profile on its axis (cosine without an area quad is the tiny-square approximation)."""
    scene = Scene("lamp", [Material("floor", (0.8, 0.8, 0.8), roughness=1.0)], [_quad(0.0, 10.0, 0)],
                  Camera(eye=(2, 3, 0), target=(0, 0, 0), up=(0, 1, 0), fov_y_deg=20.0, near=0.01, far=50.0),
                  point_lights=[PointLight((0.0, 1.0, 0.0), color=(1.0, 0.5, 0.25), intensity=2.0, profile=profile)])
    img = reference.render_reference(scene, 9, 9, 16, 0, use_cache=False)
    # the centre pixel averages a ~0.1-unit patch around the axis: cos^3 (cosine: cos^4) falloff costs 0.6-0.8 % there
    np.testing.assert_allclose(img[4, 4], 0.8 * 2.0 * np.array([1.0, 0.5, 0.25]) / np.pi, rtol=0.015)


# ------------------------------------------------------------------------------------------------ Cornell
def test_cornell_render_is_finite_and_oriented() -> None:
    scene = builtin_scene("cornell")
    img, meta = reference.render_reference_info(scene, 64, 64, 16, 1, use_cache=False)
    assert img.shape == (64, 64, 3) and img.dtype == np.float32
    assert np.isfinite(img).all() and img.min() >= 0.0
    assert meta["integrator"] == "path" and meta["max_depth"] == 3 and meta["variant"] in mi.variants()
    # the red wall is on the left, the green wall on the right (camera looks down +z)
    left, right = img[20:44, 2:6].mean(axis=(0, 1)), img[20:44, -6:-2].mean(axis=(0, 1))
    assert left[0] > 3 * left[1] and right[1] > 1.5 * right[0]
    # pixels wholly on the light quad (rows 8-9 near the top, row 0 = top) show the area light's radiance plus
    # what its 0.78-albedo surface reflects of the lit floor (~1 % of it)
    light = np.asarray((18.387, 13.9873, 6.75357), np.float32)
    on_light = img[8:10, 28:36].reshape(-1, 3)
    assert np.all(on_light >= light * (1 - 1e-6)) and np.all(on_light <= light * 1.03), on_light.max(axis=0)
    assert img[:6].max() < 1.0  # above the light: ceiling and the black outside of the box


def test_cornell_light_is_one_area_emitter() -> None:
    """The light proxy part and the point light's area_quad are the same quad: exactly one emitter."""
    mscene, info = reference.build_mitsuba_scene(builtin_scene("cornell"), 16, 16, 1)
    emitters = mscene.emitters()
    assert len(emitters) == 1 and info["notes"] == []
    assert "AreaLight" in str(emitters[0])


def test_cornell_seed_noise_within_sample_variance() -> None:
    """Two seeds at 64 spp differ by what the per-pixel sample variance predicts, and no more.

    sigma^2_16 per pixel is estimated from 16 independent 16-spp renders; a 64-spp image has variance
    sigma^2_16 / 4, so a - b for two 64-spp images has variance s^2 = sigma^2_16 / 2 per pixel. For
    independent seeds z^2 = (a - b)^2 / s^2 is ~chi^2_1, whose median is 0.455 (measured 0.46-0.49 over 5 seed
    sets). Path-tracing noise is heavy-tailed (light paths near the emitter), so mean-based checks swing by 3x;
    the median is stable, and the tails are bounded separately: measured 0.2-0.4 % of pixel channels beyond
    4 s (Gaussian: 0.006 %), so < 1 % is asserted. Noise figure: median per-pixel relative standard deviation of
    a 64-spp 64x64 Cornell render (bounces=1) is ~8.8 %."""
    scene = builtin_scene("cornell")
    singles = np.stack([reference.render_reference(scene, 64, 64, 16, 1, seed=s, use_cache=False) for s in range(16)])
    var_d = singles.var(axis=0, ddof=1) / 2
    a = reference.render_reference(scene, 64, 64, 64, 1, seed=100, use_cache=False)
    b = reference.render_reference(scene, 64, 64, 64, 1, seed=101, use_cache=False)
    noisy = var_d > 0  # the background and the light's interior have no noise
    assert np.array_equal(a[~noisy], b[~noisy])
    z2 = (a - b)[noisy] ** 2 / var_d[noisy]
    assert 0.35 < float(np.median(z2)) < 0.6, float(np.median(z2))
    assert float(np.mean(z2 > 16)) < 0.01, float(np.mean(z2 > 16))
    mean = singles.mean(axis=0)
    surf = (mean.max(axis=2) < 1.0)[..., None] & (mean > 0.005)  # lit surfaces, not the light itself
    rel = np.sqrt(var_d * 2 / 4)[surf] / mean[surf]
    assert 0.03 < float(np.median(rel)) < 0.15, float(np.median(rel))  # the stated ~8.8 %


def test_cache_hit_returns_identical_array(tmp_path) -> None:
    scene = builtin_scene("cornell")
    img1, m1 = reference.render_reference_info(scene, 32, 32, 8, 1, cache_dir=tmp_path)
    assert not m1["cache_hit"] and (tmp_path / f"{m1['key']}.npy").is_file()
    assert (tmp_path / f"{m1['key']}.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([f"{m1['key']}.npy", f"{m1['key']}.json"])  # no temps
    n = reference.render_count
    t0 = time.perf_counter()
    img2, m2 = reference.render_reference_info(scene, 32, 32, 8, 1, cache_dir=tmp_path)
    assert m2["cache_hit"] and reference.render_count == n  # no Mitsuba render happened
    assert time.perf_counter() - t0 < 2.0  # hashing + np.load only
    np.testing.assert_array_equal(img1, img2)
    # anything that changes the image changes the key
    k = reference.reference_cache_key(scene, 32, 32, 8, 1)
    assert reference.reference_cache_key(scene, 32, 32, 9, 1) != k
    assert reference.reference_cache_key(scene, 32, 32, 8, "many") != k
    assert reference.reference_cache_key(scene, 32, 32, 8, 1, seed=1) != k
    scene.materials[1].base_color = (0.6, 0.065, 0.05)
    assert reference.reference_cache_key(scene, 32, 32, 8, 1) != k


def test_dynamic_object_moves_with_time() -> None:
    scene = builtin_scene("atrium")
    key = reference.reference_cache_key
    assert key(scene, 8, 8, 1, 0, time=0.0) != key(scene, 8, 8, 1, 0, time=1.0)


def test_hdr_roundtrip(tmp_path) -> None:
    img = np.random.default_rng(0).uniform(0, 20, (5, 7, 3)).astype(np.float32)
    for ext in (".npy", ".exr"):
        reference.save_hdr(tmp_path / f"x{ext}", img)
        np.testing.assert_array_equal(reference.load_hdr(tmp_path / f"x{ext}"), img)  # float32 EXR is lossless


# ------------------------------------------------------------------------------------------------ first run
def _libllvm15() -> str:
    found = sorted(glob.glob("/usr/lib/*-linux-gnu/libLLVM-15.so*"))
    if not found:
        pytest.skip("libLLVM-15 not installed (Debian 12's default: apt-get install libllvm15)")
    return found[0]


def test_reference_with_libllvm15_never_aborts(tmp_path) -> None:
    """Dr.Jit aborts (SIGABRT, "LLVM ERROR: Cannot select") when pointed at libLLVM-15; `vbct reference` must
    still give a result (through scalar_rgb) or one clear line, and never die of a signal."""
    env = {**os.environ, "DRJIT_LIBLLVM_PATH": _libllvm15(), "VBCT_CACHE": str(tmp_path / "cache"),
           "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    env.pop("VBCT_MITSUBA_VARIANT", None)
    out = tmp_path / "ref.npy"
    done = subprocess.run([sys.executable, "-m", "vbct.cli", "reference", "--scene", "plane", "--size", "16x12",
                           "--spp", "2", "--no-cache", "--out", str(out)], env=env, capture_output=True, text=True,
                          timeout=600, check=False)
    lines = done.stderr.strip().splitlines()
    assert done.returncode in (0, 2), done.stderr[-2000:]  # never -6 (SIGABRT)
    assert len(lines) <= 1, lines  # at most one line: the fallback warning or the error
    if done.returncode == 0:
        img = np.load(out)
        assert img.shape == (12, 16, 3) and np.isfinite(img).all() and img.mean() > 0
        variant = "scalar_rgb" if lines else "llvm_ad_rgb"
        assert f"({variant}, " in done.stdout
        if lines:
            assert lines[0].startswith("vbct: warning: Mitsuba's llvm_ad_rgb variant does not work")
            # The probe's answer is cached on disk, keyed by the library, for the next process.
            cached = json.loads((tmp_path / "cache" / "mitsuba_probe.json").read_text())
            assert [e["ok"] for k, e in cached.items() if "libLLVM-15" in k] == [False]
    else:
        assert lines[0].startswith("vbct: error: ") and not out.exists()
