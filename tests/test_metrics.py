"""Image metrics and the project tone map (vbct/metrics.py)."""

from __future__ import annotations

import numpy as np
import pytest

from vbct import metrics


def _missing(mod: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(mod) is None


needs_flip_ssim = pytest.mark.skipif(
    _missing("flip_evaluator") or _missing("skimage"),
    reason="flip-evaluator / scikit-image not installed (pip install 'vbct[reference]')")


def _scene_like(h: int = 96, w: int = 96) -> np.ndarray:
    """A structured HDR test image: checker + gradient + a bright spot, values ~0.02..4."""
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    checker = ((x // 8 + y // 8) % 2) * 0.6 + 0.1
    grad = x / w
    spot = 4.0 * np.exp(-((x - 0.7 * w) ** 2 + (y - 0.3 * h) ** 2) / 30.0)
    img = np.stack([checker + 0.3 * grad + spot, checker * 0.7 + spot, 0.2 * grad + 0.05 + spot], axis=2)
    return img.astype(np.float32)


def _gauss_blur(img: np.ndarray, sigma: float) -> np.ndarray:
    r = int(3 * sigma)
    k = np.exp(-np.arange(-r, r + 1) ** 2 / (2 * sigma**2))
    k /= k.sum()
    pad = np.pad(img, ((r, r), (r, r), (0, 0)), mode="edge")
    tmp = np.apply_along_axis(lambda v: np.convolve(v, k, mode="valid"), 0, pad)
    return np.apply_along_axis(lambda v: np.convolve(v, k, mode="valid"), 1, tmp).astype(np.float32)


@needs_flip_ssim
def test_identical_images_are_perfect() -> None:
    a = _scene_like()
    assert metrics.rmse(a, a) == 0.0
    assert metrics.flip_ldr(a, a)[0] == pytest.approx(0.0, abs=1e-7)  # FLIP of identical inputs is exactly 0
    assert metrics.flip_hdr(a, a)[0] == pytest.approx(0.0, abs=1e-7)
    assert metrics.ssim(a, a) == pytest.approx(1.0, abs=1e-9)
    err = metrics.flip_ldr(a, a)[1]
    assert err.shape == a.shape[:2] and err.dtype == np.float32


@needs_flip_ssim
def test_blur_scores_worse_than_slight_noise() -> None:
    a = _scene_like()
    rng = np.random.default_rng(0)
    noisy = np.maximum(a + rng.normal(0.0, 0.004, a.shape).astype(np.float32), 0.0)  # ~1% of mid grey
    blurred = _gauss_blur(a, 2.0)
    # A sigma-2 blur smears every checker edge; 0.4 %-of-range noise is near invisible: both FLIPs and SSIM must
    # rank the blur as clearly worse (by a margin, not just a sign).
    f_noise, f_blur = metrics.flip_ldr(noisy, a)[0], metrics.flip_ldr(blurred, a)[0]
    assert f_blur > 2 * f_noise, (f_blur, f_noise)
    h_noise, h_blur = metrics.flip_hdr(noisy, a)[0], metrics.flip_hdr(blurred, a)[0]
    assert h_blur > 2 * h_noise, (h_blur, h_noise)
    s_noise, s_blur = metrics.ssim(noisy, a), metrics.ssim(blurred, a)
    assert s_blur < s_noise - 0.05, (s_blur, s_noise)
    assert 0.0 < metrics.rmse(noisy, a) < metrics.rmse(blurred, a)


@needs_flip_ssim
@pytest.mark.parametrize("fn", [metrics.rmse, metrics.ssim, lambda t, r: metrics.flip_ldr(t, r)[0],
                                lambda t, r: metrics.flip_hdr(t, r)[0]])
def test_non_finite_input_raises(fn) -> None:
    a = _scene_like(32, 32)
    b = a.copy()
    b[3, 5, 1] = np.nan
    b[20, 7, 0] = np.inf
    with pytest.raises(ValueError, match=r"2 non-finite pixel\(s\) \(1 NaN, 1 Inf only\).*row 3, col 5"):
        fn(b, a)
    with pytest.raises(ValueError, match="non-finite"):
        fn(a, b)


def test_tonemap_is_the_documented_curve() -> None:
    x = np.array([[[0.0, 0.18, 1.0], [4.0, 100.0, 1e6]]], np.float32)
    v = x.astype(np.float64) * 0.6
    aces = np.clip(v * (2.51 * v + 0.03) / (v * (2.43 * v + 0.59) + 0.14), 0, 1)
    srgb = np.where(aces <= 0.0031308, 12.92 * aces, 1.055 * aces ** (1 / 2.4) - 0.055)
    np.testing.assert_allclose(metrics.tonemap(x), srgb, atol=1e-6)  # float32 output
    np.testing.assert_allclose(metrics.tonemap(x, exposure=2.0), metrics.tonemap(2 * x), atol=1e-6)
    ramp = metrics.tonemap(np.linspace(0, 50, 200, dtype=np.float32).reshape(1, -1, 1))
    ramp = ramp.ravel()
    # Rising until the ACES fit's clip to white (reached: 2.51 / 2.43 > 1 for large values), then flat at 1.
    assert ramp.min() == 0.0 and ramp.max() == 1.0 and np.all(np.diff(ramp) >= 0)
    assert np.all(np.diff(ramp[ramp < 1.0]) > 0)
    s8 = metrics.to_srgb8(x)
    assert s8.dtype == np.uint8 and s8.shape == (1, 2, 3) and s8[0, 1, 2] == 255
    with pytest.raises(ValueError, match="non-finite"):
        metrics.tonemap(np.full((2, 2, 3), np.nan))


def test_constant_ambient_fit_recovers_known_constant() -> None:
    rng = np.random.default_rng(3)
    h, w = 48, 64
    direct = rng.uniform(0, 2, (h, w, 3)).astype(np.float32)
    albedo = rng.uniform(0.05, 0.9, (h, w, 3)).astype(np.float32)
    c_true = np.array([0.12, 0.2, 0.05])
    noise = rng.normal(0, 0.01, (h, w, 3))
    ref = (direct + albedo * c_true + noise).astype(np.float32)
    c = metrics.fit_constant_ambient(ref, direct, albedo)
    # least squares over 3072 pixels with noise sigma 0.01: standard error ~0.01/sqrt(sum albedo^2) ~ 3e-4
    np.testing.assert_allclose(c, c_true, atol=2e-3)
    base = metrics.baseline_images(direct, albedo, ref)
    assert set(base) == {"direct_only", "direct_plus_ambient"}
    assert metrics.rmse(base["direct_plus_ambient"], ref) < 0.5 * metrics.rmse(base["direct_only"], ref)
    np.testing.assert_array_equal(base["direct_only"], direct)


def test_indirect_error_isolates_the_indirect_term() -> None:
    a = _scene_like(32, 32)
    ind = 0.1 * a
    # same indirect term on different direct images: zero error
    assert metrics.indirect_error(a + ind, a, 2 * a + ind, 2 * a) == pytest.approx(0.0, abs=1e-6)
    # the test's indirect is twice the reference's: error = rmse(ind)
    assert metrics.indirect_error(a + 2 * ind, a, a + ind, a) == pytest.approx(metrics.rmse(ind, 0 * ind), rel=1e-5)
