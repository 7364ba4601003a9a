"""Unit tests of the pure-NumPy oracles (vbct.structures.reference / svo_reference). No GL needed."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from vbct.structures.reference import dilate, mip_chain, quadrilinear, trilinear_sample, voxelize_triangles_sat
from vbct.structures.svo_reference import (
    MAX_DEPTH,
    NEIGHBOUR_DIRS,
    build_svo_reference,
    dense_from_leaves,
    morton_decode,
    morton_encode,
    pack_coords,
    unpack_coords,
)
from vbct.structures.svo_reference_bricks import (
    brick_texel_positions,
    brick_texels,
    brick_texels_from_octree,
    brick_texels_six_neighbour_passes,
    neighbours26_from_octree,
)

# Values are sums of a handful of float64 products of dyadic weights: errors stay at rounding level.
TOL = 1e-12


# ----------------------------------------------------------------------------------------------- voxelization


def _box_triangles(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """12 triangles of the surface of the axis-aligned box [lo, hi]."""
    c = np.array([[hi[i] if (n >> i) & 1 else lo[i] for i in range(3)] for n in range(8)])
    quads = [(0, 2, 6, 4), (1, 5, 7, 3), (0, 4, 5, 1), (2, 3, 7, 6), (0, 1, 3, 2), (4, 6, 7, 5)]
    tris = []
    for a, b, cc, d in quads:
        tris += [(c[a], c[b], c[cc]), (c[a], c[cc], c[d])]
    return np.array(tris, dtype=np.float64)


@pytest.mark.parametrize(("origin", "vs"), [((0.0, 0.0, 0.0), 1.0), ((-1.0, 0.5, 2.0), 0.25)])
def test_sat_box_surface_is_analytic_shell(origin: tuple[float, float, float], vs: float) -> None:
    # Faces on voxel-centre planes (grid units x.5) so no face touches a voxel boundary: the shell is unambiguous.
    lo_g, hi_g = np.array([2.5, 3.5, 4.5]), np.array([11.5, 9.5, 13.5])
    o = np.array(origin)
    grid = voxelize_triangles_sat(_box_triangles(o + lo_g * vs, o + hi_g * vs), o, vs, (16, 16, 16))
    expected = np.zeros((16, 16, 16), bool)
    expected[2:12, 3:10, 4:14] = True
    expected[3:11, 4:9, 5:13] = False  # interior voxels do not touch the surface
    assert np.array_equal(grid, expected)


def _clip_nonempty(tri: np.ndarray, lo: np.ndarray, hi: np.ndarray, eps: float = 1e-12) -> bool:
    """Independent exact-ish overlap test: Sutherland–Hodgman clip of the triangle against the box."""
    poly = [p for p in tri]
    for axis in range(3):
        for bound, sign in ((lo[axis], 1.0), (hi[axis], -1.0)):
            out = []
            for i, p in enumerate(poly):
                q = poly[(i + 1) % len(poly)]
                dp, dq = sign * (p[axis] - bound), sign * (q[axis] - bound)
                if dp >= -eps:
                    out.append(p)
                if (dp >= -eps) != (dq >= -eps):
                    t = dp / (dp - dq)
                    out.append(p + t * (q - p))
            poly = out
            if not poly:
                return False
    return True


def test_sat_tilted_triangles_match_clipping_and_sampling() -> None:
    rng = np.random.default_rng(7)
    n = 8
    for _ in range(12):
        tri = rng.uniform(0.3, n - 0.3, size=(3, 3))
        grid = voxelize_triangles_sat(tri[None], (0.0, 0.0, 0.0), 1.0, (n, n, n))
        # dense barycentric samples: every voxel holding a sample must be reported
        uv = rng.uniform(size=(20000, 2))
        flip = uv.sum(axis=1) > 1
        uv[flip] = 1 - uv[flip]
        pts = tri[0] + uv[:, :1] * (tri[1] - tri[0]) + uv[:, 1:] * (tri[2] - tri[0])
        hit = np.floor(pts).astype(int)
        sampled = np.zeros_like(grid)
        sampled[hit[:, 0], hit[:, 1], hit[:, 2]] = True
        assert not (sampled & ~grid).any(), "a voxel containing triangle points was not reported"
        # exact: reported set == voxels the clipped triangle is non-empty in (random triangles: no touching cases)
        clip = np.zeros_like(grid)
        for i, j, k in itertools.product(range(n), repeat=3):
            clip[i, j, k] = _clip_nonempty(tri, np.array([i, j, k], float), np.array([i + 1, j + 1, k + 1], float))
        assert np.array_equal(grid, clip)


def test_sat_many_triangles_sphere() -> None:
    # ~20k triangle UV sphere at 64³: every reported voxel is near the surface, every vertex voxel is reported.
    n_lat, n_lon = 100, 100
    th = np.linspace(0, np.pi, n_lat + 1)
    ph = np.linspace(0, 2 * np.pi, n_lon + 1)
    centre, radius = np.array([32.2, 31.7, 32.4]), 25.0
    P = centre + radius * np.stack(
        [np.sin(th)[:, None] * np.cos(ph), np.sin(th)[:, None] * np.sin(ph), np.cos(th)[:, None] + 0 * ph], axis=-1
    )
    a, b, c, d = P[:-1, :-1], P[1:, :-1], P[1:, 1:], P[:-1, 1:]
    tris = np.concatenate([np.stack([a, b, c], -2).reshape(-1, 3, 3), np.stack([a, c, d], -2).reshape(-1, 3, 3)])
    assert len(tris) == 20000
    grid = voxelize_triangles_sat(tris, (0.0, 0.0, 0.0), 1.0, (64, 64, 64))
    ijk = np.argwhere(grid)
    dist = np.abs(np.linalg.norm(ijk + 0.5 - centre, axis=1) - radius)
    # a voxel touching the mesh has its centre within half a diagonal (0.866) of it; the mesh lies within the
    # chord sagitta r(1-cos(π/100)) ≈ 0.012 inside the sphere
    assert dist.max() <= np.sqrt(3) / 2 + 0.02
    v = np.floor(P.reshape(-1, 3)).astype(int)
    assert grid[v[:, 0], v[:, 1], v[:, 2]].all()
    # a closed surface is 6-separating: the centre must not be connected to the outside -> shell is at least
    # everywhere as thick as the 6-neighbour walk needs; check a cheap proxy: every radial ray crosses it
    for dirn in np.random.default_rng(1).normal(size=(50, 3)):
        dirn /= np.linalg.norm(dirn)
        ts = np.arange(0, 31, 0.05)
        cells = np.floor(centre + ts[:, None] * dirn).astype(int)
        assert grid[cells[:, 0], cells[:, 1], cells[:, 2]].any()


def test_dilate() -> None:
    m = np.zeros((7, 7, 7), bool)
    m[3, 3, 3] = True
    assert np.array_equal(np.argwhere(dilate(m, 1)), np.argwhere(np.pad(np.ones((3, 3, 3), bool), 2)))
    assert dilate(m, 2).sum() == 125
    m[:] = False
    m[0, 0, 6] = True
    assert dilate(m, 1).sum() == 8  # clipped at the corner, no wrap-around
    assert not dilate(m, 1)[6, 6, 0]


# ----------------------------------------------------------------------------------------------- mip chain


def test_mip_chain_impulse() -> None:
    v = np.zeros((8, 8, 8, 4))
    val = np.array([0.5, 0.25, 0.125, 1.0])
    v[5, 2, 7] = val
    chain = mip_chain(v)
    assert [c.shape[0] for c in chain] == [8, 4, 2, 1]
    for level, c in enumerate(chain):
        expected = np.zeros_like(c)
        expected[5 >> level, 2 >> level, 7 >> level] = val / 8**level
        np.testing.assert_allclose(c, expected, atol=TOL)


def _ramp(points: np.ndarray) -> np.ndarray:
    # one linear function per channel
    A = np.array([[0.3, -0.2, 0.1], [0.05, 0.4, 0.0], [-0.1, 0.0, 0.25], [0.02, 0.03, 0.04]])
    return points @ A.T + np.array([1.0, 2.0, 3.0, 4.0])


def test_mip_chain_and_sampling_preserve_linear_ramp() -> None:
    n, vs, origin = 16, 0.5, np.array([-2.0, 1.0, 0.25])
    idx = np.stack(np.meshgrid(*(np.arange(n),) * 3, indexing="ij"), axis=-1)
    chain = mip_chain(_ramp(origin + (idx + 0.5) * vs))
    # box average of a linear function = its value at the box centre
    for level, c in enumerate(chain):
        m = n >> level
        li = np.stack(np.meshgrid(*(np.arange(m),) * 3, indexing="ij"), axis=-1)
        np.testing.assert_allclose(c, _ramp(origin + (li + 0.5) * vs * 2**level), atol=1e-12)
    # trilinear inside the texel-centre hull reproduces the ramp; lod 2.3 needs points half a level-3 voxel in
    rng = np.random.default_rng(3)
    pts = origin + rng.uniform(2 * vs * 4, (n - 8) * vs, size=(200, 3))
    np.testing.assert_allclose(trilinear_sample(chain[0], vs, origin, pts), _ramp(pts), atol=1e-12)
    np.testing.assert_allclose(quadrilinear(chain, 2.3, pts, vs, origin), _ramp(pts), atol=1e-12)
    np.testing.assert_allclose(quadrilinear(chain, np.full(200, 1.5), pts, vs, origin), _ramp(pts), atol=1e-12)


def test_trilinear_texel_centres_and_zero_border() -> None:
    a = np.random.default_rng(0).uniform(size=(4, 4, 4, 2))
    centres = (np.argwhere(np.ones((4, 4, 4))) + 0.5) * 2.0 + 1.0
    np.testing.assert_allclose(trilinear_sample(a, 2.0, (1, 1, 1), centres), a.reshape(-1, 2), atol=TOL)
    # at the volume face, half-way between the last texel centre and the border: 50% border (0) weight
    p = np.array([[1.0, 1.0 + 3.0, 1.0 + 5.0]])  # x on the boundary plane, y/z at texel centres 1 and 2
    np.testing.assert_allclose(trilinear_sample(a, 2.0, (1, 1, 1), p)[0], 0.5 * a[0, 1, 2], atol=TOL)
    assert not trilinear_sample(a, 2.0, (1, 1, 1), np.array([[-5.0, 0, 0]])).any()
    # lod mixing: lod 0.25 = 0.75 * level0 + 0.25 * level1
    chain = mip_chain(np.random.default_rng(1).uniform(size=(8, 8, 8, 1)))
    q = np.array([[3.3, 4.1, 2.7]])
    ref = 0.75 * trilinear_sample(chain[0], 1.0, (0, 0, 0), q) + 0.25 * trilinear_sample(chain[1], 2.0, (0, 0, 0), q)
    np.testing.assert_allclose(quadrilinear(chain, 0.25, q), ref, atol=TOL)
    np.testing.assert_allclose(quadrilinear(chain, 99.0, q), trilinear_sample(chain[3], 8.0, (0, 0, 0), q))


# ----------------------------------------------------------------------------------------------- octree


def test_pack_and_morton() -> None:
    c = np.array([[0, 0, 0], [1023, 5, 77], [3, 1023, 1023]])
    p = pack_coords(c)
    assert p.dtype == np.uint32 and p[1] == (1023 << 20) | (5 << 10) | 77
    assert np.array_equal(unpack_coords(p), c)
    with pytest.raises(ValueError, match="max depth 10"):
        pack_coords(np.array([[1024, 0, 0]]))
    with pytest.raises(ValueError, match="max depth is 10"):
        build_svo_reference(np.zeros((1, 3), int), np.ones((1, 4)), MAX_DEPTH + 1)
    rng = np.random.default_rng(0)
    q = rng.integers(0, 1024, size=(100, 3))
    assert np.array_equal(morton_decode(morton_encode(q)), q)
    assert np.array_equal(morton_encode(_offsets()) & np.uint64(7), np.arange(8))


def _offsets() -> np.ndarray:
    return np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)])


def test_svo_single_voxel_hand_computed() -> None:
    svo = build_svo_reference(np.array([[5, 2, 7]]), np.array([[0.5, 0.25, 0.125, 1.0]]), 3)
    assert svo.occupied_counts.tolist() == [1, 1, 1, 1]
    assert svo.chunk_counts.tolist() == [1, 1, 1, 0]
    assert svo.node_count == 25
    assert svo.level_offset.tolist() == [0, 1, 9, 17] and svo.level_count.tolist() == [1, 8, 8, 8]
    # depth1 (1,0,1) -> child 5 of root chunk (nodes 1..8) = 6; depth2 (2,1,3) -> offset (0,1,1) = child 6 of
    # chunk 1 (nodes 9..16) = 15; leaf (5,2,7) -> offset (1,0,1) = child 5 of chunk 2 (nodes 17..24) = 22
    assert [x.tolist() for x in svo.level_nodes] == [[0], [6], [15], [22]]
    assert svo.child[[0, 6, 15, 22]].tolist() == [1, 9, 17, 0]
    assert svo.parent[[0, 6, 15, 22]].tolist() == [0, 0, 6, 15]
    assert svo.node_coord[22].tolist() == [5, 2, 7] and svo.node_depth[22] == 3
    assert svo.occupied.sum() == 4 and not svo.neighbours.any()
    np.testing.assert_allclose(svo.node_values[0], [0.5 / 512, 0.25 / 512, 0.125 / 512, 1 / 512], atol=TOL)


def test_svo_full_grid_and_empty() -> None:
    q = np.argwhere(np.ones((4, 4, 4)))
    svo = build_svo_reference(q, np.ones((64, 4)), 2)
    assert svo.occupied_counts.tolist() == [1, 8, 64] and svo.chunk_counts.tolist() == [1, 8, 0]
    assert svo.node_count == 1 + 8 * 9 and svo.occupied.all()
    leaves = svo.level_nodes[2].astype(int)
    nn = (svo.neighbours[leaves] != 0).sum(axis=1)
    inner = ((svo.level_coords[2] > 0) & (svo.level_coords[2] < 3)).sum(axis=1)  # axes with both neighbours
    assert np.array_equal(nn, 3 + inner)
    empty = build_svo_reference(np.zeros((0, 3), int), np.zeros((0, 4)), 3)
    assert empty.node_count == 1 and not empty.occupied.any() and empty.occupied_counts.tolist() == [0] * 4


def _random_sparse(depth: int, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    n = 1 << depth
    # clustered blobs plus scattered voxels, with some duplicates (averaged)
    q = np.concatenate([rng.integers(0, n, size=(count, 3)), rng.integers(n // 4, n // 2, size=(count, 3))])
    q = np.concatenate([q, q[:5]])
    return q, rng.uniform(0, 1, size=(len(q), 4))


def test_svo_structure_invariants_and_neighbours() -> None:
    D = 5
    q, v = _random_sparse(D, 300, 11)
    svo = build_svo_reference(q, v, D)
    P = svo.node_count
    assert P == 1 + 8 * svo.occupied_counts[:D].sum()
    assert np.array_equal(svo.level_offset[1:], svo.level_offset[:-1] + svo.level_count[:-1])
    for d in range(D + 1):
        lo, cnt = svo.level_offset[d], svo.level_count[d]
        assert (svo.node_depth[lo : lo + cnt] == d).all()
        nodes = svo.level_nodes[d].astype(int)
        assert np.all(np.diff(svo.level_codes[d].astype(np.int64)) > 0)  # Morton sorted, unique
        assert np.array_equal(svo.node_coord[nodes], svo.level_coords[d])
        if d < D:  # chunk allocation order = Morton order of owners, consecutive chunks
            assert np.all(np.diff(svo.child[nodes].astype(np.int64)) == 8)
            assert svo.child[nodes[0]] == svo.level_offset[d + 1]
    assert svo.level_offset[-1] + svo.level_count[-1] == P
    n = np.arange(1, P)
    par = svo.parent[n].astype(int)
    assert np.array_equal(svo.child[par].astype(int) + (n - 1) % 8, n)  # thesis eq. 4.3 chunk start
    assert np.array_equal(svo.node_coord[n], 2 * svo.node_coord[par] + _offsets()[(n - 1) % 8])
    assert (svo.child[~svo.occupied] == 0).all() and (svo.child[svo.node_depth == D] == 0).all()
    # node values = dense mip chain at the node's level
    chain = mip_chain(dense_from_leaves(q, v, D))
    for d in range(D + 1):
        nodes = svo.level_nodes[d].astype(int)
        c = svo.node_coord[nodes]
        np.testing.assert_allclose(svo.node_values[nodes], chain[D - d][c[:, 0], c[:, 1], c[:, 2]], atol=TOL)
    # neighbours: symmetric, same depth, right coordinates, null exactly when the cell is empty/outside
    occ = np.flatnonzero(svo.occupied)
    level_sets = [set(c.tolist()) for c in svo.level_codes]
    for k, step in enumerate(NEIGHBOUR_DIRS):
        back = k ^ 1  # X+ <-> X-, ...
        nb = svo.neighbours[occ, k].astype(int)
        has = nb != 0
        assert np.array_equal(svo.neighbours[nb[has], back].astype(int), occ[has])
        assert np.array_equal(svo.node_coord[nb[has]], svo.node_coord[occ[has]] + step)
        assert (svo.node_depth[nb[has]] == svo.node_depth[occ[has]]).all()
        # a null neighbour: cell outside or not among the occupied cells of that level
        nulls = 0
        for node in occ[~has]:
            d = int(svo.node_depth[node])
            cell = svo.node_coord[node] + step
            if ((cell >= 0) & (cell < 1 << d)).all():
                assert int(morton_encode(cell)) not in level_sets[d]
                nulls += 1
        assert nulls > 0  # the random set has empty in-grid neighbour cells in every direction
    assert not svo.neighbours[~svo.occupied].any()
    # structural 26-neighbour pass agrees with the lookup on the 6 face directions
    nb26 = neighbours26_from_octree(svo)
    face = [22, 4, 16, 10, 14, 12]  # (dx+1)*9+(dy+1)*3+(dz+1) for X+ X- Y+ Y- Z+ Z-
    assert np.array_equal(nb26[:, face], svo.neighbours.astype(np.int64))
    # ... and with a coordinate lookup on all 26 directions (diagonals included) at the leaf level
    leaf_map = dict(zip(svo.level_codes[D].tolist(), svo.level_nodes[D].tolist(), strict=True))
    dirs = np.array([[dx, dy, dz] for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)])
    leaves = svo.level_nodes[D].astype(int)
    for vi, dv in enumerate(dirs):
        cell = svo.node_coord[leaves] + dv
        inside = ((cell >= 0) & (cell < 1 << D)).all(axis=1)
        codes = morton_encode(np.where(inside[:, None], cell, 0)).tolist()
        expected = [leaf_map.get(c, 0) if ins else 0 for c, ins in zip(codes, inside, strict=True)]
        assert nb26[leaves, vi].tolist() == expected


def test_bricks_dense_and_octree_paths_agree() -> None:
    D = 4
    q, v = _random_sparse(D, 150, 5)
    svo = build_svo_reference(q, v, D)
    dense = brick_texels(svo, mip_chain(dense_from_leaves(q, v, D)))
    octree = brick_texels_from_octree(svo)
    np.testing.assert_allclose(octree, dense, atol=TOL)
    assert np.abs(dense).sum() > 0
    # adjacent bricks share border texels exactly
    occ = np.flatnonzero(svo.occupied)
    for axis in range(3):
        nb = svo.neighbours[occ, 2 * axis].astype(int)
        has = nb != 0
        a = np.take(octree[occ[has]], 2, axis=axis + 1)
        b = np.take(octree[nb[has]], 0, axis=axis + 1)
        np.testing.assert_allclose(a, b, atol=TOL)
    # centre texel = node value
    np.testing.assert_allclose(octree[occ, 1, 1, 1], svo.node_values[occ], atol=TOL)


def _tent(t: np.ndarray) -> np.ndarray:
    return np.maximum(0.0, 1.0 - np.abs(t))


@pytest.mark.parametrize("filled", [False, True])
def test_brick_impulse_response(filled: bool) -> None:
    D, lit, val = 3, np.array([5, 2, 6]), np.array([0.5, 0.25, 0.125, 1.0])
    if filled:  # every leaf occupied (zero value) except one lit voxel: the response spreads into neighbours
        q = np.argwhere(np.ones((8, 8, 8)))
        v = np.zeros((512, 4))
        v[np.flatnonzero((q == lit).all(axis=1))] = val
    else:
        q, v = lit[None], val[None]
    svo = build_svo_reference(q, v, D)
    pos = brick_texel_positions(svo)
    s = 2.0 ** (D - svo.node_depth)[:, None, None, None, None]
    u = pos / s
    cell = (lit[None, None, None, None, :] >> (D - svo.node_depth)[:, None, None, None, None]) + 0.5
    w = np.prod(_tent(u - cell), axis=-1) * 8.0 ** -(D - svo.node_depth)[:, None, None, None]
    expected = w[..., None] * val * svo.occupied[:, None, None, None, None]
    for bricks in (brick_texels(svo), brick_texels_from_octree(svo), brick_texels_six_neighbour_passes(svo)):
        np.testing.assert_allclose(bricks, expected, atol=TOL)
    if not filled:  # lone voxel: each level's single brick is the separable (½, 1, ½)³ kernel times the mip value
        leaf = svo.level_nodes[D][0]
        np.testing.assert_allclose(brick_texels(svo)[leaf, :, :, :, 3], np.einsum("i,j,k", *[[0.5, 1, 0.5]] * 3))


def test_bricks_preserve_linear_ramp_in_interior() -> None:
    D = 3
    q = np.argwhere(np.ones((8, 8, 8)))
    svo = build_svo_reference(q, _ramp(q + 0.5), D)
    pos = brick_texel_positions(svo)
    for bricks in (brick_texels(svo), brick_texels_from_octree(svo), brick_texels_six_neighbour_passes(svo)):
        for d in range(2, D + 1):  # interior = all 26 neighbour cells inside the grid (needs depth ≥ 2)
            nodes = svo.level_nodes[d].astype(int)
            c = svo.node_coord[nodes]
            inner = nodes[((c >= 1) & (c <= (1 << d) - 2)).all(axis=1)]
            assert len(inner) > 0
            np.testing.assert_allclose(bricks[inner], _ramp(pos[inner]), atol=1e-12)


def test_six_neighbour_passes_lose_diagonal_only_neighbours() -> None:
    # Two leaves touching only at a corner: exact rule gives ⅛(a + b) at the shared corner; the 3-pass exchange
    # over face pointers never reaches the diagonal cell (its face neighbours are empty) and keeps ⅛ a.
    a, b = np.array([0.8, 0.0, 0.0, 1.0]), np.array([0.0, 0.4, 0.0, 0.5])
    svo = build_svo_reference(np.array([[0, 0, 0], [1, 1, 1]]), np.stack([a, b]), 1)
    n0 = int(svo.level_nodes[1][0])
    exact = brick_texels_from_octree(svo)
    np.testing.assert_allclose(exact, brick_texels(svo), atol=TOL)
    np.testing.assert_allclose(exact[n0, 2, 2, 2], (a + b) / 8, atol=TOL)
    np.testing.assert_allclose(brick_texels_six_neighbour_passes(svo)[n0, 2, 2, 2], a / 8, atol=TOL)
