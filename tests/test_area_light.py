"""The Cornell ceiling light as a real area light (PointLight profile 'area', shaders/common/area_light.glsl):
exact polygon irradiance times the weighted visibility of 16 sample shadow maps, in direct light and in voxel
injection, against Lambert's formula in NumPy and the Mitsuba reference of the same scene (0 bounces).

Measured (96 x 96, 2 x 256 spp reference, 128 texels a sample face; direct / reference, pixel means of 4 x 4
SSAA against the reference's box filter):
- the lit block faces: short block top 1.000 (point proxy 1.022), tall block front 0.986 (point proxy 0.649);
  the tall front by the sample maps' size: 0.959 at 64 texels, 0.986 at 128, 0.996 at 256, 0.999 at 512;
- the floor's penumbra (pixels whose reference visibility, from the other seed, is 0.1..0.9): 0.996 and 1.002
  (point proxy 1.064 and 1.067);
- unoccluded walls against Lambert's formula: within 2e-3 per pixel.
Reference standard error on these means: <= 0.25 %.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from area_light_tools import block_face_masks, polygon_irradiance_over_radiance
from optional_deps import require_mitsuba

from vbct.gl import Gpu
from vbct.reference import render_reference
from vbct.renderer import Renderer, RenderSettings
from vbct.report import read_gbuffer
from vbct.scene.builtin import CORNELL_LIGHT_RADIANCE, cornell

require_mitsuba()  # after the imports: none of them imports Mitsuba itself

SIZE = 96
SPP = 256  # two seeds of 96 x 96 x 256: ~7 s with llvm, cached
TOLERANCE = 0.05  # issue 13: the direct term within 5 % of the reference
L = np.asarray(CORNELL_LIGHT_RADIANCE)


def _erode(m: np.ndarray) -> np.ndarray:
    """One pixel off the mask's edges: a grazing face's edge pixel covers its neighbour in the reference's box
    filter (the rasterizer samples the centre)."""
    e = m.copy()
    e[1:] &= m[:-1]
    e[:-1] &= m[1:]
    e[:, 1:] &= m[:, :-1]
    e[:, :-1] &= m[:, 1:]
    return e


@dataclasses.dataclass
class Frame:
    direct: np.ndarray  # (H, W, 3) float64, each pixel's centre
    boxed: np.ndarray  # the same, each pixel's mean (SSAA_FACTOR^2 samples): the reference's box filter
    P: np.ndarray  # world positions at the pixel centres, w = covered
    N: np.ndarray
    albedo: np.ndarray
    faces: dict[str, np.ndarray]  # block faces: pixels whose every SSAA sample lies on the face


SSAA_FACTOR = 4  # a grazing face's pixel straddles its neighbour face: compare pixel means with pixel means


def _direct(gpu: Gpu, light: str) -> Frame:
    out, k = [], SSAA_FACTOR
    for ssaa in (1, k):
        settings = RenderSettings.create(width=SIZE, height=SIZE, terms=("direct",), ssaa=ssaa)
        with Renderer(cornell(light), settings, gpu=gpu) as r:
            out.append(r.render(0.0).hdr.astype(np.float64))
            g = [read_gbuffer(r, name) for name in ("g_position", "g_normal", "g_albedo")]
            if ssaa == 1:
                centres = g
    fine = block_face_masks(g[0], g[1])
    assert next(iter(fine.values())).shape == (SIZE * k, SIZE * k)  # the G-buffer is the supersampled one
    faces = {name: m.reshape(SIZE, k, SIZE, k).all(axis=(1, 3)) for name, m in fine.items()}
    return Frame(out[0], out[1], *centres, faces={n: m for n, m in faces.items() if m.sum() >= 10})


@pytest.fixture(scope="module")
def frames(gpu: Gpu) -> dict[str, Frame]:
    return {light: _direct(gpu, light) for light in ("area", "point")}


@pytest.fixture(scope="module")
def reference() -> tuple[np.ndarray, np.ndarray]:
    """Two seeds of the direct-only reference (the same image for either light mode: the real quad)."""
    scene = cornell("area")
    return render_reference(scene, SIZE, SIZE, SPP, 0, seed=0), render_reference(scene, SIZE, SIZE, SPP, 0, seed=1)


def _unoccluded(f: Frame, m: np.ndarray) -> np.ndarray:
    """albedo / pi x L x E/L (Lambert's formula, NumPy) summed over RGB, per pixel of ``m``."""
    e = polygon_irradiance_over_radiance(f.P[m][:, :3], f.N[m][:, :3])
    return (f.albedo[m][:, :3] / np.pi * L * e[:, None]).sum(axis=1)


def test_unoccluded_walls_get_lamberts_polygon_irradiance(frames: dict[str, Frame]) -> None:
    """Back and side walls above the tall block (330 mm): nothing between them and the light, so the direct
    term is albedo / pi x L x the polygon's E/L exactly; bound 0.2 % per pixel (float32 shading, the oracle's
    64 x 64 quadrature of the horizon clip). The point proxy is off by its near-field falloff."""
    f = frames["area"]
    y, n = f.P[..., 1], f.N[..., :3]
    walls = (f.P[..., 3] > 0) & (y > 360) & (y < 530) & ((np.abs(n[..., 0]) > 0.99) | (n[..., 2] < -0.99))
    m = _erode(walls)
    assert m.sum() > 500
    ratio = f.direct[m].sum(axis=1) / _unoccluded(f, m)
    assert np.abs(ratio - 1).max() < 2e-3, (ratio.min(), ratio.max())


def test_block_faces_match_the_reference(frames: dict[str, Frame], reference) -> None:
    """The mean direct radiance of every visible block face within 5 % of the reference (faces the light is
    wholly behind are black in both). The point proxy gives the tall block's front 0.649 of it."""
    ra, rb = reference
    f = frames["area"]
    faces = f.faces
    lit = 0
    for name, m in faces.items():
        ref = (ra[m].sum(axis=1).mean() + rb[m].sum(axis=1).mean()) / 2
        got = f.boxed[m].sum(axis=1).mean()
        if ref < 1e-6:
            assert got < 1e-6, f"{name}: {got} where the reference has no direct light"
            continue
        lit += 1
        print(f"{name}: {m.sum()} px, direct / reference {got / ref:.4f}")
        assert abs(got / ref - 1) <= TOLERANCE, f"{name}: direct {got:.5f} vs reference {ref:.5f}"
    assert lit >= 2 and {"short_block[0]", "tall_block[4]"} <= set(faces)  # the short top, the tall front
    m = faces["tall_block[4]"]
    point = frames["point"].boxed[m].sum(axis=1).mean() / ((ra[m].sum(axis=1).mean() + rb[m].sum(axis=1).mean()) / 2)
    print(f"point proxy, tall block front: {point:.4f}")
    assert point < 0.75  # what the area light fixes (measured 0.648)


def test_floor_penumbra_matches_the_reference(frames: dict[str, Frame], reference) -> None:
    """The floor's penumbra: pixels where one seed's visibility (reference / unoccluded) is 0.1..0.9; the
    mean there within 5 % of the other seed's (selecting by one seed and measuring the other keeps the band's
    selection from biasing the mean), both ways round."""
    f = frames["area"]
    floor = _erode((f.P[..., 3] > 0) & (f.N[..., 1] > 0.99) & (f.P[..., 1] < 1))
    unocc = _unoccluded(f, floor)
    got = f.boxed[floor].sum(axis=1)
    seeds = [r[floor].sum(axis=1) for r in reference]
    for select, measure in ((0, 1), (1, 0)):
        vis = seeds[select] / unocc
        band = (vis > 0.1) & (vis < 0.9)
        assert band.sum() >= 60, band.sum()
        ratio = got[band].mean() / seeds[measure][band].mean()
        print(f"penumbra, seed {select} selects {band.sum()} px: {ratio:.4f}")
        assert abs(ratio - 1) <= TOLERANCE, f"penumbra (seed {select} selects): {ratio:.4f}"


def test_injection_uses_the_area_light(gpu: Gpu) -> None:
    """Voxel injection shades with the same light: floor voxels of the unoccluded front strip (dense,
    isotropic) under the area light and the point proxy differ by the ratio of their irradiances at the voxel
    centres, polygon (NumPy) over cos cos / r^2 of the point 1 mm under the quad; bound 0.5 % (fp16 voxels:
    2 ulps 0.4 %)."""
    levels = {}
    for light in ("area", "point"):
        settings = RenderSettings.create(width=16, height=16, structure="dense", voxels=32, voxel_model="isotropic",
                                         terms=("diffuse",))
        with Renderer(cornell(light), settings, gpu=gpu) as r:
            r.render(0.0)
            levels[light] = r.structure.read_level(0).astype(np.float64)
            lat = r.structure.lattice
    n = levels["area"].shape[0]
    index = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1)
    centres = np.asarray(lat.origin) + (index + 0.5) * lat.voxel_size
    x, z = centres[..., 0], centres[..., 2]
    lowest = int((0.0 - lat.origin[1]) // lat.voxel_size)  # the layer holding the floor (y = 0)
    m = np.zeros(x.shape, bool)
    m[:, lowest] = (x[:, lowest] > 320) & (x[:, lowest] < 510) & (z[:, lowest] > 30) & (z[:, lowest] < 90)
    m &= levels["area"][..., 3] > 0.1
    assert m.sum() >= 10
    c = centres[m]
    up = np.tile([0.0, 1.0, 0.0], (len(c), 1))
    e_area = polygon_irradiance_over_radiance(c, up) * L.sum()
    d = np.array([278.0, 548.8 - 1.0, 279.5]) - c
    r2 = (d * d).sum(axis=1)
    e_point = L.sum() * 130.0 * 105.0 * (d[:, 1] / np.sqrt(r2)) ** 2 / r2  # I = L A cos at the light, cos at the floor
    got = levels["area"][m][:, :3].sum(axis=1) / levels["point"][m][:, :3].sum(axis=1)
    np.testing.assert_allclose(got, e_area / e_point, rtol=5e-3)
