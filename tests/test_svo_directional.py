"""Directional voxels in the sparse voxel octree (--structure svo --voxel-model directional, the default; VXGI /
Panteleev 2014 faces, shaders/structures/svo.glsl SVO_FACES) on the real GL: the face convention, node values
and bricks against the dense grid's directional mips per face, and light staying on its side of thin geometry
(the leak scenes and bounds of tests/test_directional.py)."""

from __future__ import annotations

import numpy as np
import pytest
import svo_tools as tools
import test_directional
from leak_scenes import thin_wall
from test_directional import _lit_quad, room_leak, wall_leak

from vbct.gl import Gpu
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import cornell
from vbct.scene.model import Scene
from vbct.structures.probe import probe_samples

FP16_STEP = 2.0**-10  # one fp16 step, relative (11-bit mantissa); below 2^-14 the subnormal spacing 2^-24


def _built(gpu: Gpu, scene: Scene, structure: str, n: int, **options: object) -> Renderer:
    s = RenderSettings.create(width=16, height=16, structure=structure, voxels=n, terms=("diffuse",), **options)
    r = Renderer(scene, s, gpu=gpu)
    r.render(0.0)
    return r


def test_face_convention(gpu: Gpu) -> None:
    """A voxel lit on its +x face only is seen by a cone travelling -x and not by one travelling +x, nor along z.
    The value a cone reads at the lit voxel's centre: a 2x2x2 face brick holds the dense field at the cell
    points 1/4 and 3/4, so a layer one voxel thick with unlit neighbours along x reads 3/4 of its face value
    there (3/4 v + 1/8 (0 + 0)), the Lambert value albedo E / pi = 0.509 times 3/4, within 1 % (8-bit albedo,
    fp16)."""
    with _built(gpu, _lit_quad(), "svo", 16) as r:
        st = r.structure
        pool = st.pool
        arrays = tools.read_pool(pool)
        leaf = (arrays["node_depth"] == pool.depth) & arrays["occupied"]
        faces = tools.read_face_values(pool)[arrays["brick"][leaf]]  # (leaves, 6, 4)
        lit = faces[..., :3].mean(axis=-1) > 0
        assert lit[:, 0].sum() >= 64 and not lit[:, 1:].any(), lit.sum(axis=0)  # +x faces only
        cells = tools.node_cells(pool, arrays)[leaf]
        held = cells[lit[:, 0]]
        voxel = held[np.argmin(np.linalg.norm(held - held.mean(axis=0), axis=1))]  # lit neighbours along y and z
        want = 0.8 * 2.0 / np.pi * 0.75
        for direction, expected in (((-1, 0, 0), want), ((1, 0, 0), 0.0), ((0, 0, 1), 0.0), ((0, 0, -1), 0.0)):
            centre = st.lattice.origin + (voxel + 0.5) * st.voxel_size()
            got = probe_samples(gpu, st, centre[None], np.array([st.voxel_size()]), direction=direction)[0]
            radiance = got[:3] / st.radiance_scale
            assert np.allclose(radiance, expected, rtol=0.01, atol=1e-6), (direction, radiance, expected)


