"""Image metrics and THE project tone map.

Tone map (used for every PNG the project writes and for every LDR metric), exactly:

    x   = max(hdr, 0) * exposure * 0.6                                  # linear radiance, per channel
    y   = clamp(x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14), 0, 1)   # ACES filmic fit (Narkowicz 2015)
    out = sRGB OETF(y): 12.92 y if y <= 0.0031308 else 1.055 y^(1/2.4) - 0.055

The 0.6 pre-scale is the one HDR-FLIP's own "ACES" tone mapper applies, so ``flip_ldr`` (our curve) and
``flip_hdr`` (FLIP's exposure sweep of the same curve) judge the same look. Applied per channel (hue shifts
at saturation, as usual for this fit). NaN/Inf never pass silently: every public function raises
ValueError naming how many pixels are bad and where.

Metrics:
- ``rmse``: root-mean-square error in linear radiance over all pixels and channels.
- ``flip_ldr``: NVIDIA FLIP (flip-evaluator) on the tone-mapped sRGB images (default 67 pixels per degree).
- ``flip_hdr``: HDR-FLIP on the linear images (negative values clamped to 0, FLIP requires >= 0), with the
  ACES tone mapper and FLIP's automatic exposure range.
- ``ssim``: scikit-image SSIM on the tone-mapped sRGB-encoded images, per channel (channel_axis=-1,
  data_range=1, default 7x7 uniform window), averaged over channels: the structure a viewer sees.
- ``indirect_error``: RMSE of the indirect term alone: (with GI - without GI) of the test vs the reference.
- ``fit_constant_ambient`` / ``baseline_images``: the "no GI" baselines a GI method must beat.
"""

from __future__ import annotations

import numpy as np

ACES_PRESCALE = 0.6  # matches HDR-FLIP's ACES tone mapper


def check_finite(img: np.ndarray, name: str = "image") -> np.ndarray:
    """Return ``img`` as a float array; raise ValueError naming the count and location of NaN/Inf pixels."""
    a = np.asarray(img)
    if not np.issubdtype(a.dtype, np.number):
        raise ValueError(f"{name}: expected a numeric image, got dtype {a.dtype}")
    a = a.astype(np.float32, copy=False) if a.dtype != np.float64 else a
    bad = ~np.isfinite(a)
    if bad.any():
        pix = bad.reshape(a.shape[0], a.shape[1], -1).any(axis=2) if a.ndim >= 2 else bad.reshape(1, -1)
        rows, cols = np.nonzero(pix)
        n_nan = int(np.isnan(a).reshape(pix.shape[0], pix.shape[1], -1).any(axis=2).sum()) if a.ndim >= 2 else 0
        raise ValueError(
            f"{name}: {rows.size} non-finite pixel(s) ({n_nan} NaN, {rows.size - n_nan} Inf only) of {pix.size}; "
            f"first at row {rows[0]}, col {cols[0]}; rows {rows.min()}..{rows.max()}, cols {cols.min()}..{cols.max()}")
    return a


def _pair(test: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = check_finite(test, "test image")
    r = check_finite(ref, "reference image")
    if t.shape != r.shape:
        raise ValueError(f"test image shape {t.shape} differs from reference shape {r.shape}")
    if t.ndim != 3 or t.shape[2] != 3:
        raise ValueError(f"expected (H, W, 3) images, got {t.shape}")
    return t, r


def linear_to_srgb(y: np.ndarray) -> np.ndarray:
    y = np.clip(y, 0.0, 1.0)
    return np.where(y <= 0.0031308, 12.92 * y, 1.055 * np.power(y, 1.0 / 2.4) - 0.055)


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, np.power((c + 0.055) / 1.055, 2.4))


def tonemap(hdr: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """THE project tone map (see module docstring): exposure, ACES fit, sRGB encoding. float32 in [0, 1]."""
    a = check_finite(hdr, "HDR image").astype(np.float64)
    x = np.maximum(a, 0.0) * (float(exposure) * ACES_PRESCALE)
    y = np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)
    return linear_to_srgb(y).astype(np.float32)


