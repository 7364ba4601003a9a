"""The SVO's static/dynamic segregation (issue 12, item 1; vbct/structures/svo/segregation.py): when an object
moves, the kept static octree gets the dynamic fragments re-inserted, and only the affected leaves are
re-injected, their bricks re-filtered and their ancestors re-mipped -- and the result equals a full rebuild at the
new pose, compared by position (the node order differs): node face values and face bricks within one fp16 step,
the leaves' integer sums bit-exact.

The region the work counters are held to is computed here from the published ``shadow_invalidation`` (the volumes'
own ``contains`` on voxel centres, every voxel the old and new boxes touch, dilated by one with SciPy:
voxel_tools.expected_region), not with the structure's code. Atrium's mover is lifted off the floor so that it
makes leaves of its own (dynamic chunks and leaves), not only adds to the floor's.

The region bound is the segregation's: with the atrium's sky on, each moved box's 24 sky volumes (vbct/passes/
sky_inject.py) reach the scene's bounds and the exact region is most of the leaves (3298 of 4847 at 32^3), so
the bound is checked with the sky off (the atrium without its sky: sun, point light) and with the sky on under
``sky_update 4`` (vbct/passes/sky_defer.py), whose frame's region is the sun's plus one slab of the sky's
(``ShadowInvalidation.on``: the deferred volumes' slab of this lattice). The other tests keep the sky on."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.ndimage import binary_dilation
from svo_positions import face_bricks, face_values, leaf_sums, walk
from voxel_tools import expected_region

from vbct.gl import Gpu
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import atrium, atrium_static
from vbct.scene.model import Animation, Keyframe, PointLight
from vbct.structures.region import dilate_cube
from vbct.structures.svo.affected import level_masks
from vbct.structures.svo.level_table import LevelTable

T0, T1 = 0.0, 1.0
# One fp16 step (llvmpipe's image stores round toward zero: 2^-10 relative; subnormals 2^-24 absolute, in the
# stored units, i.e. radiance times radiance_scale): the update runs the full build's arithmetic on the same
# inputs, so in practice it is exact.
FP16_REL, FP16_SUBNORMAL = 2.0**-10, 2.0**-24
SENTINEL = np.array([1234.0, -77.0, 0.5, 0.25], np.float16)  # no injected or filtered value is negative


def scene_with(lights: str, sky: bool = True):
    s = atrium() if sky else dataclasses.replace(atrium(), sky=None)
    keys = [Keyframe(0.0, (-6.0, 2.5, 1.5), (0, 0, 0)), Keyframe(1.0, (-4.0, 3.0, 0.5), (0, 40, 0)),
            Keyframe(2.0, (-6.0, 2.5, 1.5), (0, 0, 0))]
    mover = dataclasses.replace(s.dynamic_objects[0], animation=Animation(keys, loop=True))
    s = dataclasses.replace(s, dynamic_objects=[mover])
    if lights == "sun+point":  # a point light beside the mover: frustum volumes too
        lo, hi = s.bounds()
        above = (lo + hi) / 2 + np.array([0.0, 0.3 * (hi - lo)[1], 0.0])
        s = dataclasses.replace(s, point_lights=[PointLight(tuple(float(v) for v in above), intensity=2.0)])
    return s


def settings(n: int, sky_update: str | int = "every") -> RenderSettings:
    return RenderSettings.create(width=24, height=16, structure="svo", voxels=n, shadow_size=512,
                                 sky_update=sky_update)


def snapshot(r: Renderer) -> list[dict[str, np.ndarray]]:
    """Per depth, by cell: keys, face values, face bricks (and at the leaves the integer sums)."""
    pool = r.structure.pool
    out = []
    for lv in walk(pool):
        entry = {"key": lv["key"], "values": face_values(pool, lv["brick"]), "bricks": face_bricks(pool, lv["brick"])}
        if lv["leaf"][:1].size and lv["leaf"][0] >= 0:
            entry["sums"] = leaf_sums(pool, lv["leaf"])
        out.append(entry)
    return out


def rebuild(scene, n: int, gpu: Gpu, t: float) -> list[dict[str, np.ndarray]]:
    """A full build at ``t`` (no segregation: the octree from every fragment list, every node lit)."""
    with Renderer(scene, settings(n), gpu=gpu) as r:
        r.structure.segregation = None
        r.render(t)
        return snapshot(r)


def assert_same_by_position(got: list[dict], want: list[dict]) -> int:
    """Same occupied cells per depth, values and bricks within one fp16 step, sums bit-exact; returns how many
    values and texels are bit-identical."""
    exact = 0
    for d, (g, w) in enumerate(zip(got, want, strict=True)):
        assert np.array_equal(g["key"], w["key"]), f"depth {d}: the occupied cells differ"
        for name in ("values", "bricks"):
            tol = FP16_REL * np.abs(w[name]) + FP16_SUBNORMAL
            bad = np.abs(g[name] - w[name]) > tol
            assert not bad.any(), f"depth {d} {name}: {int(bad.sum())} beyond one fp16 step"
            exact += int((g[name] == w[name]).sum())
        if "sums" in w:
            assert np.array_equal(g["sums"], w["sums"]), f"depth {d}: leaf sums differ"
    return exact


def cells_of(keys: np.ndarray) -> np.ndarray:
    return np.stack([keys >> 20, (keys >> 10) & 0x3FF, keys & 0x3FF], axis=1)


def region_and_leaves(r: Renderer, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The reference region (bool [x, y, z]) and the occupied leaves' cells after the update."""
    inv = r.resources["shadow_invalidation"]
    assert not inv.everything and inv.boxes
    lattice = r.structure.lattice
    return expected_region(lattice, inv.on(lattice), n), cells_of(walk(r.structure.pool)[-1]["key"])


