"""The shared cone tracer (shaders/conetrace.glsl, conetrace.frag, vbct/passes/conetrace.py) on the dense
structure: ambient occlusion against the falloff formula, and Cornell colour bleeding of the diffuse term.

AO (conetrace.glsl): occlusion = sum_i (1 - alpha_i) a_i / (1 + lambda t_i) per cone, AO = 1 - mean over the
cones, lambda = ao_falloff / scene diagonal. Since sum_i (1 - alpha_i) a_i = alpha_final <= 1 and every sample
lies at t >= t_start (one finest voxel), 1 - 1 / (1 + lambda t_start) <= AO <= 1 - alpha_final / (1 + lambda
t_max) for any scene.
"""

from __future__ import annotations

import numpy as np
import pytest

from vbct.gl import Gpu
from vbct.passes.base import Frame
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import CORNELL_LIGHT_RADIANCE, closed_box, cornell, plane

SIZE = 48


def _raw(tex) -> np.ndarray:
    """(H, W, 4) float32 in GL order (row 0 = bottom)."""
    w, h = tex.size
    return np.frombuffer(tex.read(), np.float32).reshape(h, w, 4).copy()


def render_indirect(gpu: Gpu, scene, **settings) -> tuple[np.ndarray, np.ndarray, Renderer]:
    """(indirect rgba in GL order, hdr in GL order, diagonal, voxel size) of one dense frame."""
    s = RenderSettings.create(width=SIZE, height=SIZE, structure="dense", voxels=32, shadow_size=256, **settings)
    with Renderer(scene, s, gpu=gpu) as r:
        out = r.render(0.0)
        conetrace = next(p for p in r.passes if p.name == "conetrace")
        return _raw(conetrace.indirect), np.flipud(out.hdr).copy(), conetrace.diagonal, r.structure.voxel_size()


def _centre(a: np.ndarray) -> np.ndarray:
    q = SIZE // 4
    return a[q:-q, q:-q]  # plane: well inside its 10 m square; closed box: the back wall


def _ao(gpu: Gpu, scene, falloff: float, anisotropic: bool = False) -> tuple[np.ndarray, float, float]:
    ind, _, diagonal, voxel = render_indirect(gpu, scene, ao_falloff=falloff,
                                              voxel_model="crassin" if anisotropic else "isotropic")
    return _centre(ind[..., 3]), diagonal, voxel


@pytest.mark.parametrize("make", [plane, closed_box], ids=["plane", "closed_box"])
def test_ao_obeys_the_falloff_lower_bound(gpu: Gpu, make) -> None:
    """A huge falloff discounts every sample by at least 1 / (1 + lambda * voxel): AO >= that bound, in any
    scene (0.959 for the plane at 32^3, 0.955 for the box: lambda * voxel = F * voxel / diagonal)."""
    falloff = 1000.0
    ao, diagonal, voxel = _ao(gpu, make(), falloff)
    bound = 1.0 - 1.0 / (1.0 + falloff / diagonal * voxel)
    assert ao.min() >= bound - 1e-4, (ao.min(), bound)
    assert ao.max() < 1.0  # but something is still seen (the cones are traced)


def test_ao_on_an_open_plane(gpu: Gpu) -> None:
    """Nothing but the plane itself can occlude. The tracer caps each sample's diameter at a third of its
    height above the start surface (a quadrilinear fetch reaches 1.5 texels of the coarser level, which is up
    to twice the diameter), so no sample reads the plane's own texels -- except the first, one voxel out,
    whose footprint is held at the one-voxel minimum: measured AO 0.965 everywhere (0.64 without the cap).
    So AO stays below 0.98 (the shader clamps to 1, so "<= 1" would test nothing; a tracer that skipped the
    cones or lost the first sample would give 1), and it is the same at every pixel of the homogeneous
    axis-aligned plane (measured spread 0; bound 1e-3)."""
    for falloff in (1.0, 0.01):
        for anisotropic in (False, True):
            ao, _, _ = _ao(gpu, plane(), falloff, anisotropic=anisotropic)
            assert ao.min() >= 0.95, (falloff, anisotropic, float(ao.min()))
            assert ao.max() <= 0.98, (falloff, anisotropic, float(ao.max()))
            assert ao.max() - ao.min() <= 1e-3, (falloff, anisotropic, float(ao.max() - ao.min()))


def test_ao_deep_inside_a_closed_box_is_near_zero(gpu: Gpu) -> None:
    """Every cone ends in a wall within the diagonal d. With falloff 0.01 (lambda = 0.01 / d) a cone that
    becomes opaque can leave at most 1 - 0.99 / (1 + lambda * d) = 0.020 (cones stop at opacity 0.99); cones
    that reach the box's edges see two walls in one coarse texel, whose directional opacities blend by the
    squared direction components, and leak a little more: measured mean 0.039, max 0.064 on the back wall's
    centre with the anisotropic mips. Bound 0.05 mean / 0.08 max."""
    ao, _, _ = _ao(gpu, closed_box(), 0.01, anisotropic=True)
    assert ao.mean() <= 0.05, float(ao.mean())
    assert ao.max() <= 0.08, float(ao.max())


def test_isotropic_mips_leak_through_thin_walls(gpu: Gpu) -> None:
    """The isotropic (oracle) filter averages a one-voxel wall to 2^-k opacity on level k, so wide cones see
    through it: measured AO 0.60 in the same box (falloff 0.01), against 0.04 with directional mips. Kept as a
    test of the filter's documented behaviour: a change that made the isotropic box opaque would mean the
    mips are no longer the box filter the other structures are checked against."""
    iso, _, _ = _ao(gpu, closed_box(), 0.01)
    aniso, _, _ = _ao(gpu, closed_box(), 0.01, anisotropic=True)
    assert iso.mean() > 0.4 and iso.mean() > 5 * aniso.mean(), (float(iso.mean()), float(aniso.mean()))


