"""Convergence and grid phase of the cone tracer's indirect diffuse term (issue 11, item 5), measured against
the one-bounce path-traced reference (Mitsuba 3: 1 bounce minus 0 bounces).

- **Mean ratio**: the VCT indirect term's mean over surface pixels (emitters excluded) over the reference's.
- **RMSE vs ambient**: the indirect term's RMSE over the same pixels, over that of the best constant ambient a
  structure-free renderer can fit (albedo * c, c least squares against the reference: vbct.metrics).
- **Grid phase**: the same scene against the lattice moved by a fraction of a voxel (``lattice_offset``): the
  RMSE of the indirect term's change over its mean.

Used by bench/convergence.py, tests/test_convergence.py and the studies of ``vbct report``
(vbct/report_studies.py); nothing here writes files.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vbct.metrics import check_finite, fit_constant_ambient

TERMS_WITH = ("direct", "diffuse")  # the bounce alone: no specular cone, no AO (the Cornell box has no sky)
TERMS_WITHOUT = ("direct",)


@dataclass
class Reference:
    """The reference's indirect term and what the ambient fit needs, at one image size."""

    indirect: np.ndarray  # (H, W, 3) float64: N bounces minus 0 bounces (N = 1 unless asked)
    b0: np.ndarray
    albedo: np.ndarray  # the rasterizer's albedo view (linear)
    surfaces: np.ndarray  # (H, W) bool: non-emitter pixels
    direct: np.ndarray  # the rasterizer's direct-only image

    def ambient_rmse(self) -> float:
        """RMSE of the best constant ambient's indirect term (albedo * c) over the surfaces."""
        c = fit_constant_ambient(self.b0 + self.indirect, self.direct, self.albedo, self.surfaces)
        return masked_rmse(self.albedo.astype(np.float64) * c, self.indirect, self.surfaces)


def clipmap_extent(scene: Any) -> float:
    """The finest clipmap level's extent that holds the whole box around the camera (the window is centred
    on the eye, snapped): twice the largest axis distance from the eye to the box, plus 5 %."""
    lo, hi = scene.bounds()
    eye = np.asarray(scene.camera.eye, np.float64)
    reach = np.maximum(np.abs(lo - eye), np.abs(hi - eye)).max()
    return float(2.0 * reach * 1.05)


def masked_rmse(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    d = (np.asarray(a, np.float64) - np.asarray(b, np.float64))[mask]
    return float(np.sqrt(np.mean(d * d)))


def raster(scene: Any, size: int, gpu: Any = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rasterizer's direct-only image, albedo and non-emitter mask (H, W) at the scene's pose (a renderer
    without a structure): what the ambient fit and the surface masks need, no path tracer involved."""
    from vbct.renderer import Renderer, RenderSettings
    from vbct.report_pixels import read_gbuffer, surface_mask

    settings = RenderSettings.create(width=size, height=size, structure="none", terms=TERMS_WITHOUT)
    with Renderer(scene, settings, gpu=gpu) as r:
        direct = check_finite(r.render().hdr, "direct").astype(np.float64)
        r.configure(view="albedo")
        albedo = r.render().hdr.astype(np.float64)
        surfaces = surface_mask(read_gbuffer(r, "g_emission"))
    return direct, albedo, surfaces


def reference(scene: Any, size: int, spp: int, gpu: Any = None, bounces: int = 1, cache_dir: Path | None = None,
              use_cache: bool = True) -> Reference:
    """Mitsuba's 0- and ``bounces``-bounce images (cached by vbct.reference in ``cache_dir``; max_depth bounces
    + 2) and the rasterizer's albedo, direct image and emitter mask at the same pose (:func:`raster`)."""
    from vbct.reference import render_reference

    cache = {"cache_dir": cache_dir, "use_cache": use_cache}
    b0 = render_reference(scene, size, size, spp, 0, **cache).astype(np.float64)
    b1 = render_reference(scene, size, size, spp, bounces, **cache).astype(np.float64)
    direct, albedo, surfaces = raster(scene, size, gpu)
    return Reference(b1 - b0, b0, albedo, surfaces, direct)


def vct_indirect(scene: Any, size: int, gpu: Any = None, frames: int | None = None, **settings: Any) -> np.ndarray:
    """The cone tracer's indirect term: the image with the diffuse bounce minus the same renderer's direct-only
    image (float64, (H, W, 3), row 0 at the top like the reference), after ``frames`` frames (default: one, or
    with --bounces many the frames its bounces take to converge, vbct.structures.bounces.settle_frames)."""
    from vbct.renderer import Renderer, RenderSettings
    from vbct.structures.bounces import settle_frames

    s = RenderSettings.create(width=size, height=size, terms=TERMS_WITH, **settings)
    with Renderer(scene, s, gpu=gpu) as r:
        for _ in range((frames or settle_frames(s.bounces)) - 1):
            r.render()
        with_bounce = check_finite(r.render().hdr, "vct").astype(np.float64)
        r.configure(terms=TERMS_WITHOUT)
        without = check_finite(r.render().hdr, "vct direct").astype(np.float64)
    return with_bounce - without


@dataclass
class Measure:
    mean_ratio: float  # VCT indirect mean / reference indirect mean (surfaces)
    rmse: float  # VCT indirect RMSE against the reference (surfaces)
    rmse_over_ambient: float  # rmse / the best constant ambient's

    def as_dict(self) -> dict[str, float]:
        return {"mean_ratio": self.mean_ratio, "rmse": self.rmse, "rmse_over_ambient": self.rmse_over_ambient}


def measure(indirect: np.ndarray, ref: Reference) -> Measure:
    m = ref.surfaces
    mean_ratio = float(indirect[m].sum(axis=-1).mean() / ref.indirect[m].sum(axis=-1).mean())
    err = masked_rmse(indirect, ref.indirect, m)
    return Measure(mean_ratio, err, err / ref.ambient_rmse())


def phase_change(base: np.ndarray, shifted: np.ndarray, mask: np.ndarray) -> float:
    """RMSE of the indirect term's change under a lattice shift, over the unshifted term's mean (surfaces)."""
    return masked_rmse(shifted, base, mask) / float(np.abs(base[mask]).mean())
