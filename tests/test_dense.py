"""The dense structure (vbct/structures/dense.py): the isotropic mip chain against the documented box filter
and the NumPy oracle, the linear light response of the RGBA16F storage (radiance x radiance_scale), the
end-to-end pass report, work skipped on static frames, and exact subtraction of a moving object."""

from __future__ import annotations

import json

import numpy as np
import pytest
from voxel_tools import doubled_light

from vbct.gl import Gpu
from vbct.gpu_scene import GpuScene
from vbct.passes.base import Frame
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import atrium, atrium_static, cornell, plane
from vbct.structures.base import LatticeUpdate
from vbct.structures.dense import DenseStructure
from vbct.structures.reference import mip_chain

N = 16  # mip tests: 16^3, levels 0..4
# One fp16 rounding: within 2^-11 relative with round-to-nearest, but llvmpipe's float -> fp16 image stores
# round toward zero (measured: 0.3737183 stored as 0.3735352), so one conversion errs by up to one ulp, 2^-10.
FP16_REL = 2.0**-10
FP16_SUBNORMAL = 2.0**-24  # absolute spacing below 2^-14


@pytest.fixture()
def dense(gpu: Gpu):  # per test: GPU memory names are global, a later Renderer on this Gpu would replace it
    scene = plane()
    gs = GpuScene(gpu, scene)
    d = DenseStructure(gpu, gs, RenderSettings.create(structure="dense", voxels=N, voxel_model="isotropic"))
    yield d
    d.release()
    gs.release()


def mip(dense: DenseStructure, level0: np.ndarray) -> list[np.ndarray]:
    """Write level 0 ([x, y, z, rgba] stored values), run the mipmap pass, read every level back (stored)."""
    data = np.ascontiguousarray(level0.astype(np.float16).transpose(2, 1, 0, 3))  # GL order: x fastest
    dense.radiance.write(data.tobytes())
    frame = Frame(time=0.0, camera=dense.scene.scene.camera, size=(8, 8))
    frame.resources["voxel_radiance"] = LatticeUpdate((((0, 0, 0), (dense.n,) * 3),))  # level 0 changed
    assert dense.mipmap(frame)
    assert frame.resources["voxels"] is dense
    scale = np.array([dense.radiance_scale] * 3 + [1.0])
    return [dense.read_level(level).astype(np.float64) * scale for level in range(dense.levels)]


def test_impulse_response_is_the_box_filter(dense: DenseStructure) -> None:
    """One voxel v: level l holds v / 8^l in the one parent voxel and 0 everywhere else (exact: powers of 2)."""
    v = np.array([1.0, 2.0, 4.0, 1.0])
    pos = np.array([5, 9, 3])
    field = np.zeros((N, N, N, 4))
    field[tuple(pos)] = v
    levels = mip(dense, field)
    assert len(levels) == 5
    for level, got in enumerate(levels):
        want = np.zeros_like(got)
        want[tuple(pos >> level)] = v / 8.0**level
        assert np.array_equal(got, want), f"level {level}: {np.argwhere(got != want)[:4]}"


def test_linear_ramp_is_preserved(dense: DenseStructure) -> None:
    """The mean of the 8 children of a linear function is its value at the parent's centre, so each level
    is the same ramp sampled at coarser centres. Error: one fp16 rounding per level (level 0 included)."""
    i = np.arange(N, dtype=np.float64)
    x, y, z = np.meshgrid(i, i, i, indexing="ij")
    f = lambda x, y, z: np.stack([0.25 + 0.5 * x / N, 1.0 + y / N, 2.0 - z / N, 0.5 + 0.01 * (x + y + z)],  # noqa: E731
                                 axis=-1)
    levels = mip(dense, f(x, y, z))
    for level, got in enumerate(levels):
        c = (np.arange(N >> level) + 0.5) * 2**level - 0.5  # parent centres in level-0 index units
        want = f(*np.meshgrid(c, c, c, indexing="ij"))
        tol = (level + 1) * FP16_REL * np.abs(want).max()
        assert np.abs(got - want).max() <= tol, f"level {level}: {np.abs(got - want).max():.2e} > {tol:.2e}"


