"""Precision at any position and scale (issue 10): the same built-in scene rendered at the origin, translated
far away and resized renders the same image, for every structure.

Why it can fail: float32 spaces world points 1/16 unit apart at 10^6 (1/128 at 10^5); the atrium (metres,
~40 m) rendered with world coordinates in float32 at 10^6 shows speckle, false shadows and lost light.
The renderer composes every matrix in float64 and hands the GPU camera-, light- and lattice-relative
coordinates only (vbct/transforms.py), so only rounding in the last float32 bits of small numbers remains.

Tolerances (RMSE / mean of the reference image at the origin): direct light 1 %, the full image with GI 3 %
(voxelization is discrete: a surface within float32 rounding of a voxel face may land in the next voxel),
1 % for the resized scenes (relative rounding is the same at every scale; the lattices scale with the scene).
Translations are exact multiples of the coarsest clipmap snap (2 voxels of the top level), so the clipmap's
windows cover the same geometry and only precision changes; the clipmap's extent is pinned to its default
at the origin (scaled with the scene) so rounding in the default cannot pick another extent.
"""

from __future__ import annotations

import numpy as np
import pytest

from vbct.passes.voxelize import Lattice, snap_index
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import atrium, cornell
from vbct.scene.transform import transform_scene
from vbct.structures.clipmap import default_coarsest_extent

SIZE = 64
VOXELS = 32
LEVELS = 4
SCENES = {"cornell": cornell, "atrium": atrium}
STRUCTURES = ("none", "dense", "clipmap", "svo")
DIRECT_TOL, GI_TOL, SCALE_TOL = 0.01, 0.03, 0.01


def relative_rmse(image: np.ndarray, reference: np.ndarray) -> float:
    return float(np.sqrt(np.mean((image - reference) ** 2)) / np.mean(reference))


def _finest_extent(scene) -> float:
    return default_coarsest_extent(scene) / 2 ** (LEVELS - 1)


def render(scene, structure: str, extent: float) -> tuple[np.ndarray, np.ndarray]:
    """(direct light, full HDR image) at 64x64."""
    extra: dict = {} if structure == "none" else {"voxels": VOXELS}
    if structure == "clipmap":
        extra.update(levels=LEVELS, clipmap_extent=extent)
    settings = RenderSettings.create(width=SIZE, height=SIZE, structure=structure, **extra)
    with Renderer(scene, settings) as r:
        hdr = r.render().hdr
        direct = next(p for p in r.passes if p.name == "direct").target
        w, h = direct.size
        d = np.frombuffer(direct.read(), dtype="f4").reshape(h, w, 4)[::-1, :, :3]
    return np.ascontiguousarray(d), hdr


def snapped_offset(scene, distance: float) -> np.ndarray:
    """(distance, distance/2, -distance) rounded to whole multiples of the coarsest clipmap snap."""
    snap = 2.0 * _finest_extent(scene) / VOXELS * 2 ** (LEVELS - 1)
    return np.round(np.array([1.0, 0.5, -1.0]) * distance / snap) * snap


@pytest.fixture(scope="module", params=list(SCENES))
def base(request):
    scene = SCENES[request.param]()
    return request.param, scene, {}


def _reference(cache: dict, scene, structure: str) -> tuple[np.ndarray, np.ndarray]:
    if structure not in cache:
        cache[structure] = render(scene, structure, _finest_extent(scene))
    return cache[structure]


@pytest.mark.parametrize("structure", STRUCTURES)
@pytest.mark.parametrize("distance", [1e5, 1e6])
def test_translated_scene_renders_the_same(base, structure: str, distance: float) -> None:
    name, scene, cache = base
    ref_direct, ref_hdr = _reference(cache, scene, structure)
    assert ref_direct.mean() > 0.01  # a lit picture, not a black one that matches anything
    offset = snapped_offset(scene, distance)
    moved = transform_scene(scene, translate=offset)
    direct, hdr = render(moved, structure, _finest_extent(scene))
    err_direct, err_gi = relative_rmse(direct, ref_direct), relative_rmse(hdr, ref_hdr)
    assert err_direct < DIRECT_TOL, f"{name} {structure} at {offset}: direct light {err_direct:.2%} off"
    assert err_gi < GI_TOL, f"{name} {structure} at {offset}: image {err_gi:.2%} off"


@pytest.mark.parametrize("structure", STRUCTURES)
@pytest.mark.parametrize("scale", [1e-3, 1e4])
def test_scaled_scene_renders_the_same(base, structure: str, scale: float) -> None:
    name, scene, cache = base
    ref_direct, ref_hdr = _reference(cache, scene, structure)
    resized = transform_scene(scene, scale=scale)  # point intensities x scale^2: the same irradiance
    direct, hdr = render(resized, structure, _finest_extent(scene) * scale)
    err_direct, err_hdr = relative_rmse(direct, ref_direct), relative_rmse(hdr, ref_hdr)
    assert err_direct < SCALE_TOL, f"{name} {structure} x{scale}: direct light {err_direct:.2%} off"
    assert err_hdr < SCALE_TOL, f"{name} {structure} x{scale}: image {err_hdr:.2%} off"


@pytest.mark.parametrize("structure", STRUCTURES)
def test_tiny_scene_far_away_needs_64_bit_voxel_indices(structure: str) -> None:
    """Cornell x 10^-5 moved 10^6 away: its finest clipmap voxels are ~10^10 voxels from the world origin,
    past int32 -- indices are int64 on the CPU and only ever reach the GPU mod N or as small differences."""
    scene = cornell()
    ref_direct, ref_hdr = render(scene, structure, _finest_extent(scene))
    s = 1e-5
    snap = 2.0 * _finest_extent(scene) * s / VOXELS * 2 ** (LEVELS - 1)
    offset = np.round(np.array([1.0, 0.5, -1.0]) * 1e6 / snap) * snap
    assert np.abs(offset).max() / (_finest_extent(scene) * s / VOXELS) > 2 ** 31
    direct, hdr = render(transform_scene(scene, scale=s, translate=offset), structure, _finest_extent(scene) * s)
    assert relative_rmse(direct, ref_direct) < DIRECT_TOL
    assert relative_rmse(hdr, ref_hdr) < GI_TOL


def test_snap_index_is_exact_past_int32() -> None:
    anchor = np.array([0.5e-4, 0.5e-4, 0.5e-4])
    voxel = 1e-4
    point = np.array([1e6 + 0.00037, -1e6 - 0.00037, 123.45678])
    idx = snap_index(point, anchor, voxel, multiple=2)
    assert idx.dtype == np.int64 and np.all(idx % 2 == 0)
    assert abs(int(idx[0])) > 2 ** 31
    lattice = Lattice.on_grid(anchor, voxel, idx, (4, 4, 4), storage_dims=(4, 4, 4))
    # The point lies in the two-voxel cell starting at the lattice origin (float64 all the way).
    rel = (point - lattice.origin) / voxel
    assert np.all((rel >= 0.0) & (rel < 2.0)), rel
    assert lattice.wrap_origin == tuple(int(i) % 4 for i in idx)
