"""Clipmap structure: toroidal incremental updates equal a full rebuild, a still frame does no GPU work, levels
agree where they overlap, sampling matches the dense oracle and a NumPy model of itself, renders agree.

Small on purpose (llvmpipe): 3 levels of 32^3, atrium_static (arches, cylinders, cloth: many oblique triangles
crossing slab faces), 64x64 images.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from drive import StructureFrames, exposed_voxels, moved_camera, structure_step
from voxel_tools import write_channel

from vbct.gl import Gpu, read_texture_level
from vbct.gpu_scene import GpuScene
from vbct.renderer import Renderer, RenderSettings
from vbct.scenes import load_scene
from vbct.structures.clipmap import ClipmapStructure
from vbct.structures.dense import DenseStructure
from vbct.structures.probe import probe_samples

N, LEVELS = 32, 3
SENTINEL = 0xA5A5A5A5


@pytest.fixture(scope="module")
def world():
    gpu = Gpu.create()
    scene = load_scene("atrium_static")
    gscene = GpuScene(gpu, scene, texture_size=128)
    shadow = StructureFrames(gpu, gscene)
    yield gpu, scene, gscene, shadow
    gscene.release()
    gpu.release()


def _extent() -> float:
    """A fixed finest extent (diagonal / 2^(L-1)) so the move tests' voxel arithmetic does not depend on
    the default extent rule (which follows the camera)."""
    lo, hi = load_scene("atrium_static").bounds()
    return float(np.linalg.norm(hi - lo)) / 2 ** (LEVELS - 1)


def _settings(**kw) -> RenderSettings:
    # Isotropic levels (their attributes and radiance are what these tests read; directional voxels:
    # tests/test_clipmap_directional.py).
    base = dict(width=64, height=64, structure="clipmap", voxels=N, levels=LEVELS, coverage="msaa",
                voxel_model="isotropic", clipmap_extent=_extent())
    base.update(kw)
    return RenderSettings.create(**base)





def _kept_from_before(before: np.ndarray, old: np.ndarray, new: np.ndarray) -> np.ndarray:
    """Old lattice-ordered array re-indexed to the new window (exposed voxels get garbage)."""
    d = (new - old).astype(int)
    return np.roll(before, shift=tuple(-x for x in d), axis=(0, 1, 2))


@pytest.mark.parametrize("move", [(1, 0, 0), (7, 0, 0), (40, 0, 0), (3, -2, 5)])
def test_incremental_equals_full_rebuild(world, move) -> None:
    gpu, scene, gscene, shadow = world
    a = ClipmapStructure(gpu, gscene, _settings())
    cam0 = moved_camera(scene.camera, (0.05, 0.05, 0.05))  # off the snapping grid's lines
    structure_step(a, shadow, cam0)
    old = [o.copy() for o in a.origins]
    before = {k: (a.read_attribute(k, "albedo"), a.read_attribute(k, "normal")) for k in range(LEVELS)}
    for acc in a.accumulators:  # sentinels: whatever the update does not touch must keep them
        write_channel(acc, 7, np.full(N ** 3, SENTINEL, np.uint32))
    cam1 = moved_camera(cam0, np.asarray(move, float) * a.voxel0)
    ran = structure_step(a, shadow, cam1)
    assert ran["voxelize"] and ran["resolve"]
    b = ClipmapStructure(gpu, gscene, _settings(clipmap_update="full"))
    structure_step(b, shadow, cam1)
    counters = a.read_counters()
    expected_volume = inner_exposed = 0
    for k in range(LEVELS):
        new = a.origins[k]
        assert np.array_equal(new, b.origins[k])
        exposed = exposed_voxels(old[k], new, N) if np.all(np.abs(new - old[k]) < N) else np.ones((N,) * 3, bool)
        expected_volume += int(exposed.sum())
        if k:  # exposed voxels in the inner region are not injected: the filter's downsample overwrites them
            (x0, y0, z0), (x1, y1, z1) = a.inner_box(k)  # type: ignore[misc]
            inner_exposed += int(exposed[x0:x1, y0:y1, z0:z1].sum())
        # Sums: exposed voxels are re-voxelized exactly like the full rebuild; the rest kept the sentinels.
        ch7_a, ch7_b = a.read_accumulator(k, 7), b.read_accumulator(k, 7)
        assert np.array_equal(ch7_a[exposed], ch7_b[exposed]), f"level {k}: re-voxelized slab differs"
        assert np.all(ch7_a[~exposed] == SENTINEL), f"level {k}: voxels outside the slabs were rewritten"
        for i, which in enumerate(("albedo", "normal")):
            att_a, att_b = a.read_attribute(k, which), b.read_attribute(k, which)
            kept = _kept_from_before(before[k][i], old[k], new)
            # Bit-exact: slab voxels equal the full rebuild's, the other voxels are the old ones untouched.
            assert np.array_equal(att_a[exposed], att_b[exposed]), f"level {k} {which}: slab differs"
            assert np.array_equal(att_a[~exposed], kept[~exposed]), f"level {k} {which}: kept voxels changed"
            # The old voxels equal a rebuild at the new place except where the rasterizer's fixed-point vertex
            # snapping is not translation invariant (one MSAA sample flips): measured 0 to a few voxels.
            jitter = np.any(att_a != att_b, axis=-1).mean()
            assert jitter <= 2e-3, f"level {k} {which}: {jitter:.2%} of voxels differ from a full rebuild"
        rad_a, rad_b = a.read_level(k), b.read_level(k)
        scale = max(float(np.abs(rad_b).max()), 1e-6)
        assert np.abs(rad_a - rad_b).max() <= 0.3 * scale  # a flipped sample moves a voxel's opacity by 1/4
        assert np.mean(np.all(rad_a == rad_b, axis=-1)) >= 0.99
    # GPU counters: resolve wrote exactly the exposed slabs; injection those outside the inner regions plus
    # voxels leaving inner regions.
    assert int(counters[:, 4].sum()) == expected_volume
    assert int(counters[:, 6].sum()) >= expected_volume - inner_exposed


def test_still_camera_static_scene_does_no_work(world) -> None:
    gpu, scene, gscene, shadow = world
    c = ClipmapStructure(gpu, gscene, _settings())
    first = structure_step(c, shadow, scene.camera)
    assert all(first.values())
    assert c.read_counters()[:, 4].sum() == LEVELS * N ** 3
    second = structure_step(c, shadow, scene.camera)
    assert not any(second.values()), second
    counts = c.read_counters()
    assert counts[:, 1].sum() == 0 and counts[:, 4].sum() == 0 and counts[:, 6].sum() == 0


def test_dynamic_object_boxes_equal_full_rebuild(world) -> None:
    """A moving object (atrium's mover) is re-voxelized in its old and new boxes per level; still camera."""
    gpu = Gpu.create()  # its own context (a second GpuScene would reuse the memory names of the first)
    try:
        scene = load_scene("atrium")
        gscene = GpuScene(gpu, scene, texture_size=128)
        shadow = StructureFrames(gpu, gscene)
        a = ClipmapStructure(gpu, gscene, _settings())
        structure_step(a, shadow, scene.camera, time=0.0)
        ran = structure_step(a, shadow, scene.camera, time=0.7)
        assert ran["voxelize"] and ran["inject"]  # the mover's boxes and shadow volumes re-injected
        resolved = int(a.read_counters()[:, 4].sum())
        assert 0 < resolved < LEVELS * N ** 3 // 4  # only the boxes
        b = ClipmapStructure(gpu, gscene, _settings(clipmap_update="full"))
        structure_step(b, shadow, scene.camera, time=0.7)
        for k in range(LEVELS):  # same level origins: bit-exact everywhere
            for which in ("albedo", "normal"):
                assert np.array_equal(a.read_attribute(k, which), b.read_attribute(k, which)), (k, which)
            assert np.array_equal(a.read_level(k, raw=True), b.read_level(k, raw=True)), k
        gscene.release()
    finally:
        gpu.release()
        gpu.ctx.release()
        world[0].ctx.__enter__()  # creating a context made it current: give the module's back


def _downsample(fine: np.ndarray) -> np.ndarray:
    n = fine.shape[0] // 2
    return fine.reshape(n, 2, n, 2, n, 2, -1).astype(np.float32).mean(axis=(1, 3, 5))


def test_levels_agree_where_they_overlap(world) -> None:
    gpu, scene, gscene, shadow = world
    c = ClipmapStructure(gpu, gscene, _settings())
    structure_step(c, shadow, scene.camera)
    offset = (5.3 * c.voxel0, -1.1 * c.voxel0, 2.7 * c.voxel0)
    structure_step(c, shadow, moved_camera(scene.camera, offset))  # incremental
    direct_diffs = []
    for k in range(1, LEVELS):
        (lo, hi) = c.inner_box(k)
        sl = tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))
        coarse = c.read_level(k, raw=True)[sl].astype(np.float32)
        expect = _downsample(c.read_level(k - 1, raw=True)).astype(np.float16).astype(np.float32)
        # Filtered data = the 2x mean of the finer level, up to fp16 rounding (one ulp: 2^-10 relative).
        np.testing.assert_allclose(coarse, expect, rtol=2 ** -10, atol=1e-6)
        # The directly voxelized opacity (before the filter) measured against the downsample: fractional
        # coverage of a surface at voxel_k vs the mean of 8 finer voxels (thin surfaces fill 1 of 2 layers).
        alpha_direct = c.read_attribute(k, "albedo")[sl][..., 3] / 255.0
        alpha_down = _downsample(c.read_attribute(k - 1, "albedo")[..., 3:4] / 255.0)[..., 0]
        occupied = (alpha_direct > 0) | (alpha_down > 0)
        direct_diffs.append(float(np.abs(alpha_direct - alpha_down)[occupied].mean()))
    # Measured ~0.3-0.45 (direct coverage is about twice the volume mean): that is why levels are filtered.
    assert all(0.05 < d < 0.7 for d in direct_diffs), direct_diffs


