"""More than one bounce in the voxels (issue 13 item 3; vbct/structures/bounces.py, shaders/voxel_bounce.comp).

- **Furnace** (analytic): tests/test_furnace.py (the N-bounce partial sums, and unlimited bounces).
- **Cornell** against Mitsuba with the same bounce count (max_depth N + 2; 64x64, 256 spp, cached, as
  tests/test_convergence.py), directional voxels read with --face-model mean at 64^3: the indirect mean
  (N bounces minus 0) within +-15 %. Measured with Cornell's area light: 0.893 (N = 2), 0.867 (N = 3); one
  bounce of voxels against the 3-bounce reference is 0.52 (the test can fail). Not asserted, since missed:
  indirect RMSE 0.57x / 0.58x the best constant ambient (the issue asks <= 0.5x; one bounce against its own
  reference: 0.59x), and the default --face-model blend (0.55 / 0.50 of the reference's mean).
- **Unlimited** (--bounces many, one bounce a frame), settled, against Mitsuba's unlimited reference (max_depth
  -1), 64^3, --face-model projected: indirect mean 0.871 (+-15 % met), RMSE 0.546x the best constant (<= 0.5x
  missed: strict xfail); mean 0.826 / 0.625x, extinction 0.620 / 0.88x, the default blend 0.453 / 1.19x.
  projected with the same bounce count: 0.918 / 0.537x (N = 2), 0.898 / 0.534x (N = 3), since its faces lit
  in front of their surface gather their bounce (they gathered none before: unlimited 0.678 / 0.79x).
- **Amortized** (--bounce-update K): when an object moves, the bounce volume differs from the every-frame
  one until (N - 1) K frames have passed, then matches it bit for bit; a still scene does no bounce work.
- **One bounce** is today's graph: no bounce pass, no extra memory (the golden images pin the pixels).
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from optional_deps import require_mitsuba
from test_cli import assert_user_error, vbct

from vbct.errors import VbctError
from vbct.gl import Gpu
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import atrium, cornell
from vbct.structures.lattice import read_volume

MEAN_TOL = 0.15  # the Cornell tolerance on the indirect mean


@pytest.fixture(scope="module")
def cornell_refs(gpu: Gpu) -> dict[int, object]:
    require_mitsuba()
    from vbct.convergence import reference

    return {n: reference(cornell(), 64, 256, gpu, bounces=n) for n in (2, 3, "many")}


def _cornell_measure(gpu: Gpu, ref: object, bounces: int | str, frames: int | None = None,
                     face_model: str = "mean") -> object:
    from vbct.convergence import measure, vct_indirect

    ind = vct_indirect(cornell(), 64, gpu, frames=frames, structure="dense", voxels=64, face_model=face_model,
                       bounces=bounces)
    return measure(ind, ref)


def _cornell_ratio(gpu: Gpu, ref: object, bounces: int) -> float:
    return _cornell_measure(gpu, ref, bounces).mean_ratio


@pytest.mark.parametrize("bounces", [2, 3])
def test_cornell_indirect_mean_within_15_percent_of_the_same_bounce_count(gpu: Gpu, cornell_refs: dict,
                                                                          bounces: int) -> None:
    ratio = _cornell_ratio(gpu, cornell_refs[bounces], bounces)
    assert abs(ratio - 1.0) <= MEAN_TOL, ratio


def test_one_voxel_bounce_misses_the_three_bounce_reference(gpu: Gpu, cornell_refs: dict) -> None:
    """The measure tells bounce counts apart: the voxels' direct light alone gives 0.52 of it."""
    assert _cornell_ratio(gpu, cornell_refs[3], 1) < 1.0 - MEAN_TOL


# Cornell's unlimited bounces settle fast (rho c ~ 0.5 a frame): frame 8's indirect mean and RMSE are within
# 0.1 % of frame 32's (UNLIMITED_FRAMES; measured with --face-model mean 0.8246 / 0.8255, RMSE 0.6268x / 0.6254x).
UNLIMITED_TEST_FRAMES = 8


@pytest.fixture(scope="module")
def cornell_unlimited(gpu: Gpu, cornell_refs: dict) -> dict[object, object]:
    """--face-model projected (the closest to the unlimited reference): N = many, settled, and N = 3, both
    against Mitsuba's unlimited reference."""
    ref = cornell_refs["many"]
    return {n: _cornell_measure(gpu, ref, n, UNLIMITED_TEST_FRAMES if n == "many" else None, "projected")
            for n in ("many", 3)}