def test_sparse_shape_matches_numpy_mip_chain(dense: DenseStructure) -> None:
    rng = np.random.default_rng(3)
    field = np.zeros((N, N, N, 4))
    mask = rng.random((N, N, N)) < 0.04
    mask[2:6, 10, 4:12] = True  # plus a small wall
    field[mask] = rng.uniform(0.5, 1.0, (int(mask.sum()), 4))
    field = field.astype(np.float16).astype(np.float64)  # what level 0 really holds
    ref = mip_chain(field)
    levels = mip(dense, field)
    for level, (got, want) in enumerate(zip(levels, ref, strict=True)):
        # Each level rounds once more (relative, or the subnormal spacing for tiny coarse values).
        tol = level * (FP16_REL * np.abs(want) + FP16_SUBNORMAL)
        assert np.all(np.abs(got - want) <= tol), f"level {level}: max err {np.abs(got - want).max():.2e}"
    assert levels[-1][0, 0, 0, 3] > 0  # the top level saw the shape


def test_uniform_field_stays_uniform(dense: DenseStructure) -> None:
    c = np.array([0.3, 0.7, 1.5, 1.0]).astype(np.float16).astype(np.float64)
    levels = mip(dense, np.broadcast_to(c, (N, N, N, 4)).copy())
    for level, got in enumerate(levels):
        assert np.array_equal(got, np.broadcast_to(c, got.shape)), f"level {level}"  # 8 equal values: exact mean


# --- light response -----------------------------------------------------------------------------------------
SUN_SWEEP = (1e-4, 1e-2, 1.0, 1e2, 1e4)


def test_sun_sweep_gives_a_linear_finite_response(gpu: Gpu) -> None:
    """Voxel radiance and the final image scale with the sun: the radiance scale keeps the stored values the
    same for any intensity, so the ratio equals the intensity ratio to fp16 precision (two independently
    rounded values: 2 ulps = 2^-9 relative) on every mip level; the image (fp32 direct + fp16-stored
    indirect) to 1e-3."""
    results = {}
    for intensity in SUN_SWEEP:
        scene = atrium_static()
        scene.ambient, scene.sky = (0.0, 0.0, 0.0), None  # neither the ambient nor the sky scales with the sun
        assert scene.sun is not None
        scene.sun.intensity = intensity
        settings = RenderSettings.create(width=48, height=32, structure="dense", voxels=32, shadow_size=512)
        with Renderer(scene, settings, gpu=gpu) as r:
            out = r.render(0.0)
            levels = [r.structure.read_level(level) for level in range(r.structure.levels)]
        assert np.isfinite(out.hdr).all() and all(np.isfinite(lv).all() for lv in levels)
        results[intensity] = (out.hdr.astype(np.float64) / intensity, [lv.astype(np.float64) for lv in levels])
    base_hdr, base_levels = results[1.0]
    assert base_levels[0][..., :3].max() > 0.01 and base_hdr.max() > 0.01  # something is lit
    for intensity, (hdr, levels) in results.items():
        for level, (got, want) in enumerate(zip(levels, base_levels, strict=True)):
            rgb, ref = got[..., :3] / intensity, want[..., :3]
            lit = ref > 1e-3 * ref.max()
            rel = np.abs(rgb[lit] - ref[lit]) / ref[lit]
            assert rel.max() <= 2 * FP16_REL, f"sun {intensity:g}, level {level}: rel. error {rel.max():.2e}"
        lit = base_hdr > 1e-3 * base_hdr.max()
        rel = np.abs(hdr[lit] - base_hdr[lit]) / base_hdr[lit]
        assert rel.max() <= 1e-3, f"sun {intensity:g}: image rel. error {rel.max():.2e}"


# --- end to end ---------------------------------------------------------------------------------------------
VOXEL_PASSES = ("voxelize", "resolve", "inject", "mipmap")