def _aligned_pair(gpu, gscene, shadow, scene):
    """Dense 128^3 and a 3 x 32^3 clipmap on the same voxel grid (anchor = the dense origin, voxel0 = the dense
    voxel), camera beside a block on the court floor, at a dense voxel's centre (away from the snapping lines)."""
    dense = DenseStructure(gpu, gscene, RenderSettings.create(structure="dense", voxels=128, coverage="msaa",
                                                                 voxel_model="isotropic"))
    origin, v = dense.lattice.origin, dense.lattice.voxel_size
    opts = {"clipmap_anchor": tuple(origin), "clipmap_extent": v * N}
    clip = ClipmapStructure(gpu, gscene, _settings(**opts))
    index = np.floor((np.array([-4.3, 0.9, -0.4]) - origin) / v) + 0.5
    cam = dataclasses.replace(scene.camera, eye=tuple(origin + index * v))
    shadow.step(dense, cam)
    structure_step(clip, shadow, cam)
    return dense, clip, cam


def _numpy_sample(clip: ClipmapStructure, storage: list[np.ndarray], p: np.ndarray, d: float) -> np.ndarray:
    """NumPy model of shaders/structures/clipmap.glsl (level choice, blend band, toroidal trilinear)."""
    L, n = clip.levels, clip.n
    lod_d = min(np.log2(max(d / clip.voxel0, 1.0)), L - 1)
    lod_p = float(L)
    for k in range(int(np.floor(lod_d)), L):
        v = clip.level_voxel(k)
        c = clip.lattice(k).origin + 0.5 * n * v
        dist = np.abs(p - c).max()
        limit = (0.5 * n - 0.5) * v
        if dist < limit:
            lod_p = k + 1.0 - np.clip((limit - dist) / (clip.band * v), 0.0, 1.0)
            break
    fade = np.clip(L - lod_p, 0.0, 1.0)
    if fade <= 0:
        return np.zeros(4)

    def fetch(k: int) -> np.ndarray:
        t = (p - clip.anchor) / clip.level_voxel(k) - 0.5
        i0 = np.floor(t).astype(int)
        f = t - i0
        out = np.zeros(4)
        for corner in range(8):
            o = np.array([corner & 1, (corner >> 1) & 1, corner >> 2])
            w = np.prod(np.where(o, f, 1 - f))
            idx = (i0 + o) % n
            out += w * storage[k][idx[0], idx[1], idx[2]]
        return out

    lod = min(max(lod_d, lod_p), L - 1)
    k = int(np.floor(lod))
    f = lod - k
    a = fetch(k)
    if f > 0 and k + 1 < L:
        a = (1 - f) * a + f * fetch(k + 1)
    return a * fade