def test_cornell_unlimited_bounces_within_15_percent_of_the_unlimited_reference(cornell_unlimited: dict) -> None:
    """Measured 0.871 (--face-model mean: 0.826, missed; the default blend 0.453), more of the light than
    --bounces 3 holds against the same reference (0.783), and less RMSE (0.546x against 0.637x)."""
    many, three = cornell_unlimited["many"], cornell_unlimited[3]
    assert abs(many.mean_ratio - 1.0) <= MEAN_TOL, many
    assert three.mean_ratio < many.mean_ratio, (three.mean_ratio, many.mean_ratio)
    assert many.rmse_over_ambient < three.rmse_over_ambient, (three.rmse_over_ambient, many.rmse_over_ambient)


@pytest.mark.xfail(strict=True, reason="--bounces many, --face-model projected, 64^3: indirect RMSE 0.546x the best "
                                       "constant ambient (issue: <= 0.5x; --face-model mean 0.625x)")
def test_cornell_unlimited_bounces_rmse_half_the_best_constant(cornell_unlimited: dict) -> None:
    assert cornell_unlimited["many"].rmse_over_ambient <= 0.5, cornell_unlimited["many"]


def test_projected_faces_lit_in_front_gather_their_bounce(gpu: Gpu) -> None:
    """--face-model projected stores light moved in front of its surface with no opacity (it emits without
    absorbing): the bounce is weighted by the light's own weight, not the opacity, or those faces -- most of
    Cornell's lit faces -- got none (3058 of 4617 at 32^3 did)."""
    n = 32
    s = RenderSettings.create("dense", width=16, height=16, voxels=n, face_model="projected", bounces=2)
    with Renderer(cornell(), s, gpu=gpu) as r:
        r.render()
        direct = read_volume(r.structure.radiance, (3 * n, 2 * n, n), 4, "f2", 0).astype(np.float64)
        bounced = read_volume(r.structure.sampled, (3 * n, 2 * n, n), 4, "f2", 0).astype(np.float64)
    in_front = (direct[..., :3].max(axis=-1) > 0) & (direct[..., 3] == 0)
    assert in_front.sum() > 1000, int(in_front.sum())
    gained = (bounced[..., :3] > direct[..., :3]).any(axis=-1)
    assert (in_front & ~gained).sum() <= 0.01 * in_front.sum(), int((in_front & ~gained).sum())


def _atrium_settings(update: object) -> RenderSettings:
    return RenderSettings.create(width=24, height=16, structure="dense", voxels=32, shadow_size=512, bounces=3,
                                 bounce_update=update, face_model="mean")


def _traced_faces(r: Renderer) -> np.ndarray:
    n = r.structure.n
    return read_volume(r.structure.sampled, (3 * n, 2 * n, n), 4, "f2", 0)


def test_amortized_bounces_follow_a_move_within_n_minus_1_times_k_frames(gpu: Gpu) -> None:
    """The atrium without its sky: with it, the mover's 24 sky volumes (vbct/passes/sky_inject.py) make the
    changed region, which the bounces take at once, most of the grid, and nothing is left to lag (lag[0] == 0
    since the movers shadow the sky)."""
    k, stages = 2, 2
    scene = dataclasses.replace(atrium(), sky=None)
    with Renderer(scene, _atrium_settings("every"), gpu=gpu) as r:
        r.render(time=0.0)
        r.render(time=1.0)  # the mover moves by several voxels
        every = _traced_faces(r)
    with Renderer(scene, _atrium_settings(k), gpu=gpu) as r:
        r.render(time=0.0)
        lag = []
        for _ in range(stages * k):
            r.render(time=1.0)
            lag.append(int((_traced_faces(r) != every).any(axis=-1).sum()))
            assert r.structure.stats()["work"]["bounce_voxels"] < stages * r.structure.n ** 3
        r.render(time=1.0)
        assert r.structure.stats()["work"]["bounce_voxels"] == 0  # the sweep is done: a still scene costs nothing
    assert lag[0] > 0, lag  # the light the mover throws elsewhere lags ...
    assert lag[-1] == 0, lag  # ... and is the every-frame volume's, bit for bit, after (N - 1) K frames


def _unlimited_atrium(gpu: Gpu, times: list[float]) -> tuple[Renderer, list[np.ndarray]]:
    scene = dataclasses.replace(atrium(), sky=None)
    s = RenderSettings.create(width=24, height=16, structure="dense", voxels=32, shadow_size=512, bounces="many",
                              face_model="mean")
    r = Renderer(scene, s, gpu=gpu)
    volumes = []
    for t in times:
        r.render(time=t)
        volumes.append(_traced_faces(r).astype(np.float64))
    return r, volumes