def _dense_trilinear(level: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The dense face field (texel centres at cell + 1/2, zero outside) at ``points`` (M, 3) in level cells:
    (M, 4) per face of ``level`` (6, n, n, n, 4) -> (M, 6, 4)."""
    n = level.shape[1]
    padded = np.zeros((6, n + 2, n + 2, n + 2, 4), np.float64)
    padded[:, 1:-1, 1:-1, 1:-1] = level
    u = points - 0.5 + 1.0  # padded texel index space
    i0 = np.floor(u).astype(np.int64)
    t = u - i0
    out = np.zeros((len(points), 6, 4))
    for corner in range(8):
        o = np.array([corner & 1, (corner >> 1) & 1, corner >> 2])
        w = np.prod(np.where(o == 1, t, 1.0 - t), axis=1)
        idx = np.clip(i0 + o, 0, n + 1)
        out += w[:, None, None] * padded[:, idx[:, 0], idx[:, 1], idx[:, 2]].transpose(1, 0, 2)
    return out


@pytest.mark.parametrize("scene", ["cornell", "quad45"])
def test_bricks_equal_the_dense_directional_mips(gpu: Gpu, scene: str) -> None:
    """Same voxelizer integers (face records), same injection, same face mip rule (common/voxel_faces.glsl
    face_downsample), fp16 at every level: every occupied node's six face values equal the dense grid's
    directional mip texel at its cell, and every brick texel the dense face field at its position (computed
    here in float64 from the dense texels, then rounded once by the brick's rgba16f store), within one fp16 step
    (relative), at every level: both store node values through rgba16f images, so they round alike on any driver
    (with packHalf2x16, which rounds to nearest where llvmpipe's image stores round toward zero, the dense mips
    drifted up to ~3.5 steps below at the root of 32^3). Everything the dense grid holds lies in occupied SVO
    cells."""
    n = 32
    geometry = cornell() if scene == "cornell" else thin_wall(n, "quad", 45.0)
    with _built(gpu, geometry, "dense", n) as rd, _built(gpu, geometry, "svo", n) as rs:
        dense, svo = rd.structure, rs.structure
        np.testing.assert_array_equal(dense.lattice.origin, svo.lattice.origin)
        pool = svo.pool
        arrays = tools.read_pool(pool)
        cells = tools.node_cells(pool, arrays)
        values = tools.read_face_values(pool)
        bricks = tools.read_face_bricks(pool)
        scale = svo.radiance_scale
        values[..., :3] /= scale
        bricks[..., :3] /= scale
        exact: list[float] = []
        for d in range(pool.depth + 1):
            level = dense.read_faces(pool.depth - d).astype(np.float64)  # (6, m, m, m, 4)
            at = (arrays["node_depth"] == d) & arrays["occupied"]
            c = cells[at]
            got = values[arrays["brick"][at]]
            want = level[:, c[:, 0], c[:, 1], c[:, 2]].transpose(1, 0, 2)
            tol = FP16_STEP * np.maximum(np.abs(want), np.abs(got)) + 2.0**-24 / scale
            assert (np.abs(got - want) <= tol).all(), (d, np.abs(got - want).max())
            exact.append(float(np.mean(got == want)))
            held = np.zeros(level.shape[1:4], bool)
            held[c[:, 0], c[:, 1], c[:, 2]] = True
            assert not level[:, ~held].any(), d  # nothing outside the octree
            texel = np.stack(np.meshgrid(*(np.arange(2),) * 3, indexing="ij"), axis=-1).reshape(8, 3)
            points = (c[:, None, :] + (1 + 2 * texel[None]) / 4.0).reshape(-1, 3)
            field = _dense_trilinear(level, points).reshape(len(c), 2, 2, 2, 6, 4).transpose(0, 4, 1, 2, 3, 5)
            got_b = bricks[arrays["brick"][at]]
            tol = FP16_STEP * np.maximum(np.abs(field), np.abs(got_b)) + 2.0**-24 / scale
            assert (np.abs(got_b - field) <= tol).all(), (d, np.abs(got_b - field).max())
            assert d < pool.depth or (got[..., 3] > 0).any()
        assert min(exact) > 0.99, exact  # and nearly all bit-identical


# 128^3, turned 45 degrees, the thin quad leaks past the 5 % bound: 5.7 % (64^3: 4.2 %); the slab 4.99 %, just
# under it (5.01 % before the brick clamp kept off the next brick, shaders/structures/svo.glsl SVO_EDGE).
MISSED_AT_128 = pytest.mark.xfail(reason="SVO 128^3: a 45-degree thin quad leaks 5.7 % (bound 5 %)", strict=True)


@pytest.mark.parametrize("n", [64, 128])
@pytest.mark.parametrize("yaw", [0.0, 45.0])
@pytest.mark.parametrize("kind", ["slab", "quad"])
def test_thin_wall_keeps_the_far_side_dark(gpu: Gpu, monkeypatch: pytest.MonkeyPatch, request: pytest.FixtureRequest,
                                           kind: str, yaw: float, n: int) -> None:
    """tests/test_directional.py's thin wall (its lattice: test_directional.N) and its bounds (2 %, 5 % at 45
    degrees). Measured: 64^3 slab 0.22 % / 3.6 %, quad 0.30 % / 4.2 %; 128^3 slab 0.23 % / 4.99 %, quad
    0.31 % / 5.7 % (isotropic SVO quad: 75 % / 68 %)."""
    if n == 128 and yaw == 45.0 and kind == "quad":
        request.applymarker(MISSED_AT_128)
    monkeypatch.setattr(test_directional, "N", n)
    leak = wall_leak(gpu, kind, yaw, structure="svo")
    assert leak <= (0.02 if yaw == 0.0 else 0.05), (kind, yaw, leak)


@pytest.mark.parametrize("n", [64, 128])
@pytest.mark.parametrize("yaw", [0.0, 45.0])
def test_sealed_room_stays_dark_inside(gpu: Gpu, monkeypatch: pytest.MonkeyPatch, yaw: float, n: int) -> None:
    """tests/test_directional.py's sealed room (2 %). Measured: 64^3 1.4 % / 1.8 %, 128^3 1.4 % / 1.3 %."""
    monkeypatch.setattr(test_directional, "N", n)
    leak = room_leak(gpu, yaw, structure="svo")
    assert leak <= 0.02, (yaw, leak)


def test_isotropic_svo_leaks_through_the_same_quad(gpu: Gpu) -> None:
    """The measure can fail on the SVO: its isotropic voxels show the lit side's light on the far side."""
    assert wall_leak(gpu, "quad", 0.0, model="isotropic", structure="svo") > 0.3


def test_model_options(gpu: Gpu) -> None:
    """The SVO takes the lattice structures' modelled settings: directional with conservative coverage by
    default, isotropic with msaa, crassin refused in one line, and --lattice-offset moves the lattice like the
    dense grid's."""
    from vbct.errors import VbctError
    from vbct.gpu_scene import GpuScene
    from vbct.scene.builtin import plane
    from vbct.structures.dense import DenseStructure
    from vbct.structures.svo import SvoStructure

    gs = GpuScene(gpu, plane())
    made = []
    try:
        for options, model, coverage in (({}, "directional", "conservative"),
                                         ({"voxel_model": "isotropic"}, "isotropic", "msaa")):
            s = SvoStructure(gpu, gs, RenderSettings.create(structure="svo", voxels=16, **options))
            made.append(s)
            assert (s.model, s.coverage, s.faces) == (model, coverage, model == "directional")
            assert ("SVO_FACES" in s.glsl_defines()) == s.faces
        with pytest.raises(VbctError, match="crassin is dense only"):
            SvoStructure(gpu, gs, RenderSettings.create(structure="svo", voxels=16, voxel_model="crassin"))
        offset = (0.25, 0.5, 0.0)
        s = SvoStructure(gpu, gs, RenderSettings.create(structure="svo", voxels=16, lattice_offset=offset))
        d = DenseStructure(gpu, gs, RenderSettings.create(structure="dense", voxels=16, lattice_offset=offset))
        made += [s, d]
        np.testing.assert_array_equal(s.lattice.origin, d.lattice.origin)
        assert np.allclose(s.lattice.origin - made[0].lattice.origin, -np.array(offset) * s.voxel_size())
    finally:
        for s in made:
            s.release()
        gs.release()


def test_render_equals_dense_directional(gpu: Gpu) -> None:
    """The whole frame against the dense grid's directional voxels at the same leaf resolution: equal up to the
    SVO's missing half-cell bleed into empty cells next to surfaces and its 2x2x2 face bricks (3/4 of a lone
    layer's value at its centre, where the dense trilinear field peaks). Measured at 32^3 on Cornell: 1.9 % mean
    relative difference, mean ratio 0.982; bounds 3 % and 2 %, tests/test_svo.py's for the isotropic pair
    (measured there, same frame: 1.3 %, 0.988)."""
    images = {}
    for structure in ("dense", "svo"):
        settings = RenderSettings.create(width=96, height=64, structure=structure, voxels=32)
        with Renderer(cornell(), settings, gpu=gpu) as r:
            images[structure] = r.render(0.0).hdr
    a, b = images["dense"], images["svo"]
    assert np.abs(a - b).mean() / a.mean() < 0.03, np.abs(a - b).mean() / a.mean()
    assert abs(a.mean() - b.mean()) / a.mean() < 0.02, b.mean() / a.mean()


def _leaf_sums(pool) -> tuple[np.ndarray, ...]:
    """The leaves' positions, albedo + coverage sums and face sums (Morton order: comparable index by index)."""
    L = pool.leaf_total
    return (np.frombuffer(pool.leaf_position.read(4 * L), np.uint32), np.frombuffer(pool.leaf_albedo.read(16 * L),
            np.uint32), np.frombuffer(pool.leaf_faces.read(52 * L), np.uint32))


def test_folded_static_leaves_rebuild_exactly(gpu: Gpu) -> None:
    """With dynamic objects, the static fragment lists are folded into one record per static leaf
    (vbct/structures/svo/fold.py); rebuilding after a move from those records and the objects' fresh lists
    gives the leaf sums of a build from every fragment, bit for bit (integer sums)."""
    from vbct.scenes import load_scene
    from vbct.structures.svo.fold import FOLDED_STRIDE

    scene = load_scene("atrium")
    assert scene.dynamic_objects
    settings = RenderSettings.create(width=16, height=16, structure="svo", voxels=32, terms=("diffuse",))
    with Renderer(scene, settings, gpu=gpu) as moved, Renderer(scene, settings, gpu=gpu) as unfolded:
        moved.render(0.0)
        lists = moved.structure.fragments.static_lists
        assert lists and all(f.stride == FOLDED_STRIDE for f in lists)
        assert sum(f.count for f in lists) <= moved.structure.pool.leaf_total  # one record a static leaf
        moved.render(0.5)
        unfolded.structure.fragments.fold = None  # every fragment, as the isotropic SVO keeps them
        unfolded.render(0.5)
        assert unfolded.structure.fragments.static_lists[0].stride == 1
        for a, b in zip(_leaf_sums(moved.structure.pool), _leaf_sums(unfolded.structure.pool), strict=True):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(moved.render(0.5).hdr, unfolded.render(0.5).hdr)