def test_sampling_matches_dense_and_numpy_model(world) -> None:
    gpu, scene, gscene, shadow = world
    dense, clip, cam = _aligned_pair(gpu, gscene, shadow, scene)
    v = clip.voxel0
    centre = np.asarray(cam.eye)
    rng = np.random.default_rng(7)
    # Deep inside level 0 (every level's taps there come from level-0 data): the clipmap is the dense mip chain.
    inner = centre + rng.uniform(-7.5, 7.5, (400, 3)) * v
    dia = rng.choice([1.0, 1.4, 2.0, 2.8, 4.0], 400) * v
    got = probe_samples(gpu, clip, inner, dia)
    ref = probe_samples(gpu, dense, inner, dia)
    scale = float(np.abs(ref).max())
    assert scale > 0 and (ref[:, 3] > 0).sum() > 20
    err = np.abs(got - ref)
    # Same voxelization, same fp16 values, same trilinear+lod mix: differences only from fp16 rounding of the
    # downsample and rare rasterizer jitter between the two lattices' origins. Measured max ~1e-3 of scale.
    assert err.mean() <= 2e-3 * scale and np.quantile(err, 0.99) <= 2e-2 * scale, (err.mean(), err.max(), scale)
    # Everywhere (through level borders, blend bands, outside): the GPU equals the NumPy model of itself.
    pts = centre + rng.uniform(-70, 70, (600, 3)) * v
    dias = rng.uniform(0.5, 6.0, 600) * v
    got = probe_samples(gpu, clip, pts, dias)
    storage = []
    for k in range(LEVELS):
        lattice_order = clip.read_level(k, raw=True).astype(np.float64)
        w = [int(x) % N for x in clip.origins[k]]
        storage.append(np.roll(lattice_order, shift=tuple(w), axis=(0, 1, 2)))  # back to texel g mod N
    model = np.array([_numpy_sample(clip, storage, p, d) for p, d in zip(pts, dias, strict=True)])
    scale = float(np.abs(model).max())
    # llvmpipe filters with 8-bit fractional texel weights: |error| <= 2^-9 of the local value range.
    np.testing.assert_allclose(got, model, atol=8e-3 * scale)
    assert (model[:, 3] > 0).sum() > 50  # the points did hit geometry