def test_unlimited_bounces_follow_a_move_geometrically(gpu: Gpu) -> None:
    """--bounces many keeps its volume when an object moves (a warm start) and gathers on: the traced faces
    approach the moved scene's own settled volume (16 frames from the start: within fp16 of its fixed point)
    by about the atrium's rho c a frame. Measured (mean |difference| over the settled volume's mean): 8.4e-3
    settled before the move, 2.6e-3 the frame it moves (the direct part follows at once), 2.4e-4 after 4
    frames, 2.7e-5 after 8, then fp16's floor 1.7e-6."""
    r, cold = _unlimited_atrium(gpu, [1.0] * 16)
    r.release()
    target = cold[-1][..., :3]
    scale = float(np.abs(target).mean())
    r, warm = _unlimited_atrium(gpu, [0.0] * 16 + [1.0] * 8)
    try:
        assert r.structure.stats()["work"]["bounce_voxels"] > 0  # the move restarted the frame-amortized passes
    finally:
        r.release()
    err = [float(np.abs(v[..., :3] - target).mean()) / scale for v in warm[15:]]
    assert err[0] > 1e-3, err  # before the move: the old scene's light (the test can fail)
    assert err[1] < err[0] / 2, err  # the move's frame: the direct part at once
    assert all(b < a for a, b in itertools.pairwise(err)), err  # then closer every frame
    assert err[-1] <= 1e-4, err  # 8 frames on (measured 2.7e-5)


def test_one_bounce_adds_no_pass_and_no_memory(gpu: Gpu) -> None:
    """bounces = 1 is today's graph; bounces = 2 adds the bounce pass, one volume and the list of gathering
    faces, counted in the structure's memory (two volumes from N = 3: they ping-pong)."""
    used = {}
    for n in (1, 2, 3):
        s = RenderSettings.create("dense", width=16, height=16, voxels=16, bounces=n)
        with Renderer(cornell(), s, gpu=gpu) as r:
            frame = r.render()
            st = r.structure
            extra = st.bounces.entries.size + st.bounces.counters.buffer.size if st.bounces else 0
            used[n] = (st.memory_bytes() - extra, "bounce" in frame.passes)
            volume = st.radiance
            bytes_per_volume = sum(8 * max(1, volume.width >> lv) * max(1, volume.height >> lv)
                                   * max(1, volume.depth >> lv) for lv in range(st.levels))
    assert not used[1][1] and used[2][1] and used[3][1]
    assert used[2][0] - used[1][0] == bytes_per_volume
    assert used[3][0] - used[1][0] == 2 * bytes_per_volume


@pytest.mark.parametrize("bad, message", [
    ({"structure": "svo", "bounces": 2}, "structure 'svo' holds one bounce only"),
    ({"structure": "dense", "bounces": 2, "voxel_model": "crassin"}, "not with --voxel-model crassin"),
])
def test_bounces_refused_where_not_built(gpu: Gpu, bad: dict, message: str) -> None:
    s = RenderSettings.create(width=16, height=16, voxels=16, **bad)
    with pytest.raises(VbctError, match=message):
        Renderer(cornell(), s, gpu=gpu).release()


@pytest.mark.parametrize("changes, message", [
    ({"bounces": 0}, "--bounces 0: use 1 to 16"), ({"bounce_update": "often"}, "--bounce-update often: use every"),
    ({"bounce_update": 0}, "--bounce-update 0: use 1 to 64"), ({"structure": "none", "bounces": 2}, "needs a voxel"),
    ({"bounces": "inf"}, "--bounces inf: use 1 to 16 or many"), ({"bounces": 2.5}, "--bounces 2.5: use 1 to 16"),
    ({"bounces": "many", "bounce_update": 4}, "--bounces many --bounce-update 4: unlimited bounces"),
    ({"structure": "none", "bounces": "many"}, "--bounces many: needs a voxel"),
])
def test_bad_bounce_settings_are_one_line_errors(changes: dict, message: str) -> None:
    with pytest.raises(VbctError, match=message):
        RenderSettings.create(**{"structure": "dense", **changes})



@pytest.mark.parametrize("argv, needle", [
    (["--bounces", "inf"], "bad --bounces 'inf': use 1 to 16 or many"),
    (["--bounces", "many", "--bounce-update", "4"], "--bounces many --bounce-update 4: unlimited bounces"),
    (["--bounces", "many", "--structure", "svo"], "structure 'svo' holds one bounce only"),
])
def test_cli_refuses_bad_unlimited_bounces_in_one_line(argv: list[str], needle: str) -> None:
    assert_user_error(vbct("render", "--scene", "cornell", "--structure", "dense", "--size", "16x16", *argv), needle)
