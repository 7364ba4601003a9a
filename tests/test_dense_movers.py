"""Dense movers by replay (vbct/structures/dense_movers.py): each object's contribution is recorded when it is
added and removed by replaying the record, not by rasterizing the old pose again. Held to the former path
(``structure.movers = None``: subtract by re-rasterizing) over several frames of atrium's mover, which turns
and crosses voxels: the integer sums and every stored radiance texel bit-identical each frame, and the
fragment counters showing the raster work saved -- exactly the old pose's fragments, frame by frame."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vbct.gl import Gpu
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import atrium
from vbct.scene.model import Animation, DynamicObject, Keyframe, Scene
from vbct.structures import dense_movers
from vbct.structures.lattice import read_volume

N = 32
TIMES = (0.0, 0.4, 1.0, 1.7, 2.5, 4.0, 0.4)  # turning and crossing voxels; the last goes back


def settings(model: str, coverage: str) -> RenderSettings:
    return RenderSettings.create(width=24, height=16, structure="dense", voxels=N, shadow_size=512,
                                 voxel_model=model, coverage=coverage)


def state(r: Renderer) -> tuple[np.ndarray, np.ndarray]:
    """(every accumulator channel, level 0 of the radiance as stored)."""
    s = r.structure
    acc = np.stack([s.read_accumulator(c) for c in range(s.accumulators.channels)])
    size = (3 * N, 2 * N, N) if s.faces else (N, N, N)
    return acc, read_volume(s.radiance, size, 4, "f2", 0)


def two_movers() -> Scene:
    """The atrium with a second mover (the first's box on another path): two raster tiles (mover_tiles)."""
    scene = atrium()
    first = scene.dynamic_objects[0]
    keys = [Keyframe(0.0, (4.0, 0.35, -1.5), (0, 0, 0)), Keyframe(2.0, (1.0, 1.2, 0.5), (30, 90, 0)),
            Keyframe(4.0, (4.0, 0.35, -1.5), (0, 180, 0))]
    second = DynamicObject("mover2", first.parts, Animation(keys, loop=True))
    return dataclasses.replace(scene, dynamic_objects=[first, second])


def run(model: str, coverage: str, gpu: Gpu, replay: bool, scene: Scene | None = None
        ) -> list[tuple[np.ndarray, np.ndarray, dict]]:
    out = []
    with Renderer(scene or atrium(), settings(model, coverage), gpu=gpu) as r:
        if not replay:
            r.structure.movers = None
        for t in TIMES:
            r.render(t)
            out.append((*state(r), dict(r.structure.work)))
    return out


@pytest.mark.parametrize(("model", "coverage"), [("directional", "conservative"), ("isotropic", "conservative"),
                                                 ("isotropic", "msaa")])
def test_replay_equals_re_rasterizing_the_old_pose(gpu: Gpu, model: str, coverage: str) -> None:
    replayed, rerastered = run(model, coverage, gpu, True), run(model, coverage, gpu, False)
    for k, ((acc, rad, work), (want_acc, want_rad, want_work)) in enumerate(zip(replayed, rerastered, strict=True)):
        assert np.array_equal(acc, want_acc), f"frame {k}: sums differ in {int((acc != want_acc).any(0).sum())} voxels"
        assert np.array_equal(rad, want_rad), f"frame {k}: radiance differs"
        assert want_work["replayed_voxels"] == 0
        if k == 0:
            continue
        assert work["replayed_voxels"] > 0
        # The former path rasterized the old pose again: exactly the fragments the replayed path emitted for it
        # the frame before (same pose, same clip box); frame 0's count holds the static scene too.
        if k >= 2:
            assert want_work["fragments"] == work["fragments"] + replayed[k - 1][2]["fragments"], k
        assert 0 < work["fragments"] < want_work["fragments"], k


def test_records_grow_and_release(gpu: Gpu, monkeypatch: pytest.MonkeyPatch) -> None:
    """Records sized to the first box only (no slack): the turning box outgrows them; they are replaced through
    GpuMemory (the old ones released) and the sums still equal the former path's."""
    monkeypatch.setattr(dense_movers, "BOX_SLACK_VOXELS", -10**6)
    replayed = []
    with Renderer(atrium(), settings("isotropic", "conservative"), gpu=gpu) as r:
        for t in TIMES:
            r.render(t)
            replayed.append(state(r)[0])
        movers = r.structure.movers
        assert movers is not None and movers.grown > 0
        names = [name for _, group, name in gpu.memory.live_objects() if group == "dense" and name.startswith("mover")]
        side = movers.records[0].side
    assert sorted(names) == ["mover0_record0", "mover0_record1"]  # the replaced ones released
    assert not [name for _, _, name in gpu.memory.live_objects() if name.startswith("mover")]  # and with the renderer
    assert side < N
    want = [a for a, _, _ in run("isotropic", "conservative", gpu, False)]
    for k, (got, ref) in enumerate(zip(replayed, want, strict=True)):
        assert np.array_equal(got, ref), k


def test_mover_tiles_balance_triangles_and_leave_a_lone_object_in_the_usual_raster() -> None:
    assert dense_movers.mover_tiles([]) == []
    assert dense_movers.mover_tiles([12]) == [(0, 1)]
    # Sponza's bunny, teapot and small bunny: the bunny alone, the other two together.
    assert dense_movers.mover_tiles([16301, 6320, 3851]) == [(0, 2), (1, 2), (1, 2)]
    assert dense_movers.mover_tiles([5, 5, 5, 5], tiles=3) == [(0, 3), (1, 3), (2, 3), (0, 3)]


def test_two_movers_in_two_tiles_replay_equals_re_rasterizing(gpu: Gpu) -> None:
    """Each object keeps its tile, so the replayed and re-rasterized paths still agree bit for bit."""
    scene = two_movers()
    replayed, rerastered = run("directional", "conservative", gpu, True, scene), \
        run("directional", "conservative", gpu, False, scene)
    for k, ((acc, rad, _), (want_acc, want_rad, _)) in enumerate(zip(replayed, rerastered, strict=True)):
        assert np.array_equal(acc, want_acc), k
        assert np.array_equal(rad, want_rad), k


def test_a_mover_in_another_tile_gets_the_same_fragments(gpu: Gpu) -> None:
    """Tile 1 of 2 against the usual raster (tile 0 of 1), isotropic sums: the same fragments (counters, the
    coverage channel bit for bit); an attribute may differ in its last float bit, so a quantised channel may
    differ by at most one 8-bit step per fragment: |a - b| <= the voxel's coverage weight."""
    sums = []
    for tiles in ([(0, 1)], [(1, 2)]):
        with Renderer(atrium(), settings("isotropic", "conservative"), gpu=gpu) as r:
            r.structure.mover_tiles = tiles
            for t in TIMES[:4]:
                r.render(t)
            s = r.structure
            sums.append((np.stack([s.read_accumulator(c) for c in range(s.accumulators.channels)]).astype(np.int64),
                         s.work["fragments"]))
    (a, frags_a), (b, frags_b) = sums
    assert frags_a == frags_b > 0
    weight = 6  # ACC_WEIGHT (common/voxel_accumulators.glsl, isotropic)
    assert np.array_equal(a[weight], b[weight])
    diff = (a - b + 2 ** 31) % 2 ** 32 - 2 ** 31  # modular sums: the signed difference
    assert np.all(np.abs(diff) <= a[weight][None])