@pytest.mark.parametrize("lights, n, sky", [("sun", 64, False), ("sun+point", 32, False), ("sun+point", 32, True)])
def test_moved_object_updates_only_its_region_and_matches_a_rebuild(gpu: Gpu, lights: str, n: int, sky: bool) -> None:
    """Sky on, ``sky_update 4``: the region bound is T0 -> T1's frame (no more than one slab of the sky's region);
    the rebuild equality holds 2K - 2 = 6 still frames later (vbct/passes/sky_defer.py: a moved box's slabs wait
    K - 1 frames for the round-robin sky-map tiles, then K - 1 more), when every slab has been re-injected once."""
    scene = scene_with(lights, sky)
    want = rebuild(scene, n, gpu, T1)
    with Renderer(scene, settings(n, 4 if sky else "every"), gpu=gpu) as r:
        assert r.structure.segregation is not None
        r.render(T0)
        before = snapshot(r)
        out = r.render(T1)
        got = snapshot(r)
        work = dict(r.structure.segregation.work)
        region, leaves = region_and_leaves(r, n)
        for _ in range(2 * 4 - 2 if sky else 0):
            r.render(T1)
        settled = snapshot(r)
    assert "svo_octree" in out.passes and "svo_inject" in out.passes and "svo_mipmap_filter" in out.passes
    assert work["static_builds"] == 1 and work["dynamic_leaves"] > 0 and work["dynamic_chunks"] > 0
    exact = assert_same_by_position(settled, want)
    in_region = region[tuple(leaves.T)]
    allowed = int(in_region.sum())
    assert 0 < work["leaves_injected"] <= 1.1 * allowed, (work["leaves_injected"], allowed)
    ring = binary_dilation(region, structure=np.ones((3, 3, 3), bool))[tuple(leaves.T)]
    assert 0 < work["leaf_bricks_filtered"] <= 1.1 * int(ring.sum()), (work["leaf_bricks_filtered"], int(ring.sum()))
    assert int(ring.sum()) < 0.5 * len(leaves), (int(ring.sum()), len(leaves))  # a part: the bound means something
    # Leaves present at both poses whose value changed lie inside the region.
    common, a, b = np.intersect1d(before[-1]["key"], got[-1]["key"], return_indices=True)
    changed = np.any(before[-1]["values"][a] != got[-1]["values"][b], axis=(1, 2))
    assert changed.any()
    assert region[tuple(cells_of(common[changed]).T)].all()
    print(f"{lights} {n}^3: injected {work['leaves_injected']} of {len(leaves)} leaves (region {allowed}), bricks "
          f"{work['leaf_bricks_filtered']} (ring {int(ring.sum())}), re-mipped {work['nodes_remipped']}; "
          f"{exact} values bit-identical to the rebuild")


