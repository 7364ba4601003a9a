"""Dense updates that cost what moved (issue 12, item 1; vbct/structures/region.py): when an object
moves and no light does, the grid re-injects only the voxels of the moved object's old and new boxes and
their shadow volumes (per voxel, dilated by one), re-mips only above them, leaves every other voxel as it
was, and ends where a fresh build at the new pose does -- for the isotropic and the directional voxel model,
under the sun alone and under the sun and a point light (and crassin's six direction chains).

The region the counters are held to is computed here from the published ``shadow_invalidation`` (the
volumes' own ``contains`` on voxel centres) with SciPy's dilation, not with the structure's code."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from voxel_tools import expected_region

from vbct.gl import Gpu
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import atrium
from vbct.scene.model import PointLight
from vbct.structures.lattice import read_volume, unscaled_radiance

N = 32
T0, T1 = 0.0, 1.0  # atrium's mover moves by several voxels between these
SENTINEL = np.array([1234.0, -77.0, 0.5, 0.25], np.float16)  # no injected voxel is negative
# Radiance within one fp16 step (llvmpipe stores toward zero: one ulp, 2^-10 relative; subnormals 2^-24
# absolute, see tests/test_dense.py). Every input of an outside voxel is unchanged, so in practice it is exact.
FP16_REL, FP16_SUBNORMAL = 2.0**-10, 2.0**-24


def scene_with(lights: str):
    s = atrium()
    if lights == "sun+point":  # a point light beside the mover: frustum volumes too
        lo, hi = s.bounds()
        centre = (lo + hi) / 2
        above = centre + np.array([0.0, 0.3 * (hi - lo)[1], 0.0])
        s = dataclasses.replace(s, point_lights=[PointLight(tuple(float(v) for v in above), intensity=2.0)])
    return s


def settings(model: str) -> RenderSettings:
    return RenderSettings.create(width=24, height=16, structure="dense", voxels=N, shadow_size=512,
                                 voxel_model=model)


def accumulators(r: Renderer) -> np.ndarray:
    s = r.structure
    return np.stack([s.read_accumulator(c) for c in range(s.accumulators.channels)])


def level0_stored(r: Renderer) -> np.ndarray:
    """Level 0 as stored ([x, y, z, 4] float16; directional: the face atlas, 3N x 2N x N)."""
    s = r.structure
    size = (3 * N, 2 * N, N) if s.faces else (N, N, N)
    return read_volume(s.radiance, size, 4, "f2", 0)


def levels(r: Renderer) -> list[np.ndarray]:
    """Every mip level (directional: the six faces; crassin: then its six direction chains, as stored)."""
    s = r.structure
    out = [s.read_faces(k) if s.faces else s.read_level(k) for k in range(s.levels)]
    for tex in s.directional:
        out += [unscaled_radiance(read_volume(tex, ((N >> (k + 1)),) * 3, 4, "f2", k), s.radiance_scale)
                for k in range(s.levels - 1)]
    return out


def reference_region(r: Renderer) -> np.ndarray:
    """(old box ∪ new box ∪ their shadow volumes) dilated by one voxel, [x, y, z] bool over the grid."""
    inv = r.resources["shadow_invalidation"]
    assert not inv.everything and inv.boxes
    return expected_region(r.structure.lattice, inv, N)


def atlas_voxels(mask: np.ndarray, faces: bool) -> np.ndarray:
    """Lattice voxels -> the level-0 texels that hold them (all six face blocks of the atlas)."""
    if not faces:
        return mask
    return np.tile(mask, (3, 2, 1))


def fresh(lights: str, model: str, gpu: Gpu, t: float):
    with Renderer(scene_with(lights), settings(model), gpu=gpu) as r:
        r.render(t)
        return accumulators(r), levels(r)


@pytest.mark.parametrize("model", ["isotropic", "directional", "crassin"])
@pytest.mark.parametrize("lights", ["sun", "sun+point"])
def test_moved_object_updates_only_its_region_and_matches_a_rebuild(gpu: Gpu, model: str, lights: str) -> None:
    want_acc, want_levels = fresh(lights, model, gpu, T1)
    with Renderer(scene_with(lights), settings(model), gpu=gpu) as r:
        r.render(T0)
        before = level0_stored(r)
        out = r.render(T1)
        after = level0_stored(r)
        counts = r.structure.counters.read()
        region = reference_region(r)
        got_acc, got_levels = accumulators(r), levels(r)
        scale = r.structure.radiance_scale
    allowed = int(region.sum())
    assert "inject" in out.passes and "mipmap" in out.passes
    assert 0 < counts[6] <= 1.1 * allowed, (int(counts[6]), allowed)  # voxels injected
    assert 0 < counts[4] <= 1.1 * allowed, (int(counts[4]), allowed)  # voxels resolved
    assert allowed < 0.5 * N**3, allowed  # the region is a part of the grid: the bound means something
    nz = np.argwhere(region)
    bbox = int(np.prod(nz.max(axis=0) - nz.min(axis=0) + 1))
    assert counts[6] < 0.75 * bbox, (int(counts[6]), bbox)  # per voxel, not the volumes' bounding box
    assert np.array_equal(got_acc, want_acc)  # integer sums: bit-exact
    exact = total = 0
    for k, (got, want) in enumerate(zip(got_levels, want_levels, strict=True)):
        tol = FP16_REL * np.abs(want) + FP16_SUBNORMAL / scale
        bad = np.abs(got - want) > tol
        assert not bad.any(), f"level {k}: {int(bad.sum())} texels beyond one fp16 step"
        exact += int((got == want).all(axis=-1).sum())
        total += int(np.prod(got.shape[:-1]))
    print(f"{model}/{lights}: injected {int(counts[6])}, resolved {int(counts[4])}, region {allowed} of {N**3}; "
          f"{exact}/{total} texels bit-identical to the rebuild")
    changed = np.any(after != before, axis=-1)  # stored level-0 texels the update rewrote with new values
    assert changed.any()  # the move changed the radiance somewhere
    assert not (changed & ~atlas_voxels(region, model == "directional")).any()


@pytest.mark.parametrize("model", ["isotropic", "directional"])
def test_sentinels_outside_the_region_survive(gpu: Gpu, model: str) -> None:
    """Sentinel radiance written outside the region after frame 0 is still there, bit for bit, after the move."""
    with Renderer(scene_with("sun+point"), settings(model), gpu=gpu) as r:
        r.render(T0)
        r.render(T1)
        region = atlas_voxels(reference_region(r), model == "directional")  # T0 -> T1, as the next move back
        rng = np.random.default_rng(7)
        outside = np.argwhere(~region)
        picks = outside[rng.choice(len(outside), 64, replace=False)]
        tex = r.structure.radiance
        for x, y, z in picks:
            tex.write(SENTINEL.tobytes(), viewport=(int(x), int(y), int(z), 1, 1, 1))
        inside = np.argwhere(region)
        r.render(T0)  # the same two poses: the same old and new boxes and volumes
        stored = level0_stored(r)
    for x, y, z in picks:
        assert np.array_equal(stored[x, y, z], SENTINEL), (x, y, z, stored[x, y, z])
    assert len(inside) > 0
