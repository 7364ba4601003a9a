"""The path-traced reference's material (vbct.reference.material_bsdf_dict: Mitsuba's blendbsdf of diffuse and
roughconductor 'none') against the same float64 model as the GLSL (tests/test_brdf.py), evaluated by Mitsuba
itself: the reference and the rasterizer shade with one BRDF, to fp32."""

from __future__ import annotations

import math

import numpy as np
from optional_deps import require_mitsuba
from test_brdf import brdf_model, sample_grid, tolerance

from vbct.reference import _mi, material_bsdf_dict
from vbct.scene.model import Material

require_mitsuba()  # after the imports: none of them imports Mitsuba itself

ALBEDO = (0.3, 0.5, 0.7)


def mitsuba_brdf(material: Material, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
    """f(wi, wo) of the material's Mitsuba BSDF in the local frame (n = +z): eval() returns f cos(theta_o)."""
    mi = _mi()
    bsdf = mi.load_dict(material_bsdf_dict(mi, material))
    m = len(wi)
    vec = lambda a: mi.Vector3f(*(np.ascontiguousarray(a[:, k], np.float32) for k in range(3)))  # noqa: E731
    si = mi.SurfaceInteraction3f()
    si.wi = vec(wi)
    si.uv = mi.Point2f(np.full(m, 0.5, np.float32), np.full(m, 0.5, np.float32))
    si.sh_frame = mi.Frame3f(vec(np.tile([0.0, 0.0, 1.0], (m, 1))))
    si.n = si.sh_frame.n
    value = np.array(bsdf.eval(mi.BSDFContext(), si, vec(wo)), np.float64).reshape(3, m).T
    return value / wo[:, 2:3]


def test_reference_bsdf_is_the_model() -> None:
    """Every (roughness, specular) of the grid, both directions above the surface (the reference's
    twosided wrapper shades the back face where the rasterizer's caller clamps the cosine instead), 3276
    samples. Measured worst relative difference 4.4e-7 (at most 8 % of the bound); bound tolerance() of
    test_brdf (64 eps + 16 eps / a^2 on the lobe: both sides are fp32 evaluations)."""
    g = sample_grid(rotate=False)
    above = (g["wi"][:, 2] > 0) & (g["wo"][:, 2] > 0)
    checked = 0
    for roughness in np.unique(g["roughness"]):
        for specular in np.unique(g["specular"]):
            sel = above & (g["roughness"] == roughness) & (g["specular"] == specular)
            if not sel.any():
                continue
            mat = Material("m", ALBEDO, roughness=float(roughness), specular=float(specular))
            got = mitsuba_brdf(mat, g["wi"][sel], g["wo"][sel])
            n = np.tile([0.0, 0.0, 1.0], (int(sel.sum()), 1))
            albedo = np.tile(np.asarray(ALBEDO, np.float32).astype(np.float64), (int(sel.sum()), 1))
            want = brdf_model(albedo, g["specular"][sel], g["roughness"][sel], n, g["wi"][sel], g["wo"][sel])
            sub = {k: v[sel] for k, v in g.items()} | {"albedo": albedo}
            bound = tolerance(sub, want)
            worst = float((np.abs(got - want) / bound).max())
            assert worst <= 1.0, (roughness, specular, worst)
            checked += int(sel.sum())
    assert checked > 2000
    assert math.isclose(float(mitsuba_brdf(Material("d", ALBEDO, specular=0.0), np.array([[0.0, 0.0, 1.0]]),
                                           np.array([[0.6, 0.0, 0.8]]))[0, 0]), ALBEDO[0] / math.pi, rel_tol=1e-6)
