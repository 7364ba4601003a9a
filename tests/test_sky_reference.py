"""Sky only (no sun, no lights): the cone tracer's sky against the path-traced reference (Mitsuba 3, the same sky
as a constant emitter or an envmap, 0 bounces: the sky's direct light, which is what the cones' visibility
decides). Region: the floor's centre, |x| < 1, |z| < 2 (inside the canyon, 0.5 m from its walls). Each
reference is two seeds, so its own noise is measured (4 standard errors at most half the tolerance).

Measured (48 x 48, dense 64^3 directional, preset reference, 2 x 128 spp; VCT / reference, R G B):
- open floor, constant sky, 6 cones: 1.0004 (reference standard error 0.09 %; VCT / the exact albedo x L is
  1.000003);
- open floor, gradient, 6 cones: 0.992 / 0.995 / 1.000 (the 6 cone axes' mean of y is 0.670, exact 2/3);
- canyon (walls 0.5 m thick, 3 m tall, 3 m apart), 16 cones: constant 1.010, gradient 1.084 / 1.043 / 1.002
  (standard error 0.36 %). The floor's cones are narrow (the footprint cap, diameter <= height / 3 above the
  surface, makes them ~19 degrees whatever the aperture), so visibility is a quadrature of a few nearly
  binary directions: with 6 cones the canyon gives 0.923 (gradient 0.863 / 0.896 / 0.930, outside 10 %),
  with 32 cones 0.914 (0.876 / 0.897 / 0.919). Walls one voxel thin leak (trilinear samples straddling the
  wall): 1.18-1.30 for 6-32 cones.
"""

from __future__ import annotations

import numpy as np
import pytest
from optional_deps import require_mitsuba
from sky_scenes import canyon, open_floor

from vbct.mitsuba_probe import mitsuba as _mi
from vbct.reference import render_reference
from vbct.reference_sky import sky_emitter_dict
from vbct.renderer import Renderer, RenderSettings
from vbct.report import read_gbuffer
from vbct.scene.sky import Sky

require_mitsuba()  # after the imports: none of them imports Mitsuba itself

SIZE = 48
SPP = 128
CONSTANT = Sky.constant((0.5, 0.6, 0.8))
GRADIENT = Sky.gradient((0.1, 0.2, 0.5), (0.4, 0.4, 0.4))


def test_envmap_is_the_gradient() -> None:
    """The reference's envmap evaluates to Sky.radiance: bilinear rows against a function linear in cos(theta)
    and kinked at the horizon (measured max 1.3e-3 of the largest radiance there, 5e-4 elsewhere); bound 3e-3."""
    mi = _mi()
    sky = Sky.gradient((0.1, 0.2, 0.5), (0.4, 0.4, 0.4), (0.05, 0.05, 0.05))
    em = mi.load_dict(sky_emitter_dict(mi, sky))
    rng = np.random.default_rng(3)
    dirs = rng.normal(size=(64, 3))
    dirs = np.vstack([dirs / np.linalg.norm(dirs, axis=1, keepdims=True), [[0, 1, 0], [0, -1, 0], [1, 0, 0]]])
    for d in dirs:
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(*(float(-c) for c in d))
        got = np.array(em.eval(si), np.float64).ravel()[:3]
        assert np.abs(got - sky.radiance(d)).max() <= 3e-3 * 0.5, (d, got, sky.radiance(d))


def _vct(scene, cones: int, terms: tuple[str, ...], face_model: str = "blend") -> tuple[np.ndarray, np.ndarray]:
    """The image and the floor-centre mask."""
    settings = RenderSettings.create(width=SIZE, height=SIZE, structure="dense", voxels=64, preset="reference",
                                     cones=cones, terms=terms, face_model=face_model)
    with Renderer(scene, settings) as r:
        img = r.render().hdr
        P = read_gbuffer(r, "g_position")
    m = (P[..., 3] > 0) & (np.abs(P[..., 0]) < 1.0) & (np.abs(P[..., 2]) < 2.0) & (np.abs(P[..., 1]) < 0.01)
    assert m.sum() >= 200, f"only {m.sum()} floor pixels: the region no longer matches the camera"
    return img, m


def _compare(scene, cones: int, face_model: str = "blend") -> tuple[np.ndarray, float]:
    """VCT / reference (per channel) over the floor's centre, and the reference's relative standard error. The
    AO term alone: the sky through the cones' visibility without the voxels' (bounced) light, as 0 bounces."""
    img, m = _vct(scene, cones, ("direct", "ao"), face_model)
    ra, rb = (render_reference(scene, SIZE, SIZE, SPP, 0, seed=s) for s in (0, 1))
    ref = (ra[m] + rb[m]).mean(axis=0) / 2
    se = float(np.std(ra[m].sum(axis=1) - rb[m].sum(axis=1)) / 2 / np.sqrt(m.sum()) / ref.sum())
    return img[m].mean(axis=0) / ref, se


@pytest.mark.parametrize(("name", "scene", "cones", "tol", "face_model"), [
    # the 1 %: the floor is open, so only the reference's noise (checked below) and nothing of VCT's
    ("open floor, constant", open_floor(CONSTANT), 6, 0.01, "blend"),
    # 5 %: the 6 cone axes' quadrature of a y-linear sky (0.5 % here) and the reference's noise
    ("open floor, gradient", open_floor(GRADIENT), 6, 0.05, "blend"),
    # 10 %: visibility by 16 cones of a canyon's sky slot (quadrature + cone-footprint occlusion at the wall tops)
    ("canyon, constant", canyon(CONSTANT), 16, 0.10, "blend"),
    ("canyon, gradient", canyon(GRADIENT), 16, 0.10, "blend"),
    # --face-model extinction (the blend's faces read as per-axis extinction): measured 0.966 (gradient
    # 1.038 / 0.999 / 0.959); --face-model mean measures 0.46, which is why it is not listed
    ("canyon, constant, extinction", canyon(CONSTANT), 16, 0.10, "extinction"),
])
def test_sky_irradiance_matches_reference(name: str, scene, cones: int, tol: float, face_model: str) -> None:
    ratio, se = _compare(scene, cones, face_model)
    # The reference's noise may take at most half the tolerance (4 sigma), so the rest is VCT's own.
    assert 4.0 * se <= tol / 2, f"{name}: reference too noisy (relative standard error {se:.4f})"
    assert np.all(np.abs(ratio - 1.0) <= tol), f"{name}: VCT / reference {np.round(ratio, 4)} (tolerance {tol:.0%})"


def test_sky_light_bounces_off_the_canyon_walls() -> None:
    """The sky injected into the walls' voxels (with its visibility) reaches the floor as one bounce: VCT's
    bounce (all terms minus the AO term alone) against the reference's (1 bounce minus 0 bounces). Measured
    0.39 (constant sky, 16 cones, dense 64^3); the injected wall radiance itself matches a ray-cast of the same
    24 sky directions within 0.5 %, so the shortfall is the cones' gather of voxel light (Cornell: 0.58, issue
    13). Bounds 0.25-1.2: without sky injection the bounce is 0."""
    scene = canyon(CONSTANT)
    full, m = _vct(scene, 16, ("direct", "diffuse", "specular", "ao"))
    sky_only, _ = _vct(scene, 16, ("direct", "ao"))
    r0, r1 = (render_reference(scene, SIZE, SIZE, 2 * SPP, b) for b in (0, 1))
    ratio = float((full - sky_only)[m].mean() / (r1 - r0)[m].mean())
    assert 0.25 <= ratio <= 1.2, ratio
