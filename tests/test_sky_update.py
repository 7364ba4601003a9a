"""``sky_update K`` (vbct/passes/sky_defer.py): the movers' sky volumes re-injected one 1/K slab a frame.

On the atrium (its sky on, its mover moving): after the objects stop, 2K - 2 more frames (the sky maps redraw the
movers in a round-robin 1/K of their tiles a frame, so a moved box's slabs wait K - 1 frames, then K) leave the
sky maps bit-identical to ``every``'s and the dense grid and the clipmap (3 levels of 32^3) exactly where
``every`` leaves them (every mip level / clipmap level, asserted bit-identical: the same shader on the same
maps; one fp16 step is checked first to say how far off a failure is); each moving frame re-injects no more than the
sun's region (every voxel of ``every``'s region without the sky volumes) and ``every``'s region within the
frame's slab and one row beyond each side (the dilation), both computed here with SciPy from the published
invalidation (tests/voxel_tools.py ``expected_region``), not with the structure's code. The SVO's affected
leaves get the same slab through the same invalidation (ShadowInvalidation.on): its per-frame leaves are
held to the same bound."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.ndimage import binary_dilation
from voxel_tools import expected_region

from vbct.errors import VbctError
from vbct.gl import Gpu
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import atrium
from vbct.shadow_regions import SLAB_PHASE

N, K = 32, 4
MOVING = (0.0, 0.35, 0.7, 1.0)  # atrium's mover moves by several voxels between these
STEPS = tuple(float(t) for t in np.linspace(0.0, 1.0, 2 * K))  # more moving frames than a box's wait
LAG = 2 * K - 2  # frames after the last moving one (vbct/passes/sky_defer.py): K - 1 waiting, K - 1 more slabs
FP16_REL, FP16_SUBNORMAL = 2.0**-10, 2.0**-24  # one fp16 step (tests/test_dense_dynamic.py)


def settings(structure: str, update: str | int) -> RenderSettings:
    extra = {"levels": 3} if structure == "clipmap" else {}
    return RenderSettings.create(width=24, height=16, structure=structure, voxels=N, shadow_size=512,
                                 sky_update=update, **extra)


def levels(r: Renderer) -> list[np.ndarray]:
    """Every level as stored (dense: its mips; clipmap: its levels, raw)."""
    s = r.structure
    raw = {"raw": True} if r.settings.structure == "clipmap" else {}
    return [s.read_faces(k, **raw) if s.faces else s.read_level(k, **raw) for k in range(s.levels)]


def sky_maps(r: Renderer) -> list[bytes]:
    """The sky maps' working layers (the atlases the injection samples), raw depths."""
    return [m.texture.read() for m in r.pass_named("shadow").sky_injection.maps.values()]


def assert_same(got: list[np.ndarray], want: list[np.ndarray]) -> int:
    """Every level within one fp16 step; returns how many values differ at all."""
    differ = 0
    for k, (g, w) in enumerate(zip(got, want, strict=True)):
        bad = np.abs(g - w) > FP16_REL * np.abs(w) + FP16_SUBNORMAL
        assert not bad.any(), f"level {k}: {int(bad.sum())} values beyond one fp16 step of every's"
        differ += int((g != w).sum())
    return differ


@pytest.mark.parametrize("structure", ["dense", "clipmap"])
def test_k_converges_to_every_k_frames_after_the_objects_stop(gpu: Gpu, structure: str) -> None:
    with Renderer(atrium(), settings(structure, "every"), gpu=gpu) as r:
        for t in MOVING:
            r.render(t)
        want, want_maps = levels(r), sky_maps(r)
    with Renderer(atrium(), settings(structure, K), gpu=gpu) as r:
        for t in MOVING:
            r.render(t)
        owed = levels(r)
        for _ in range(LAG):  # the mover stays at t = 1: only owed slabs (and the maps' stale tiles) run
            r.render(MOVING[-1])
        got = levels(r)
        assert sky_maps(r) == want_maps  # every tile's movers at their final pose
        r.render(MOVING[-1])
        assert "inject" not in r.render(MOVING[-1]).passes  # converged: nothing is owed any more
    assert any(not np.array_equal(a, b) for a, b in zip(owed, want, strict=True))  # the deferral is real
    differ = assert_same(got, want)
    assert differ == 0, f"{differ} values differ from every's (within one fp16 step)"


