"""The GPU sparse voxel octree (vbct/structures/svo/) against the NumPy contract (svo_reference.py): pool
layout index by index, neighbours, node values and every brick texel, impulse and ramp responses, exact leaf
averaging under heavy contention, exact pool sizing, sampling and rendering against the dense structure."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import svo_tools as tools
from voxel_tools import doubled_light

from vbct.errors import VbctError
from vbct.gl import Gpu
from vbct.gpu_scene import GpuScene
from vbct.passes.base import Frame
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import cornell, plane
from vbct.structures import svo_reference as ref
from vbct.structures import svo_reference_bricks as bref
from vbct.structures.base import LatticeUpdate
from vbct.structures.dense import DenseStructure
from vbct.structures.probe import probe_samples
from vbct.structures.svo import THESIS_PASSES, SvoStructure

# Bricks are stored as RGBA16F: one float -> fp16 conversion, which llvmpipe rounds toward zero, so up to one
# ulp = 2^-10 relative (plus the fp16 subnormal spacing near 0). Node values are float32 sums of at most
# 8^D equal-weight terms: 1e-6 relative.
FP16_REL = 2.0**-10
FP16_ABS = 2.0**-24
F32_REL = 1e-6


@pytest.fixture()
def make(gpu: Gpu):
    made: list = []

    def build(n: int = 16, **options) -> SvoStructure:
        gs = GpuScene(gpu, plane())
        s = SvoStructure(gpu, gs, RenderSettings.create(structure="svo", voxels=n, voxel_model="isotropic", **options))
        made.append((s, gs))
        return s

    yield build
    for s, gs in made:
        s.release()
        gs.release()


def sparse_shape(n: int) -> np.ndarray:
    """Cells touching only diagonally (edge/corner neighbours with empty face neighbours between), a few
    solid blocks and scattered points: the shapes where a 6-neighbour border exchange goes wrong."""
    pts = [(1, 1, 1), (2, 2, 2), (3, 1, 2), (7, 7, 7), (8, 8, 8), (8, 6, 7), (0, 0, 15), (15, 15, 15),
           (5, 10, 3), (6, 11, 3), (6, 10, 4)]
    block = [(x, y, z) for x in range(10, 13) for y in range(2, 4) for z in range(9, 12)]
    rng = np.random.default_rng(7)
    rand = [tuple(int(c) for c in p) for p in rng.integers(0, n, (40, 3))]
    return np.unique(np.array(pts + block + rand, dtype=np.int64), axis=0)


def test_pool_neighbours_values_and_bricks_match_reference(make) -> None:
    n, D = 16, 4
    s = make(n)
    coords = sparse_shape(n)
    rng = np.random.default_rng(3)
    vals = rng.uniform(0.05, 1.0, (len(coords), 4)).astype(np.float32)
    p = tools.build_from_leaves(s, coords, vals)
    r = ref.build_svo_reference(coords, vals.astype(np.float64), D)
    pool = tools.read_pool(p)
    # Structure: exact, index by index (GPU allocation is a prefix sum in pool order = Morton order).
    assert p.node_count == r.node_count
    assert p.node_child.size == 4 * r.node_count  # the pool is exactly sized
    np.testing.assert_array_equal(p.occupied_counts, r.occupied_counts)
    np.testing.assert_array_equal(p.occupied_counts[:D], r.chunk_counts[:D])  # chunks allocated per level
    np.testing.assert_array_equal(p.level_offset, r.level_offset)
    np.testing.assert_array_equal(p.level_count, r.level_count)
    np.testing.assert_array_equal(pool["occupied"], r.occupied)
    np.testing.assert_array_equal(pool["child"], r.child)
    np.testing.assert_array_equal(pool["parent"], r.parent)
    np.testing.assert_array_equal(pool["neighbours"], r.neighbours)
    # Neighbour pointers: symmetric, and at the cell one step along their axis.
    nb = pool["neighbours"].astype(np.int64)
    for k in range(6):
        src = np.flatnonzero(nb[:, k])
        dst = nb[src, k]
        np.testing.assert_array_equal(nb[dst, k ^ 1], src)
        assert (r.node_coord[dst] - r.node_coord[src] == ref.NEIGHBOUR_DIRS[k]).all()
        assert (r.node_depth[dst] == r.node_depth[src]).all()
    occ = np.flatnonzero(r.occupied)
    values = tools.read_node_values(p)[pool["brick"][occ]]
    np.testing.assert_allclose(values, r.node_values[occ], rtol=F32_REL, atol=1e-9)
    # Every texel of every brick at every level (shared border texels included) = the brick rule.
    expect = bref.brick_texels(r)[occ]
    got = tools.read_bricks(p)[pool["brick"][occ]]
    np.testing.assert_allclose(got, expect, rtol=FP16_REL, atol=FP16_ABS)
    np.testing.assert_allclose(expect, bref.brick_texels_from_octree(r)[occ], rtol=1e-12, atol=1e-12)
    # ... which the classic 3-pass face exchange does not reach on this shape (why bricks gather 26).
    six = bref.brick_texels_six_neighbour_passes(r)[occ]
    assert np.abs(six - expect).max() > 0.01


def test_single_lit_voxel_gives_documented_response(make) -> None:
    n, D = 16, 4
    s = make(n)
    P = np.array([5, 10, 3])
    v = np.array([1.0, 0.5, 0.25, 1.0], np.float32)
    p = tools.build_from_leaves(s, P[None], v[None])
    r = ref.build_svo_reference(P[None], v[None].astype(np.float64), D)
    pool = tools.read_pool(p)
    bricks = tools.read_bricks(p)
    pos = bref.brick_texel_positions(r)
    for d in range(D + 1):
        nodes = r.level_nodes[d].astype(np.int64)
        assert len(nodes) == 1  # one occupied node per level
        m = D - d
        u = pos[nodes[0]] / 2.0**m
        cell = P >> m
        tent = np.prod(np.maximum(0.0, 1.0 - np.abs(u - cell - 0.5)), axis=-1)
        expect = v[None, None, None, :] * 8.0**-m * tent[..., None]
        np.testing.assert_allclose(bricks[pool["brick"][nodes[0]]], expect, rtol=FP16_REL, atol=FP16_ABS)


def test_linear_ramp_is_preserved(make) -> None:
    """A full 16^3 grid with value a + b x: box filtering keeps it linear, so every brick texel whose point is
    at least half a cell from the grid's edge (where the zero outside enters) equals a + b p_x, and trilinear
    sampling of the leaves at random interior points (lod 0) returns the ramp."""
    n, D = 16, 4
    s = make(n)
    g = np.stack(np.meshgrid(*(np.arange(n),) * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    a, b = 0.125, 1.0 / 32

    def f(x: np.ndarray) -> np.ndarray:
        return a + b * x

    vals = np.zeros((len(g), 4), np.float32)
    vals[:, 0] = f(g[:, 0] + 0.5)  # cell centre value
    vals[:, 3] = 1.0
    sp = tools.build_from_leaves(s, g, vals)
    r = ref.build_svo_reference(g, vals.astype(np.float64), D)
    pool = tools.read_pool(sp)
    bricks = tools.read_bricks(sp)
    pos = bref.brick_texel_positions(r)
    for d in range(D + 1):
        nodes = r.level_nodes[d].astype(np.int64)
        sd = 2.0 ** (D - d)
        p = pos[nodes]
        inner = ((p >= sd / 2) & (p <= n - sd / 2)).all(axis=-1)
        got = bricks[pool["brick"][nodes]]
        np.testing.assert_allclose(got[..., 0][inner], f(p[..., 0][inner]), rtol=FP16_REL, atol=FP16_ABS)
        np.testing.assert_allclose(got[..., 3][inner], 1.0, rtol=FP16_REL)
    rng = np.random.default_rng(5)
    leaf_pts = rng.uniform(0.5, n - 0.5, (200, 3))
    world = s.lattice.origin + leaf_pts * s.lattice.voxel_size
    out = probe_samples(s.gpu, s, world, np.full(len(world), s.voxel_size()))
    # fp16 texels (2^-10) and llvmpipe's filtering weights (8-bit fractions: 2^-9 of a texel step of b/2)
    np.testing.assert_allclose(out[:, 0], f(leaf_pts[:, 0]), rtol=2 * FP16_REL, atol=b / 2 * 2.0**-8)


_CONTENTION = textwrap.dedent("""
    import json, sys, numpy as np
    sys.path.insert(0, TESTS)
    import svo_tools as tools
    from vbct.gl import Gpu
    from vbct.gpu_scene import GpuScene
    from vbct.renderer import RenderSettings
    from vbct.scene.builtin import plane
    from vbct.structures.svo import SvoStructure
    gpu = Gpu.create()
    s = SvoStructure(gpu, GpuScene(gpu, plane()), RenderSettings.create(structure="svo", voxels=64, coverage="binary",
                                                                    voxel_model="isotropic"))
    m = 1_000_000
    f = np.zeros((m, 4), np.uint32)
    f[:, 0] = (37 << 20) | (5 << 10) | 61
    alb = np.where(np.arange(m) < m // 2, 0, 255).astype(np.uint32)  # ordered: first half 0, then 255
    f[:, 1] = alb | (alb << 8) | (alb << 16) | (1 << 24)          # weight 1, one-sided
    f[:, 2] = 128 | (128 << 8) | (255 << 16)
    p = tools.build_from_fragments(s, f)
    sums = tools.read_leaf_sums(p)
    att = sums["attributes"]
    print(json.dumps({"occ": [int(x) for x in p.occupied_counts], "nodes": p.node_count,
                      "albedo": sums["albedo"].tolist(), "normal": sums["normal"].tolist(),
                      "position": sums["position"].tolist(), "att": att.tolist()}))
""")


def test_million_fragments_in_one_voxel_average_exactly() -> None:
    """Heavy contention (10^6 fragments on one leaf: every flag, every atomic on the same words) must finish
    -- in a subprocess with a timeout, since a hung llvmpipe dispatch cannot be interrupted in-process --
    and average exactly (integer sums)."""
    script = _CONTENTION.replace("TESTS", repr(str(Path(__file__).parent)))
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    import json

    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["occ"] == [1] * 7 and out["nodes"] == 1 + 8 * 6
    m = 1_000_000
    assert out["albedo"] == [[255 * m // 2] * 3 + [m]]  # exact sums: 127,500,000 per channel, weight 10^6
    assert out["normal"] == [[128 * m, 128 * m, 255 * m, 0]]
    assert out["position"] == [(37 << 20) | (5 << 10) | 61]
    rgba = np.frombuffer(np.array(out["att"][0][0], np.uint32).tobytes(), np.uint8)
    # mean exactly 0.5 -> 8 bits: 127.5 rounds to 128 (127 with round-half-even), opacity 1 (binary)
    assert rgba[0] in (127, 128) and rgba[0] == rgba[1] == rgba[2] and rgba[3] == 255


def test_full_grid_fits_an_exactly_sized_pool(make) -> None:
    n, D = 64, 6
    s = make(n)
    g = np.stack(np.meshgrid(*(np.arange(n),) * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    vals = np.tile(np.array([[0.5, 0.25, 0.125, 1.0]], np.float32), (len(g), 1))
    p = tools.build_from_leaves(s, g, vals)
    expect_nodes = 1 + 8 * sum(8**d for d in range(D))
    assert p.node_count == expect_nodes == 299_593
    np.testing.assert_array_equal(p.occupied_counts, [8**d for d in range(D + 1)])
    mem = s.gpu.memory.by_name("svo")
    assert mem["svo_node_child"] == mem["svo_node_parent"] == 4 * expect_nodes
    assert mem["svo_node_values"] == 16 * sum(8**d for d in range(D + 1))
    # A uniform field stays uniform (box filter of equal values) at every level.
    values = tools.read_node_values(p)
    np.testing.assert_allclose(values, vals[:1].repeat(len(values), 0), rtol=F32_REL)


def test_split_fragment_lists_build_the_same_octree(gpu: Gpu) -> None:
    """A binding cap small enough to force x slabs gives the same leaves and exact sums as one list."""
    results = []
    for cap in (None, 4 * 1024):  # the plane: ~1000 fragments = 16 KiB in one list
        gs = GpuScene(gpu, plane())
        opts = {} if cap is None else {"svo_max_list_bytes": cap}
        s = SvoStructure(gpu, gs, RenderSettings.create(structure="svo", voxels=32, voxel_model="isotropic", **opts))
        p = tools.build_octree(s, 0.0)
        sums = tools.read_leaf_sums(p)
        results.append((len(s.fragments.lists), tools.read_pool(p)["child_word"], sums["albedo"], sums["normal"],
                        sums["position"]))
        s.release()
        gs.release()
    assert results[0][0] == 1 and results[1][0] > 1
    for a, b in zip(results[0][1:], results[1][1:], strict=True):
        np.testing.assert_array_equal(a, b)


def test_leaves_equal_the_dense_voxelization(gpu: Gpu) -> None:
    """Same voxelizer, same integer scheme: the SVO's leaves are the dense grid's non-empty voxels with
    bit-identical sums."""
    gs = GpuScene(gpu, cornell())
    settings = RenderSettings.create(structure="svo", voxels=32, voxel_model="isotropic")
    s = SvoStructure(gpu, gs, settings)
    d = DenseStructure(gpu, gs, RenderSettings.create(structure="dense", voxels=32, voxel_model="isotropic"))
    try:
        p = tools.build_octree(s, 0.0)
        d.voxelizer.run(d.lattice, "accumulate", d.counters, accumulators=d.accumulators)
        weight = d.read_accumulator(6)
        sums = tools.read_leaf_sums(p)
        coords = ref.unpack_coords(sums["position"])
        assert p.leaf_total == int((weight > 0).sum())
        np.testing.assert_array_equal(weight[coords[:, 0], coords[:, 1], coords[:, 2]], sums["albedo"][:, 3])
        for c in range(3):
            np.testing.assert_array_equal(d.read_accumulator(c)[tuple(coords.T)], sums["albedo"][:, c])
            np.testing.assert_array_equal(d.read_accumulator(3 + c)[tuple(coords.T)], sums["normal"][:, c])
    finally:
        s.release()
        d.release()
        gs.release()


def test_sampling_matches_dense_at_same_leaf_resolution(gpu: Gpu) -> None:
    """sampleVoxels vs the dense structure's hardware quadrilinear sampling of the same leaves. Equal inside
    cells occupied at both depths of the quadrilinear pair; elsewhere the SVO has no node and returns 0
    where the dense chain's trilinear field still bleeds in (half a cell around occupied cells)."""
    n, D = 16, 4
    gs = GpuScene(gpu, plane())
    s = SvoStructure(gpu, gs, RenderSettings.create(structure="svo", voxels=n, voxel_model="isotropic"))
    d = DenseStructure(gpu, gs, RenderSettings.create(structure="dense", voxels=n, voxel_model="isotropic"))
    try:
        rng = np.random.default_rng(11)
        g = np.stack(np.meshgrid(*(np.arange(n),) * 3, indexing="ij"), axis=-1).reshape(-1, 3)
        blob = g[np.linalg.norm(g + 0.5 - np.array([6.0, 8.0, 9.0]), axis=1) < 4.5]
        coords = np.unique(np.concatenate([blob, sparse_shape(n)]), axis=0)
        vals = rng.uniform(0.05, 1.0, (len(coords), 4)).astype(np.float16).astype(np.float32)
        tools.build_from_leaves(s, coords, vals)
        grid = ref.dense_from_leaves(coords, vals.astype(np.float64), D)
        d.radiance.write(np.ascontiguousarray(grid.astype(np.float16).transpose(2, 1, 0, 3)).tobytes())
        frame = Frame(time=0.0, camera=gs.scene.camera, size=(8, 8))
        frame.resources["voxel_radiance"] = LatticeUpdate((((0, 0, 0), (d.n,) * 3),))  # level 0 changed
        d.mipmap(frame)
        leaf_pts = rng.uniform(0.0, n, (3000, 3))
        lods = rng.uniform(0.0, D, len(leaf_pts))
        world = s.lattice.origin + leaf_pts * s.lattice.voxel_size
        dia = s.voxel_size() * 2.0**lods
        a = probe_samples(gpu, s, world, dia)
        b = probe_samples(gpu, d, world, dia)
        l0 = np.floor(lods).astype(int)
        fine_cells = {m: {tuple(c) for c in np.unique(coords >> m, axis=0)} for m in range(D + 1)}
        both = np.array([tuple(leaf_pts[i].astype(int) >> l0[i]) in fine_cells[l0[i]] for i in range(len(l0))])
        assert both.sum() > 500
        # Both read fp16 texels with hardware filtering; the dense chain is rounded to fp16 at every level,
        # the SVO once: a few fp16 ulps of the value range.
        np.testing.assert_allclose(a[both], b[both], rtol=0, atol=4e-3)
        assert (a[~both] <= b[~both] + 4e-3).all()  # elsewhere the SVO only misses the dense bleed
        # The cached traversal and the level table return what the top-down one does along a ray of growing
        # diameter.
        t = np.linspace(0.0, 1.0, 400)
        ray = s.lattice.origin + s.lattice.voxel_size * (np.array([0.5, 1.0, 0.7]) + t[:, None] * [14.0, 13.0, 14.5])
        dia = s.voxel_size() * (0.5 + 20.0 * t)
        got = {}
        for traversal in ("cached", "table", "topdown"):
            s.traversal = traversal
            got[traversal] = tools.probe_sequence(gpu, s, ray, dia)
        s.traversal, s.level_table.table_depth = "table", 2  # a table above the leaves: samples descend below it
        s.level_table.build(s.pool)
        got["table2"] = tools.probe_sequence(gpu, s, ray, dia)
        for traversal in ("cached", "table", "table2"):
            np.testing.assert_array_equal(got[traversal], got["topdown"], err_msg=traversal)
        assert (got["table"][:, 3] > 0).sum() > 20
    finally:
        s.release()
        d.release()
        gs.release()


def test_render_equals_dense_and_reports_thesis_passes(gpu: Gpu) -> None:
    images = {}
    reports = {}
    for structure in ("dense", "svo"):
        model = {"voxel_model": "isotropic"}  # both isotropic (directional: tests/test_svo_directional.py)
        settings = RenderSettings.create(width=96, height=64, structure=structure, voxels=32, **model)
        with Renderer(cornell(), settings, gpu=gpu) as r:
            first = r.render(0.0)
            second = r.render(0.0)
            images[structure] = second.hdr
            reports[structure] = (first, second)
    first, second = reports["svo"]
    assert [p for p in first.passes if p.startswith("svo_")] == list(THESIS_PASSES)
    assert all(p in second.skipped for p in THESIS_PASSES)  # static scene: no voxel work after frame 0
    st = first.stats["svo"]
    assert st["occupied_per_level"][0] == 1 and len(st["nodes_per_level"]) == 6
    assert min(st["memory_bytes"][k] for k in ("node_pool", "brick_pool", "fragment_list")) > 0
    a, b = images["dense"], images["svo"]
    # Equal up to the SVO's missing half-cell bleed into empty cells next to surfaces and fp16 rounding:
    # measured 0.9 % mean relative difference at 64^3; bound 3 %.
    assert np.abs(a - b).mean() / a.mean() < 0.03
    assert abs(a.mean() - b.mean()) / a.mean() < 0.02


def test_light_change_reinjects_only(gpu: Gpu) -> None:
    """Doubling the light's intensity re-renders the shadow maps and reruns injection, radiance filter and
    mipmap (pass counters from the frame report), but neither the voxel list nor the octree nor the
    neighbours: the node pool is the same buffer, opacity is unchanged and radiance doubles. Radiance is
    stored as fp16 times a scale fixed at build, so it doubles up to fp16 rounding along the filter chain
    (a few roundings of 2^-11 relative: bound 2e-3) and, for the dimmest values, fp16 subnormals (absolute
    grid 2^-24 in stored units: bound 2^-23)."""
    scene = cornell()
    settings = RenderSettings.create(width=32, height=32, structure="svo", voxels=16)
    ran: list[list[str]] = []
    with Renderer(scene, settings, gpu=gpu) as r:
        ran.append([p for p in r.render(0.0).passes if p.startswith("svo_")])
        svo = r.structure
        pool, before = svo.pool.node_child, tools.read_node_values(svo.pool)
        still = r.render(0.0)
        ran.append([p for p in still.passes if p.startswith("svo_")])
        scene.point_lights = [doubled_light(p) for p in scene.point_lights]
        changed = r.render(0.0)
        ran.append([p for p in changed.passes if p.startswith("svo_")])
        after = tools.read_node_values(svo.pool)
        assert svo.pool.node_child is pool
    assert ran[0] == list(THESIS_PASSES)
    assert ran[1] == [] and "shadow" in still.skipped  # nothing changed: no voxel work at all
    assert ran[2] == ["svo_inject", "svo_radiance_filter", "svo_mipmap_insert", "svo_mipmap_filter"]
    assert "shadow" in changed.passes
    np.testing.assert_array_equal(after[:, 3], before[:, 3])  # opacity: the geometry was not rebuilt
    lit = before[:, :3] > 1e-4
    assert lit.sum() > 100
    np.testing.assert_allclose(after[:, :3], 2.0 * before[:, :3], rtol=2e-3, atol=2.0**-23)


def test_empty_and_bad_inputs(make) -> None:
    s = make(16)
    p = tools.build_from_leaves(s, np.zeros((0, 3), np.int64), np.zeros((0, 4), np.float32))
    assert p.node_count == 1 and not tools.read_pool(p)["occupied"][0]
    out = probe_samples(s.gpu, s, s.lattice.origin[None] + 4 * s.voxel_size(), [s.voxel_size()])
    assert (out == 0).all()
    with pytest.raises(VbctError, match="unique"):
        tools.build_from_leaves(s, np.array([[1, 1, 1], [1, 1, 1]]), np.ones((2, 4)))
    with pytest.raises(VbctError, match="10 bits"):
        make(2048)
    with pytest.raises(VbctError, match="power of two"):
        make(48)


def test_moving_object_revoxelizes_only_itself() -> None:
    """Atrium's mover moves between frames: the static fragment lists are kept (same buffers, not
    re-voxelized), only the dynamic object's list is rebuilt, and the octree built from both equals a fresh
    build at that time bit for bit (the leaf sums are exact integers whatever the list order)."""
    from vbct.renderer import Renderer, RenderSettings
    from vbct.scene.builtin import atrium

    settings = RenderSettings.create(width=48, height=48, structure="svo", voxels=32)
    with Renderer(atrium(), settings) as r:
        r.render(0.0)
        static = [f.buffer for f in r.structure.fragments.static_lists]
        moved = r.render(1.0)
        assert [f.buffer for f in r.structure.fragments.static_lists] == static
        assert r.structure.fragments.dynamic_lists and "svo_voxel_list" in moved.passes
        back = r.render(0.0)
    with Renderer(atrium(), settings) as fresh:
        expected = fresh.render(0.0)
    assert np.array_equal(back.hdr, expected.hdr)