def to_srgb8(hdr: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """Tone-mapped 8-bit image (H, W, 3) uint8 for PNG output."""
    ldr = tonemap(hdr, exposure)
    if ldr.ndim == 2:
        ldr = np.repeat(ldr[:, :, None], 3, axis=2)
    return np.round(ldr[..., :3] * 255.0).astype(np.uint8)


def rmse(test: np.ndarray, ref: np.ndarray) -> float:
    """Root-mean-square error in linear radiance (all pixels and channels)."""
    t, r = _pair(test, ref)
    return float(np.sqrt(np.mean((t.astype(np.float64) - r.astype(np.float64)) ** 2)))


def flip_ldr(test: np.ndarray, ref: np.ndarray, exposure: float = 1.0) -> tuple[float, np.ndarray]:
    """FLIP of the tone-mapped images: (mean error in [0, 1], per-pixel error map (H, W) float32)."""
    import flip_evaluator as flip

    t, r = _pair(test, ref)
    err, mean, _ = flip.evaluate(np.ascontiguousarray(tonemap(r, exposure)), np.ascontiguousarray(tonemap(t, exposure)),
                                 "LDR", inputsRGB=True, applyMagma=False, computeMeanError=True)
    return float(mean), np.asarray(err, np.float32).reshape(t.shape[:2])


def flip_hdr(test: np.ndarray, ref: np.ndarray) -> tuple[float, np.ndarray]:
    """HDR-FLIP of the linear images (ACES tone mapper, automatic exposures): (mean, error map (H, W))."""
    import flip_evaluator as flip

    t, r = _pair(test, ref)
    t = np.ascontiguousarray(np.maximum(t, 0.0).astype(np.float32))
    r = np.ascontiguousarray(np.maximum(r, 0.0).astype(np.float32))
    err, mean, _ = flip.evaluate(r, t, "HDR", inputsRGB=False, applyMagma=False, computeMeanError=True,
                                 parameters={"tonemapper": "ACES"})
    return float(mean), np.asarray(err, np.float32).reshape(t.shape[:2])


def ssim(test: np.ndarray, ref: np.ndarray, exposure: float = 1.0) -> float:
    """SSIM of the tone-mapped sRGB images, per channel, averaged (1 = identical)."""
    from skimage.metrics import structural_similarity

    t, r = _pair(test, ref)
    if min(t.shape[:2]) < 7:
        raise ValueError(f"SSIM needs images of at least 7x7 pixels, got {t.shape[1]}x{t.shape[0]}")
    return float(structural_similarity(tonemap(t, exposure), tonemap(r, exposure), channel_axis=-1, data_range=1.0))


def indirect_error(vct_with: np.ndarray, vct_without: np.ndarray, ref_with: np.ndarray,
                   ref_without: np.ndarray) -> float:
    """RMSE (linear) of the indirect term alone: (vct_with - vct_without) vs (ref_with - ref_without)."""
    a = check_finite(vct_with, "vct_with").astype(np.float64) - check_finite(vct_without, "vct_without")
    b = check_finite(ref_with, "ref_with").astype(np.float64) - check_finite(ref_without, "ref_without")
    return rmse(a, b)


def fit_constant_ambient(ref: np.ndarray, direct: np.ndarray, albedo: np.ndarray,
                         mask: np.ndarray | None = None) -> np.ndarray:
    """Least-squares constant ambient radiance c (per channel) so that direct + albedo * c best matches ref.

    A Lambertian surface under constant incident radiance c reflects albedo * c, so c is in radiance units.
    ``mask`` (H, W) bool restricts the fit (e.g. to surface pixels). Returns c, shape (3,), float64, >= 0.
    """
    d, r = _pair(direct, ref)
    alb = check_finite(albedo, "albedo").astype(np.float64)
    if alb.ndim == 2:
        alb = alb[:, :, None]
    alb = np.broadcast_to(alb, r.shape)
    m = np.ones(r.shape[:2], bool) if mask is None else np.asarray(mask, bool)
    resid = (r.astype(np.float64) - d.astype(np.float64))[m]  # what the ambient term must explain
    a = alb[m]
    den = np.sum(a * a, axis=0)
    c = np.where(den > 0, np.sum(a * resid, axis=0) / np.where(den > 0, den, 1.0), 0.0)
    return np.maximum(c, 0.0)  # a negative ambient is not a light


def baseline_images(direct: np.ndarray, albedo: np.ndarray, ref: np.ndarray) -> dict[str, np.ndarray]:
    """The baselines a GI method must beat: direct light only, and direct + the best constant ambient."""
    d = check_finite(direct, "direct").astype(np.float32)
    c = fit_constant_ambient(ref, d, albedo)
    alb = np.asarray(albedo, np.float64)
    if alb.ndim == 2:
        alb = alb[:, :, None]
    return {"direct_only": d, "direct_plus_ambient": (d + alb * c).astype(np.float32)}
