"""Clipmap updates that cost what moved (issue 12, item 1; vbct/structures/clipmap/plan.py changed_region):
when an object moves, each level re-injects only the voxels of the object's old and new boxes and their
shadow volumes (per voxel, dilated by one; the finer level's downsample covers the inner region), re-filters
only the inner voxels with a changed child, leaves every other voxel as it was, and ends where a full rebuild
at the new pose does -- directional (the default) and isotropic voxels, the sun alone and with a point light,
a still camera and a moving one.

Real GL, 3 levels of 32^3 over the atrium (its mover moves several finest voxels between T0 and T1). The
region the counters are held to is computed here from the published ``shadow_invalidation`` (the volumes'
own ``contains`` on each level's voxel centres) with SciPy's dilation, not with the structure's code.
Oracles: a still camera has the same level origins and injection maps as a fresh full rebuild at T1, which
is then the reference; a moving camera's kept voxels differ from a fresh rebuild by the rasterizer's
translation jitter (tests/test_clipmap.py), so its reference is the same structure updating whole levels on
the same frames (``use_region`` off: what a light change does), and its sums equal that."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from drive import StructureFrames, exposed_voxels, moved_camera, structure_step
from voxel_tools import expected_region

from vbct.gl import Gpu
from vbct.gpu_scene import GpuScene
from vbct.passes.voxel_faces import face_block
from vbct.renderer import RenderSettings
from vbct.scene.builtin import atrium
from vbct.scene.model import PointLight
from vbct.structures.clipmap import ClipmapStructure
from vbct.structures.lattice import lattice_box, read_volume

N, LEVELS = 32, 3
T0, T1 = 0.0, 0.7
SENTINEL = np.array([1234.0, -77.0, 0.5, 0.25], np.float16)  # no injected or filtered voxel is negative
# One fp16 step: llvmpipe stores toward zero (2^-10 relative), subnormals 2^-24 absolute (stored values, scaled).
FP16_REL, FP16_SUBNORMAL = 2.0**-10, 2.0**-24


def scene_with(lights: str):
    s = atrium()
    if lights == "sun+point":  # a point light above the middle: frustum volumes too
        lo, hi = s.bounds()
        above = (lo + hi) / 2 + np.array([0.0, 0.3 * (hi - lo)[1], 0.0])
        s = dataclasses.replace(s, point_lights=[PointLight(tuple(float(v) for v in above), intensity=2.0)])
    return s


def near_mover(scene):
    """A camera beside the mover's path from T0 to T1, so that every level holds the object and its shadow."""
    return dataclasses.replace(scene.camera, eye=(-4.2, 1.6, 2.6), target=(-5.3, 0.35, 1.2))


@pytest.fixture(scope="module", params=["sun", "sun+point"])
def world(request):
    gpu = Gpu.create()
    scene = scene_with(request.param)
    gscene = GpuScene(gpu, scene, texture_size=128)
    yield gpu, dataclasses.replace(scene, camera=near_mover(scene)), gscene, StructureFrames(gpu, gscene)
    gscene.release()
    gpu.release()
    gpu.ctx.release()


def scene_extent(scene) -> float:
    """The finest level's extent (the diagonal / 2^(L-1)): fixed, so the camera's voxel moves are known."""
    lo, hi = scene.bounds()
    return float(np.linalg.norm(hi - lo)) / 2 ** (LEVELS - 1)


def make(world, model: str, **kw) -> ClipmapStructure:
    gpu, scene, gscene, _ = world
    settings = RenderSettings.create(width=64, height=64, structure="clipmap", voxels=N, levels=LEVELS,
                                     voxel_model=model, shadow_size=512, clipmap_extent=scene_extent(scene), **kw)
    return ClipmapStructure(gpu, gscene, settings)


def reference_regions(c: ClipmapStructure, inv) -> list[np.ndarray]:
    """Per level, (old box ∪ new box ∪ their shadow volumes) dilated by one voxel, [x, y, z] bool."""
    assert not inv.everything and inv.boxes
    return [expected_region(c.lattice(k), inv, N) for k in range(LEVELS)]


