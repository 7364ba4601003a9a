"""The rasterizer against the path-traced reference (Mitsuba 3), before and after GI.

1. Direct light only must agree with the 0-bounce reference: this checks units, camera and lights before
   any indirect light is judged. Region means over surfaces no blocker shadows (shadow edges differ: the
   rasterizer's Cornell light is a cosine point light with hard shadows, the reference's is the real
   130 x 105 mm area light) and away from the light itself.
2. With the dense structure, VCT's indirect term must be closer to the reference's (1 bounce minus 0
   bounces) than the best constant ambient a structure-free renderer can fit: otherwise the voxels buy
   nothing over a constant.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from optional_deps import require_mitsuba

from vbct.metrics import fit_constant_ambient, indirect_error
from vbct.reference import render_reference
from vbct.renderer import Renderer, RenderSettings
from vbct.report import read_gbuffer, surface_mask
from vbct.scene.builtin import CORNELL_LIGHT_QUAD, cornell, plane

require_mitsuba()  # after the imports: none of them imports Mitsuba itself

SIZE = 64
SPP = 64  # direct-only checks: two seeds of 64 spp, ~0.3 s each at 64x64


def _direct_only(scene, size: int = SIZE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Direct-only image through the full VCT pipeline (dense structure present, terms = direct), plus the
    G-buffer world positions and shading normals of the same frame."""
    settings = RenderSettings.create(width=size, height=size, structure="dense", voxels=32, terms=("direct",))
    with Renderer(scene, settings) as r:
        img = r.render().hdr
        return img, read_gbuffer(r, "g_position"), read_gbuffer(r, "g_normal")


def _two_seeds(scene, spp: int = SPP) -> tuple[np.ndarray, np.ndarray]:
    return (render_reference(scene, SIZE, SIZE, spp, 0, seed=0), render_reference(scene, SIZE, SIZE, spp, 0, seed=1))


def _mean_and_se(ra: np.ndarray, rb: np.ndarray, m: np.ndarray) -> tuple[float, float]:
    """Region mean of the two-seed average (summed over RGB) and its standard error: per pixel the two seeds
    differ by noise of variance 2 s^2, the average has s^2 / 2, so SE = std(a - b) / 2 / sqrt(pixels)."""
    a, b = ra[m].sum(axis=1), rb[m].sum(axis=1)
    return float((a + b).mean() / 2), float(np.std(a - b) / 2 / np.sqrt(m.sum()))


def _point_over_area(pos: np.ndarray, nrm: np.ndarray) -> float:
    """sum of point-light irradiance / sum of area-light irradiance over the region's surface points,
    unoccluded: the rasterizer's cosine point light (I = L A cos) at the quad's centre, 1 mm lower, against
    the reference's 130 x 105 mm quad (midpoint rule, 26 x 21 cells; both with the same radiance L)."""
    q = np.asarray(CORNELL_LIGHT_QUAD, np.float64)
    lo, hi = q.min(axis=0), q.max(axis=0)
    nu, nv = 26, 21
    u = lo[0] + (hi[0] - lo[0]) * (np.arange(nu) + 0.5) / nu
    v = lo[2] + (hi[2] - lo[2]) * (np.arange(nv) + 0.5) / nv
    su, sv = np.meshgrid(u, v, indexing="ij")
    pts = np.stack([su.ravel(), np.full(su.size, q[0, 1]), sv.ravel()], axis=1)
    area = (hi[0] - lo[0]) * (hi[2] - lo[2])
    p, n = pos.astype(np.float64), nrm.astype(np.float64)

    def irradiance(light: np.ndarray, weight: float) -> np.ndarray:
        d = light[None] - p[:, None]
        r2 = (d * d).sum(-1)
        dn = d / np.sqrt(r2)[..., None]
        cos_s = np.clip((dn * n[:, None]).sum(-1), 0, None)
        cos_l = np.clip(dn[..., 1], 0, None)  # the light faces down (-y): cos at the light = dir.y
        return (cos_s * cos_l / r2).sum(axis=1) * weight

    e_area = irradiance(pts, area / len(pts))
    point = np.array([[278.0, q[0, 1] - 0.9, 279.5]])  # builtin: 548.8 - 1 mm; the quad sits at 548.7
    e_point = irradiance(point, area)
    return float(e_point.sum() / e_area.sum())


# Cornell regions in world millimetres (see vbct/scene/builtin.py): nothing between them and the whole light
# (walls above both blocks' tops, 330 mm; the front floor strip in front of both blocks' shadows), 20 mm
# away from corners.
CORNELL_REGIONS = {
    "floor": lambda x, y, z, n: (n[..., 1] > 0.99) & (y < 1) & (x > 300) & (x < 530) & (z > 10) & (z < 100),
    "back wall": lambda x, y, z, n: (n[..., 2] < -0.99) & (z > 555) & (y > 360) & (y < 530) & (x > 20) & (x < 530),
    "red wall": lambda x, y, z, n: (n[..., 0] < -0.99) & (x > 540) & (y > 360) & (y < 530) & (z > 20) & (z < 540),
    "green wall": lambda x, y, z, n: (n[..., 0] > 0.99) & (x < 1) & (y > 360) & (y < 530) & (z > 20) & (z < 540),
}
# Allowance beyond the reference noise, for what the two renderers legitimately do differently on unshadowed
# surfaces: the reference box-filters each pixel, the rasterizer samples its centre (on the grazing floor strip
# ~1%), 8-bit G-buffer albedo (< 0.3% on the channels that carry the sum). Measured: <= 0.9% (floor),
# <= 0.6% (walls).
MODEL_ALLOWANCE = 0.02