@pytest.mark.parametrize("make", [cornell, atrium_static], ids=["cornell", "atrium_static"])
def test_dense_render_reports_passes_and_skips_static_work(gpu: Gpu, make) -> None:
    settings = RenderSettings.create(width=48, height=32, structure="dense", voxels=32, shadow_size=512)
    with Renderer(make(), settings, gpu=gpu) as r:
        first = r.render(0.0)
        report = json.loads(json.dumps(first.report()))  # JSON-serialisable as the CLI writes it
        assert {*VOXEL_PASSES, "conetrace", "composite"} <= set(report["passes"])
        assert not set(VOXEL_PASSES) & set(report["skipped_passes"])
        assert np.isfinite(first.hdr).all() and first.hdr.max() > 0
        assert report["stats"]["dense"]["work"]["fragments"] > 0
        assert report["memory_bytes"]["dense"] > 0
        second = r.render(0.0)
        assert set(VOXEL_PASSES) <= set(second.skipped)  # a static scene: no voxel work after frame 1
        assert not set(VOXEL_PASSES) & set(second.passes)
        assert not r.structure.counters.read().any()  # nothing emitted, resolved or injected
        assert second.stats["dense"]["work"]["fragments"] == 0
        assert np.array_equal(first.hdr, second.hdr)  # the same voxels give the same image


def _accumulators(r: Renderer) -> np.ndarray:
    s = r.structure
    return np.stack([s.read_accumulator(c) for c in range(s.accumulators.channels)])


def test_moving_object_is_subtracted_exactly(gpu: Gpu) -> None:
    """atrium's 'mover': t=0 -> t=1 -> t=0 leaves the integer sums bit-identical to a fresh t=0 build (and the
    t=1 state equal to a fresh t=1 build): the old contribution is removed with the same values and clip box."""
    settings = RenderSettings.create(width=32, height=32, structure="dense", voxels=64, shadow_size=512)

    def fresh(t: float) -> np.ndarray:
        with Renderer(atrium(), settings, gpu=gpu) as r:
            r.render(t)
            return _accumulators(r)

    fresh0, fresh1 = fresh(0.0), fresh(1.0)
    moved = (fresh0 != fresh1).any(axis=0)
    assert moved.sum() > 20  # the object really moved by more than a voxel or two
    with Renderer(atrium(), settings, gpu=gpu) as r:
        r.render(0.0)
        assert np.array_equal(_accumulators(r), fresh0)
        r.render(1.0)
        assert np.array_equal(_accumulators(r), fresh1)
        out = r.render(0.0)
        assert "voxelize" in out.passes  # the object's boxes were re-voxelized
        back = _accumulators(r)
    diff = back != fresh0
    assert not diff.any(), f"{int(diff.any(axis=0).sum())} voxels differ after returning to t=0"


def test_light_change_reinjects_without_revoxelizing(gpu: Gpu) -> None:
    """A changed light reruns injection and the mips only, read from the GPU's own counters: no fragment
    emitted, no fragment shader invoked, no voxel resolved, and the whole grid (32^3) injected again. The
    radiance doubles with the light. Radiance is stored as fp16 times a scale fixed at build: doubling
    commutes with rounding for normal values, so they double exactly (98.7 % measured); the dimmest voxels
    are fp16 subnormals, whose grid is absolute (2^-24), so there 2 round(x) and round(2x) differ by up to one
    step: bound 2^-24 / radiance_scale absolute plus 2^-11 relative."""
    settings = RenderSettings.create(width=32, height=32, structure="dense", voxels=32, shadow_size=512)
    with Renderer(cornell(), settings, gpu=gpu) as r:
        r.render(0.0)
        first = r.structure.counters.read().copy()
        before = r.structure.read_level(0)
        r.scene.point_lights = [doubled_light(p) for p in r.scene.point_lights]
        changed = r.render(0.0)
        counts = r.structure.counters.read()
        after = r.structure.read_level(0)
        scale = r.structure.radiance_scale
    assert first[0] > 0 and first[4] > 0 and first[6] == 32**3  # frame 0 did all of it
    assert counts[0] == 0 and counts[1] == 0 and counts[4] == 0, counts
    assert counts[6] == 32**3, counts[6]
    assert {"voxelize", "resolve"} <= set(changed.skipped) and "inject" in changed.passes
    np.testing.assert_array_equal(after[..., 3], before[..., 3])
    assert (before[..., :3] > 1e-3).sum() > 100
    np.testing.assert_allclose(after[..., :3], 2.0 * before[..., :3], rtol=2.0**-11, atol=2.0**-24 / scale)