def slab_rows(lattice: object, inv: object, n: int) -> np.ndarray:
    """The lattice rows (along the deferred volumes' axis) of this frame's slab, [n] bool."""
    d = inv.deferred[0]  # type: ignore[attr-defined]
    v = float(lattice.voxel_size)  # type: ignore[attr-defined]
    g0 = int(np.floor(float(lattice.origin[d.axis]) / v + SLAB_PHASE))  # type: ignore[attr-defined]
    return ((g0 + np.arange(n)) // -(-n // d.parts)) % d.parts == d.part


def bound(lattice: object, inv: object, n: int, extra: tuple = ()) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(allowed, sun region, every's region) over the lattice, [x, y, z] bool."""
    every = expected_region(lattice, inv, n)  # contains() takes the deferred volumes whole
    sun = expected_region(lattice, dataclasses.replace(inv, deferred=()), n)  # type: ignore[type-var]
    for lo, hi in extra:
        sun[tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))] = True
    rows = binary_dilation(slab_rows(lattice, inv, n), iterations=1)
    axis = inv.deferred[0].axis  # type: ignore[attr-defined]
    shape = [1, 1, 1]
    shape[axis] = n
    return sun | (every & rows.reshape(shape)), sun, every


def test_k_per_frame_work_is_the_sun_region_and_one_slab_of_the_sky(gpu: Gpu) -> None:
    with Renderer(atrium(), settings("dense", K), gpu=gpu) as r:
        r.render(STEPS[0])
        for f, t in enumerate(STEPS[1:], 1):
            r.render(t)
            inv = r.resources["shadow_invalidation"]
            assert not inv.everything and bool(inv.deferred) == (f >= K)  # the first box waits K - 1 frames
            if not inv.deferred:
                continue
            allowed, sun, every = bound(r.structure.lattice, inv, N, r.resources["voxel_attributes"].boxes)
            work = r.structure.work["voxels_injected"]
            print(f"t {t}: injected {work}, allowed {int(allowed.sum())} (sun {int(sun.sum())}, every "
                  f"{int(every.sum())} of {N ** 3})")
            assert 0 < work <= int(allowed.sum())
            assert int(allowed.sum()) <= int(sun.sum()) + (-(-N // K) + 2) * N * N  # a slab + its dilation


def test_k_bounds_the_svo_affected_leaves_the_same_way(gpu: Gpu) -> None:
    with Renderer(atrium(), settings("svo", K), gpu=gpu) as r:
        assert r.structure.segregation is not None
        for t in STEPS[:K + 1]:  # the first frame whose sky slab is due
            r.render(t)
        inv = r.resources["shadow_invalidation"]
        assert inv.deferred
        seg = r.structure.segregation
        n = 1 << seg.depth
        allowed, _, every = bound(seg.lattice, inv, n)
        objects = seg.region(dataclasses.replace(inv, deferred=(), volumes=(), bounds=()), STEPS[K])
        if objects is not None:  # the dynamic objects' boxes now, as the segregation adds them
            allowed[tuple(slice(a, b) for a, b in zip(*objects.box, strict=True))] |= objects.mask
        got = seg.region(inv, STEPS[K])
        assert got is not None
        full = np.zeros((n, n, n), bool)
        full[tuple(slice(a, b) for a, b in zip(*got.box, strict=True))] = got.mask
        print(f"svo {n}^3: region {int(full.sum())}, allowed {int(allowed.sum())}, every {int(every.sum())}")
        assert not (full & ~allowed).any() and full.sum() < every.sum()


@pytest.mark.parametrize("value", ["often", 0, 65])
def test_bad_sky_update_is_one_clear_error(value: object) -> None:
    with pytest.raises(VbctError, match="--sky-update"):
        RenderSettings.create(structure="dense", sky_update=value)