def test_sentinels_outside_the_region_survive(gpu: Gpu) -> None:
    """Sentinels written into leaves' node values outside the region, and into leaf bricks outside the region
    dilated by one, are still there, bit for bit, after the move back (the same old and new boxes and volumes)."""
    n = 32
    with Renderer(scene_with("sun+point"), settings(n), gpu=gpu) as r:
        r.render(T0)
        r.render(T1)
        region, _ = region_and_leaves(r, n)
        ring = binary_dilation(region, structure=np.ones((3, 3, 3), bool))
        pool = r.structure.pool
        leaf = walk(pool)[-1]
        cells = cells_of(leaf["key"])
        rng = np.random.default_rng(7)
        value_picks = rng.choice(np.flatnonzero(~region[tuple(cells.T)]), 32, replace=False)
        brick_picks = rng.choice(np.flatnonzero(~ring[tuple(cells.T)]), 32, replace=False)
        cx, cy, _ = pool.brick_cols
        for b in leaf["brick"][value_picks]:
            for f in range(6):
                pool.node_faces.write(SENTINEL.tobytes(), viewport=(int(b % cx + f * cx), int(b // cx % cy),
                                                                    int(b // (cx * cy)), 1, 1, 1))
        for b in leaf["brick"][brick_picks]:
            ox, oy, oz = 2 * (b % cx), 2 * (b // cx % cy), 2 * (b // (cx * cy))
            pool.bricks.write(np.tile(SENTINEL, 8).tobytes(), viewport=(int(ox), int(oy), int(oz), 2, 2, 2))  # face 0
        r.render(T0)
        assert r.structure.pool is pool
        values = face_values(pool, leaf["brick"][value_picks])
        bricks = face_bricks(pool, leaf["brick"][brick_picks])[:, 0]
        injected = r.structure.segregation.work["leaves_injected"]
    assert injected > 0
    assert np.array_equal(values, np.broadcast_to(SENTINEL.astype(np.float32), values.shape))
    assert np.array_equal(bricks, np.broadcast_to(SENTINEL.astype(np.float32), bricks.shape))


def test_reserve_overflow_rebuilds_with_room_and_matches(gpu: Gpu) -> None:
    """Past the reserved dynamic room the pool is rebuilt with more and the frame still matches a rebuild."""
    n = 32
    scene = scene_with("sun")
    want = rebuild(scene, n, gpu, T1)
    with Renderer(scene, settings(n), gpu=gpu) as r:
        r.structure.segregation._initial_reserve = lambda dynamic: (1, 1)
        r.render(T1)
        got = snapshot(r)
        work = r.structure.segregation.work
        pool = r.structure.pool
    assert work["static_builds"] == 2 and pool.reserve_leaves > work["dynamic_leaves"] > 1
    assert_same_by_position(got, want)


def test_a_still_scene_builds_as_before(gpu: Gpu) -> None:
    """No dynamic object: no segregation (the octree is built once, from every list, exactly sized)."""
    with Renderer(atrium_static(), settings(32), gpu=gpu) as r:
        r.render(T0)
        assert r.structure.segregation is None
        assert r.structure.pool.reserve_chunks == 0 and r.structure.pool.reserve_leaves == 0


def test_dynamic_list_past_its_room_is_counted_again(gpu: Gpu) -> None:
    """The movers are appended into last frame's list while they fit; past its room they are counted and the
    list sized again (fragments.py ``_append_again``), and the frame still matches a rebuild."""
    n = 32
    scene = scene_with("sun")
    want = rebuild(scene, n, gpu, T1)
    with Renderer(scene, settings(n), gpu=gpu) as r:
        r.render(T0)
        lists = r.structure.fragments.dynamic_lists
        assert len(lists) == 1 and lists[0].count > 1
        lists[0].buffer = r.structure.kernels.buffer(lists[0].name[len("svo_"):], 16)  # room for one fragment
        r.render(T1)
        got = snapshot(r)
        again = r.structure.fragments.dynamic_lists[0]
        room, count = again.buffer.size // 16, again.count
    assert room >= count > 1
    assert_same_by_position(got, want)


def test_selection_lists_the_marked_cells_occupied_nodes(gpu: Gpu) -> None:
    """The top-down selection (svo_select.comp SVO_SELECT_CELLS) against a CPU walk of the pool: per depth, the
    value and brick lists hold, as sets and without duplicates, exactly the occupied nodes whose cell the masks
    mark (affected.level_masks, bit 0 / bit 1), static and dynamic nodes alike."""
    n = 32
    with Renderer(scene_with("sun+point", sky=False), settings(n), gpu=gpu) as r:
        r.render(T0)
        r.render(T1)
        seg = r.structure.segregation
        sel, region = seg.selection, seg.affected.region
        assert sel is not None and region is not None
        levels = walk(r.structure.pool)
        values = np.frombuffer(sel.value_list.read(), np.uint32)
        bricks = np.frombuffer(sel.brick_list.read(), np.uint32)
        dynamic_seen = 0
        for d, ((lo, hi), byte) in enumerate(level_masks(region, seg.depth)):
            cells = cells_of(levels[d]["key"])
            inside = np.all((cells >= lo) & (cells < hi), axis=1)
            bits = np.zeros(len(cells), np.uint8)
            bits[inside] = byte[tuple((cells[inside] - np.asarray(lo)).T)]
            for bit, listed, count in ((1, values, sel.values[d]), (2, bricks, sel.bricks[d])):
                got = listed[int(sel.base[d]):int(sel.base[d]) + int(count)]
                want = levels[d]["node"][(bits & bit) != 0]
                assert len(got) == len(np.unique(got)), f"depth {d}: a node listed twice"
                assert np.array_equal(np.sort(got), np.sort(want)), f"depth {d} bit {bit}"
            dynamic_seen += int(np.sum(levels[d]["node"][(bits & 1) != 0] >= r.structure.pool.node_count))
        assert dynamic_seen > 0 and sel.values[-1] > 0  # dynamic nodes were among those selected


@pytest.mark.parametrize("radius", [1, 2])
def test_separable_dilation_equals_scipy(radius: int) -> None:
    """region.dilate_cube (three 1-D passes; the region and the level masks use it every frame) gives SciPy's
    cube dilation bit for bit, thin boxes and edges included."""
    rng = np.random.default_rng(12)
    for shape in [(1, 1, 1), (1, 5, 3), (2, 7, 9), (13, 4, 6), (30, 11, 17)]:
        for density in (0.01, 0.2):
            mask = rng.random(shape) < density
            want = binary_dilation(mask, structure=np.ones((2 * radius + 1,) * 3, bool))
            assert np.array_equal(dilate_cube(mask, radius), want), (shape, density)


def test_level_table_updated_over_the_movers_equals_a_whole_build(gpu: Gpu) -> None:
    """The tracer's level table (level_table.py), updated each move over the dynamic objects' boxes (this frame's
    and last frame's), equals the table built whole from the pool -- moving there and back, with a table depth
    above the leaves (3 of 6) and at them -- and it lists dynamic nodes (the mover makes leaves of its own). At 64^3
    the mover's boxes at T0 and T1 differ: last frame's cells must be redone too."""
    n = 64
    with Renderer(scene_with("sun", sky=False), settings(n), gpu=gpu) as r:
        st = r.structure
        assert st.traversal == "table"
        for table_depth in (6, 3):
            st.level_table.table_depth = table_depth
            st.level_table.pool = None  # rebuilt whole at the next build
            for t in (T0, T1, T0, 0.5, 1.7):  # the first one builds whole (the boxes kept for the next)
                r.render(t)
                got = np.frombuffer(st.level_table.buffer.read(), np.uint32).copy()
                whole = LevelTable(st.kernels, st.depth)
                whole.table_depth = table_depth
                whole.build(st.pool)
                want = np.frombuffer(whole.buffer.read(), np.uint32)
                assert np.array_equal(got, want), (table_depth, t, int((got != want).sum()))
                if table_depth == 6:  # down to the leaves: dynamic nodes (after the static ones) are listed
                    assert (want[want != 0xFFFFFFFF] >= st.pool.node_count).any()
            assert st.level_table.work["level_table_cells"] < want.size  # the update covered a part only
        assert st.segregation.work["dynamic_leaves"] > 0