def test_ao_in_a_closed_box_falls_with_the_falloff(gpu: Gpu) -> None:
    """Inside the box every cone ends in a wall within the diagonal, so occlusion grows when lambda shrinks:
    AO(falloff 1) - AO(falloff 0.01) is about the falloff weight at the wall distance (1 / (1 + t / d) with
    t ~ 2 m, d = 3.46 m: 0.63 of the cone opacity). Measured 0.305 -> 0.039 (anisotropic mips)."""
    ao1, _, _ = _ao(gpu, closed_box(), 1.0, anisotropic=True)
    ao0, _, _ = _ao(gpu, closed_box(), 0.01, anisotropic=True)
    assert ao0.mean() < ao1.mean() - 0.15


# --- Cornell colour bleeding -----------------------------------------------------------------------------------
NEAR_RED = (520.0, 0.0, 150.0)  # floor, 32 mm from the red wall (x = 552)
MID_FLOOR = (330.0, 0.0, 150.0)  # floor between the blocks and the red wall, 222 mm from it
NEAR_GREEN = (60.0, 0.0, 150.0)  # floor next to the green wall (x = 0)


def _at(img: np.ndarray, p, scene) -> np.ndarray:
    """3x3-pixel mean around the projection of world point p (img in GL order)."""
    frame = Frame(time=0.0, camera=scene.camera, size=(SIZE, SIZE))
    clip = frame.view_proj @ np.array([*p, 1.0])
    x, y = ((clip[:2] / clip[3]) * 0.5 + 0.5) * SIZE
    x, y = int(x), int(y)
    return img[y - 1:y + 2, x - 1:x + 2, :3].reshape(-1, 3).mean(axis=0).astype(np.float64)


def test_cornell_floor_next_to_the_red_wall_is_reddened(gpu: Gpu) -> None:
    """Indirect R/G on the floor 32 mm from the red wall vs mid-floor, isotropic voxels: measured 2.94 vs 1.42
    (ratio 2.07; 1.48 at 64^3, where the wall's voxels are thinner); next to the green wall 0.94 (G bleeding).
    (Directional voxels keep the red wall opaque at coarse levels, so the red reaches mid-floor too: 3.54 vs
    2.90, green 0.69.)"""
    scene = cornell()
    ind, hdr, _, _ = render_indirect(gpu, scene, voxel_model="isotropic")
    rg = {name: (lambda c: c[0] / c[1])(_at(ind, p, scene))
          for name, p in (("red", NEAR_RED), ("mid", MID_FLOOR), ("green", NEAR_GREEN))}
    assert rg["red"] > 1.3 * rg["mid"], rg
    assert rg["green"] < 0.85 * rg["mid"], rg
    # The composite shows it too: HDR R/G 1.465 near the red wall vs 1.354 mid-floor.
    h_red, h_mid = _at(hdr, NEAR_RED, scene), _at(hdr, MID_FLOOR, scene)
    assert h_red[0] / h_red[1] > 1.04 * h_mid[0] / h_mid[1]


def test_cornell_bleeding_disappears_without_the_diffuse_term(gpu: Gpu) -> None:
    """Without 'diffuse' the image is direct light only, whose colour is the light's times the white floor's
    everywhere: R/G = (0.725 * 18.387) / (0.71 * 13.9873) = 1.342 at both points (measured 1.344: 8-bit albedo)."""
    scene = cornell()
    white_rg = 0.725 * CORNELL_LIGHT_RADIANCE[0] / (0.71 * CORNELL_LIGHT_RADIANCE[1])
    _, hdr, _, _ = render_indirect(gpu, scene, terms=("direct", "specular", "ao"))
    for p in (NEAR_RED, MID_FLOOR):
        c = _at(hdr, p, scene)
        assert c[0] / c[1] == pytest.approx(white_rg, rel=0.01), p
    # With neither diffuse nor AO the diffuse cones are not traced at all.
    ind, _, _, _ = render_indirect(gpu, scene, terms=("direct", "specular"))
    assert not ind[..., :3].any()


def test_aperture_changes_the_ao_only_below_the_footprint_cap(gpu: Gpu) -> None:
    """--aperture's help text (vbct/settings.py): the surface footprint cap (diameter <= height / 3 above the
    start surface, shaders/conetrace.glsl) binds for every t once the full aperture exceeds 2 atan(cos(theta) / 6),
    <= 18.1 degrees for the 6-cone set. Below it a wider cone meets Cornell's walls sooner, so AO falls: measured
    0.478 (5 degrees) -> 0.428 (15), bound a drop of at least 0.02. Above it the image is the same: 30 and 90
    degrees give identical AO (bench/results/cone_footprint.md: no footprint rule tried honours the aperture and
    keeps the open plane and the open-floor sky; one that does must change this test and the help text)."""
    ao = {a: render_indirect(gpu, cornell(), aperture_deg=a, terms=("ao",))[0][..., 3] for a in (5.0, 15.0, 30.0, 90.0)}
    assert ao[5.0].mean() - ao[15.0].mean() >= 0.02, (float(ao[5.0].mean()), float(ao[15.0].mean()))
    assert np.array_equal(ao[30.0], ao[90.0])