def test_render_matches_dense_near_camera(world) -> None:
    gpu, scene, gscene, shadow = world
    dense, clip, cam = _aligned_pair(gpu, gscene, shadow, scene)
    v = clip.voxel0
    # Look down at the floor beside the block from 0.9 m: every pixel's surface point is inside level 0, and cones
    # stop after 1 m (~6 finest voxels), where every level the cone uses is the dense mip chain of the same data.
    eye = np.asarray(cam.eye)
    cam = dataclasses.replace(cam, target=tuple(eye + np.array([-0.3, -1.0, 0.05])), near=0.05, fov_y_deg=40.0)
    images = {}
    for name in ("dense", "clipmap"):
        # Isotropic voxels in both (the clipmap's _settings pins them too; directional agreement is separate).
        opts: dict = {"max_distance": 1.0, "voxel_model": "isotropic"}
        if name == "clipmap":
            opts |= {"clipmap_anchor": tuple(dense.lattice.origin), "clipmap_extent": v * N}
        for view in ("diffuse", "ao"):
            if name == "clipmap":
                opts["levels"] = LEVELS
            s = RenderSettings.create(width=64, height=64, structure=name, voxels=128 if name == "dense" else N,
                                      coverage="msaa", terms=("diffuse", "ao"), view=view, **opts)
            with Renderer(scene, s) as r:
                images[name, view] = r.render(0.0, cam).hdr
    # Measured: diffuse 5.2 %, AO 1.6 % mean absolute difference relative to the dense image's mean (the rest is
    # where a cone's coarse taps reach level-1/2 voxels outside level 0, voxelized directly, not downsampled).
    # Untruncated cones (max_distance = scene diagonal) measure 21 % / 13 %: far cones see the directly voxelized
    # outer shells, whose thin surfaces are about twice as opaque as the dense mips.
    for view, tol in (("diffuse", 0.10), ("ao", 0.04)):
        d, c = images["dense", view], images["clipmap", view]
        assert d.mean() > 0
        rel = float(np.abs(c - d).mean() / d.mean())
        assert rel <= tol, (view, rel)


def test_sampling_atlas_equals_the_levels_after_moves(world) -> None:
    """The cone tracer samples the atlas, which the borders pass refreshes only where a level changed: after
    a series of moves (slab updates of every level, and a jump past a whole level) each atlas block must
    equal its level's toroidal storage with the one-texel wrap border -- bit for bit, it is a copy."""
    gpu, scene, gscene, shadow = world
    c = ClipmapStructure(gpu, gscene, _settings())
    cam = moved_camera(scene.camera, (0.05, 0.05, 0.05))
    structure_step(c, shadow, cam)
    for move in ((1, 0, 0), (7, 0, 0), (3, -2, 5), (0, 0, 40), (-2, 1, 0)):
        cam = moved_camera(cam, np.asarray(move, float) * c.voxel0)
        structure_step(c, shadow, cam)
    b = N + 2
    atlas = read_texture_level(c.atlas, 0, (b, b, LEVELS * b), 4, "f2").reshape(LEVELS * b, b, b, 4)
    wrap = (np.arange(b) - 1) % N
    for k in range(LEVELS):
        storage = read_texture_level(c.radiance[k], 0, (N, N, N), 4, "f2").reshape(N, N, N, 4)
        expected = storage[np.ix_(wrap, wrap, wrap)]
        assert np.array_equal(atlas[k * b:(k + 1) * b], expected), f"level {k}: atlas block out of date"