def parents(c: ClipmapStructure, k: int, fine: np.ndarray) -> np.ndarray:
    """Level k's inner voxels with a child set in level k-1's [x, y, z] mask ``fine``."""
    off = (c.origins[k - 1] // 2 - c.origins[k]).astype(int)
    up = fine.reshape(N // 2, 2, N // 2, 2, N // 2, 2).any(axis=(1, 3, 5))
    out = np.zeros((N,) * 3, bool)
    out[off[0]:off[0] + N // 2, off[1]:off[1] + N // 2, off[2]:off[2] + N // 2] = up
    return out


def stored(c: ClipmapStructure, k: int) -> np.ndarray:
    """Level k's radiance as stored (fp16, scaled), lattice order; directional: (6, N, N, N, 4)."""
    return c.read_faces(k, raw=True) if c.faces else c.read_level(k, raw=True)


def sums(c: ClipmapStructure, k: int) -> np.ndarray:
    return np.stack([c.read_accumulator(k, ch) for ch in range(c.accumulators[k].channels)])


def within_fp16_step(got: np.ndarray, want: np.ndarray) -> np.ndarray:
    return np.abs(got.astype(np.float64) - want) <= FP16_REL * np.abs(want.astype(np.float64)) + FP16_SUBNORMAL


def snapshot(c: ClipmapStructure) -> dict[str, np.ndarray]:
    """What a comparison reads: origins, sums and stored radiance per level, the sampling atlas."""
    out = {"atlas": read_volume(c.atlas, c.atlas.size, 4, "f2")}
    for k in range(LEVELS):
        out[f"origin{k}"], out[f"sums{k}"], out[f"stored{k}"] = c.origins[k].copy(), sums(c, k), stored(c, k)
    return out


def assert_equal_structures(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    """Sums bit-exact, stored radiance and the sampling atlas (wrap borders included) within one fp16 step."""
    for k in range(LEVELS):
        assert np.array_equal(a[f"origin{k}"], b[f"origin{k}"])
        assert np.array_equal(a[f"sums{k}"], b[f"sums{k}"]), f"level {k}: sums differ"
        bad = ~within_fp16_step(a[f"stored{k}"], b[f"stored{k}"])
        assert not bad.any(), f"level {k}: {int(bad.sum())} stored values beyond one fp16 step"
    assert within_fp16_step(a["atlas"], b["atlas"]).all(), "sampling atlas differs"
    exact = sum(int(np.array_equal(a[f"stored{k}"], b[f"stored{k}"])) for k in range(LEVELS))
    print(f"levels stored bit-identical: {exact} of {LEVELS}")


def check_counters(c: ClipmapStructure, regions: list[np.ndarray], extra: list[np.ndarray]) -> list[str]:
    """Injected and resolved voxels per level <= 1.1x the region (and ``extra``: slabs, inner exits); filtered
    voxels <= 1.1x the inner voxels with a child in the finer level's region. Returns a line per level."""
    counts = c.read_counters()
    lines = []
    for k in range(LEVELS):
        allowed = int((regions[k] | extra[k]).sum())
        injected, resolved, filtered = (int(counts[k, w]) for w in (6, 4, 7))
        assert injected <= 1.1 * allowed, (k, injected, allowed)  # 0 where all of it is in the inner region
        assert resolved <= 1.1 * allowed, (k, resolved, allowed)
        assert filtered == c.filters.filtered[k], (k, filtered, c.filters.filtered[k])  # GPU agrees with plan
        if k:
            want = int((parents(c, k, regions[k - 1] | extra[k - 1]) | extra[k]).sum())
            assert filtered <= 1.1 * want, (k, filtered, want)
        assert injected + filtered > 0, k  # every level holds part of the region (the camera is beside it)
        lines.append(f"L{k}: injected {injected} resolved {resolved} filtered {filtered} region {allowed}")
    return lines


@pytest.mark.parametrize("model", ["directional", "isotropic"])
def test_moved_object_updates_only_its_region_and_matches_a_rebuild(world, model: str) -> None:
    gpu, scene, _, frames = world
    gpu.ctx.__enter__()
    a = make(world, model)
    structure_step(a, frames, scene.camera, T0)
    ran = structure_step(a, frames, scene.camera, T1)
    assert ran["inject"] and ran["filter"]
    regions = reference_regions(a, frames.last.read("shadow_invalidation"))
    none = [np.zeros((N,) * 3, bool)] * LEVELS
    print("\n".join(check_counters(a, regions, none)))
    total = sum(int(r.sum()) for r in regions)
    assert total < 0.5 * LEVELS * N**3, total  # the region is a part of the levels: the bound means something
    injected = int(a.read_counters()[:, 6].sum())
    boxes = 0
    for r in regions:
        nz = np.argwhere(r)
        boxes += int(np.prod(nz.max(axis=0) - nz.min(axis=0) + 1))
    assert injected < 0.75 * boxes, (injected, boxes)  # per voxel, not the volumes' bounding boxes
    b = make(world, model, clipmap_update="full")
    structure_step(b, frames, scene.camera, T1)
    assert_equal_structures(snapshot(a), snapshot(b))


def joint_box(c: ClipmapStructure, k: int, inv) -> np.ndarray:
    """Level k's voxels in the bounding box of the old and new box (one voxel margin): the object may be
    re-voxelized as that one box, where that adds few voxels (plan.object_boxes), and they are then updated."""
    out = np.zeros((N,) * 3, bool)
    boxes = [lattice_box(c.lattice(k), lo, hi, N, margin=1) for lo, hi in inv.boxes]
    lo, hi = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
    out[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] = True
    return out


def write_sentinel(c: ClipmapStructure, k: int, v: np.ndarray) -> None:
    """SENTINEL into level k's storage texel of lattice voxel v (directional: its +x face)."""
    t = (v + c.origins[k]) % N
    if c.faces:
        b = c.store.block
        t = t + np.asarray(face_block(0)) * b + 1 + np.array([0, 0, k * b])
        tex = c.atlas
    else:
        tex = c.radiance[k]
    tex.write(SENTINEL.tobytes(), viewport=(*(int(x) for x in t), 1, 1, 1))


@pytest.mark.parametrize("model", ["directional", "isotropic"])
def test_sentinels_outside_the_region_survive(world, model: str) -> None:
    """Sentinels written after T0 -> T1 outside the region (and outside the inner voxels whose children are in
    the finer region) are still there, bit for bit, after T1 -> T0 (the same boxes and volumes)."""
    gpu, scene, _, frames = world
    gpu.ctx.__enter__()
    c = make(world, model)
    structure_step(c, frames, scene.camera, T0)
    structure_step(c, frames, scene.camera, T1)
    inv = frames.last.read("shadow_invalidation")
    regions = reference_regions(c, inv)
    rng = np.random.default_rng(7)
    picks = []
    for k in range(LEVELS):
        touched = regions[k] | (parents(c, k, regions[k - 1]) if k else False) | joint_box(c, k, inv)
        outside = np.argwhere(~touched)
        picks.append(outside[rng.choice(len(outside), 32, replace=False)])
        for v in picks[k]:
            write_sentinel(c, k, v)
    structure_step(c, frames, scene.camera, T0)
    want = SENTINEL.astype(np.float32)
    for k in range(LEVELS):
        got = stored(c, k)
        for x, y, z in picks[k]:
            value = got[0, x, y, z] if c.faces else got[x, y, z]
            assert np.array_equal(value, want), (k, (x, y, z), value)


@pytest.mark.parametrize("model", ["directional", "isotropic"])
def test_moving_camera_and_object(world, model: str) -> None:
    """Camera and object move together: the exposed slabs and inner exits are injected whole and the object's
    region per voxel. Sums equal those of the same frames updating whole levels (the reference); so do the
    voxels the update covers (region, slabs, exits, their inner parents: within one fp16 step), and every
    other voxel keeps, bit for bit, what it held before the move. Those kept voxels differ from the reference
    only by the float32 rounding of their light lookups, which are relative to the moved window's origin (a
    move of the camera alone has always kept them, tests/test_clipmap.py): bound one fp16 step (2^-10) of the
    level's largest value. A fresh rebuild at the new pose differs where rasterization is not translation
    invariant, within the camera-only tests' 1 % of the voxels."""
    gpu, scene, _, frames = world
    cam0 = moved_camera(scene.camera, (0.05, 0.05, 0.05))
    cam1 = moved_camera(cam0, np.array([9.0, -5.0, 8.5]) * (scene_extent(scene) / N))  # level 2 moves too
    want = _whole_level_reference(scene, model, cam0, cam1)
    gpu.ctx.__enter__()
    a = make(world, model)
    structure_step(a, frames, cam0, T0)
    old, before = [o.copy() for o in a.origins], snapshot(a)
    structure_step(a, frames, cam1, T1)
    regions = reference_regions(a, frames.last.read("shadow_invalidation"))
    extra, touched = [], []
    for k in range(LEVELS):
        exposed = exposed_voxels(old[k], a.origins[k], N)
        assert exposed.any() and not exposed.all(), k  # a move inside the window at every level
        if k:  # voxels that left the inner region (re-injected whole)
            exposed |= _old_inner(a, k, old) & ~parents(a, k, np.ones((N,) * 3, bool))
        extra.append(exposed)
        touched.append(regions[k] | exposed | (parents(a, k, touched[k - 1]) if k else False))
    print("\n".join(check_counters(a, regions, extra)))
    got = snapshot(a)
    for k in range(LEVELS):
        assert np.array_equal(got[f"sums{k}"], want[f"sums{k}"]), f"level {k}: sums differ"
        g, w = got[f"stored{k}"], want[f"stored{k}"]
        kept = np.roll(before[f"stored{k}"], tuple(int(x) for x in old[k] - a.origins[k]), axis=(-4, -3, -2))
        where = (slice(None), ~touched[k]) if a.faces else ~touched[k]
        assert np.array_equal(g[where], kept[where]), f"level {k}: a voxel outside the update changed"
        where = (slice(None), touched[k]) if a.faces else touched[k]
        assert within_fp16_step(g[where], w[where]).all(), f"level {k}: updated voxels differ from the reference"
        diff = np.abs(g.astype(np.float64) - w).max() / max(float(np.abs(w).max()), 1e-30)
        print(f"level {k}: kept voxels within {diff:.2e} of the largest value of the reference")
        assert diff <= 2.0**-10, k
    # And a fresh full rebuild at the new pose: equal but where the rasterizer's fixed-point vertex snapping is
    # not translation invariant for the kept voxels (a conservative fragment flips): the 1 % of the camera-only
    # tests (tests/test_clipmap_directional.py, tests/test_clipmap.py).
    b = make(world, model, clipmap_update="full")
    structure_step(b, frames, cam1, T1)
    fresh = snapshot(b)
    for k in range(LEVELS):
        differs = np.any(got[f"stored{k}"] != fresh[f"stored{k}"], axis=-1)
        differs = differs.any(axis=0) if a.faces else differs
        print(f"level {k}: {differs.mean():.2%} of the voxels differ from a fresh rebuild")
        assert differs.mean() <= 0.01, (k, float(differs.mean()))


@pytest.mark.parametrize("model", ["directional", "isotropic"])
def test_replayed_object_is_exact_under_a_window_move(world, model: str) -> None:
    """Replay levels (vbct/structures/clipmap/movers.py): with the camera moving, an object moved from T0 to T1
    leaves every level's sums bit-identical to those of the same camera frames with the object at T1 all
    along -- the kept voxels' static part was voxelized in the same lattices in both, and the object enters
    only through its records, made in this frame's lattice (re-voxelizing the old box instead would not have
    been exact: the kept voxels' fragments depend on the lattice they were voxelized in)."""
    _, scene, _, frames = world
    cam0 = moved_camera(scene.camera, (0.05, 0.05, 0.05))
    cam1 = moved_camera(cam0, np.array([9.0, -5.0, 8.5]) * (scene_extent(scene) / N))
    a, b = make(world, model), make(world, model)
    assert all(a.updater.replay), a.updater.replay  # the atrium's mover fits a record at every level
    structure_step(a, frames, cam0, T0)
    structure_step(a, frames, cam1, T1)
    structure_step(b, frames, cam0, T1)
    structure_step(b, frames, cam1, T1)
    for k in range(LEVELS):
        rec = a.updater.movers.records[(k, 0)]
        assert rec.box is not None and np.all(rec.box[1] > rec.box[0]), k  # the object is in the level
        assert np.array_equal(sums(a, k), sums(b, k)), f"level {k}: sums differ"


def _whole_level_reference(scene, model: str, cam0, cam1) -> dict[str, np.ndarray]:
    """The same two frames with whole levels re-injected (``use_region`` off), in a context of its own: its
    own motion and shadow passes see the object move too."""
    gpu = Gpu.create()
    try:
        gscene = GpuScene(gpu, scene, texture_size=128)
        c = make((gpu, scene, gscene, None), model)
        c.updater.use_region = False
        frames = StructureFrames(gpu, gscene)
        structure_step(c, frames, cam0, T0)
        structure_step(c, frames, cam1, T1)
        want = snapshot(c)
        gscene.release()
        return want
    finally:
        gpu.release()
        gpu.ctx.release()


def _old_inner(c: ClipmapStructure, k: int, old: list[np.ndarray]) -> np.ndarray:
    """Level k's voxels (new window) inside the inner region level k-1 had at its ``old`` origin."""
    g = [np.arange(N) + c.origins[k][a] for a in range(3)]
    lo = old[k - 1] // 2
    inside = [(g[a] >= lo[a]) & (g[a] < lo[a] + N // 2) for a in range(3)]
    return inside[0][:, None, None] & inside[1][None, :, None] & inside[2][None, None, :]