def test_cornell_direct_only_matches_zero_bounce_reference() -> None:
    """The cosine point proxy against the real area light, corrected by the unoccluded point/area ratio (the
    area light itself: tests/test_area_light.py)."""
    scene = cornell("point")
    img, P, N = _direct_only(scene)
    ra, rb = _two_seeds(scene)
    x, y, z = P[..., 0], P[..., 1], P[..., 2]
    surf = P[..., 3] > 0
    for name, region in CORNELL_REGIONS.items():
        m = surf & region(x, y, z, N[..., :3])
        assert m.sum() >= 40, f"{name}: only {m.sum()} pixels; the region no longer matches the camera"
        ref, se = _mean_and_se(ra, rb, m)
        expected = ref * _point_over_area(P[m][:, :3], N[m][:, :3])  # what a point light gives here
        got = float(img[m].sum(axis=1).mean())
        tol = 4.0 * se / ref + MODEL_ALLOWANCE  # 4 sigma of the reference mean + the model allowance
        assert abs(got / expected - 1.0) <= tol, (
            f"{name}: rasterizer {got:.5f} vs reference {ref:.5f} x point/area {expected / ref:.4f} = {expected:.5f}"
            f" ({got / expected - 1:+.2%}, tolerance {tol:.2%})")


@pytest.mark.parametrize("ambient", [0.0, 0.1])
def test_plane_direct_only_matches_zero_bounce_reference(ambient: float) -> None:
    """Sun only (then sun + constant sky) on a white plane: exact radiance 0.8 / pi * 3 (+ 0.8 * ambient)."""
    scene = dataclasses.replace(plane(), ambient=(ambient,) * 3)
    img, P, _ = _direct_only(scene)
    ra, rb = _two_seeds(scene)
    m = (P[..., 3] > 0) & (np.abs(P[..., 0]) < 4) & (np.abs(P[..., 2]) < 4)  # 1 m inside the plane's edges
    ref, se = _mean_and_se(ra, rb, m)
    exact = 3 * (0.8 / np.pi * 3.0 + 0.8 * ambient)  # summed over RGB
    got = float(img[m].sum(axis=1).mean())
    # A directional light on a uniform plane is noise-free in the reference (se = 0 without a sky); 0.1%
    # covers float32 rounding (measured < 1e-5). The sky is Monte Carlo sampled: + 4 sigma.
    tol = 1e-3 + 4.0 * se / ref
    assert abs(got / exact - 1.0) <= tol, f"rasterizer {got:.6f} vs exact {exact:.6f}"
    assert abs(ref / exact - 1.0) <= tol, f"reference {ref:.6f} vs exact {exact:.6f}"


# The dense structure with its 6-direction anisotropic mips (64x64, spp 256, 64^3, 6 cones of 60 deg):
# indirect-term RMSE 0.0098 vs fitted constant ambient 0.0159 (direct only 0.0258); its indirect mean is
# within 17% of the reference's. The isotropic mips (the oracle filter) lose a thin wall's opacity as 2^-lod
# at coarse levels, so long cones pick up too little: RMSE 0.0146 at 32^3 but 0.0188 at 64^3 -- worse than
# the constant -- which the report shows side by side (bench/results/report_cornell).
def test_dense_vct_indirect_beats_constant_ambient_on_cornell() -> None:
    scene = cornell()
    spp = 256
    ref0 = render_reference(scene, SIZE, SIZE, spp, 0)
    ref1 = render_reference(scene, SIZE, SIZE, spp, 1)
    settings = RenderSettings.create(width=SIZE, height=SIZE, structure="dense", voxels=64, cones=6, anisotropic=True)
    with Renderer(scene, settings) as r:
        vct = r.render().hdr
        r.configure(terms=("direct", "ao"))  # same renderer, bounce terms off (Cornell has no sky for AO)
        direct = r.render().hdr
        r.configure(view="albedo")
        albedo = r.render().hdr
        surfaces = surface_mask(read_gbuffer(r, "g_emission"))
    c = fit_constant_ambient(ref1, direct, albedo, surfaces)  # least squares: the best constant there is
    ambient = direct + albedo * c
    err_vct = indirect_error(vct, direct, ref1, ref0)
    err_ambient = indirect_error(ambient, direct, ref1, ref0)
    err_direct = indirect_error(direct, direct, ref1, ref0)
    assert err_ambient < err_direct  # sanity: the fitted ambient helps at all
    # Both errors contain the same reference noise (1 bounce minus 0 bounces, same seed), so the comparison
    # needs no extra margin: VCT must simply be better.
    assert err_vct < err_ambient, (f"indirect-term RMSE: VCT {err_vct:.5f}, constant ambient {err_ambient:.5f} "
                                   f"(c = {np.round(c, 4).tolist()}), direct only {err_direct:.5f}")
