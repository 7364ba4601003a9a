"""Chunk culling (vbct/scene_chunks.py, GpuScene.draw's ``cull``): the chunks partition the static triangles,
the cull tests never drop a box that reaches the volume, and every culled render equals the unculled one bit
for bit (``GpuScene.culling = False`` draws everything through the same reordered index buffer) while the draw
counters show the work fell: G-buffer, voxel lattice after a region update, shadow depth, whole frames."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from vbct.gl import Gpu
from vbct.gpu_scene import GpuScene, _interleave, buffer_origin
from vbct.passes.base import Frame, PassContext
from vbct.passes.gbuffer import GBufferPass
from vbct.passes.shadow_draw import DepthDrawer
from vbct.passes.voxelize import Lattice, Voxelizer
from vbct.renderer import Renderer
from vbct.scene.model import Camera
from vbct.scene_chunks import BoxVolume, ClipVolume, box_corners_many, build_chunks
from vbct.scenes import load_scene
from vbct.settings import RenderSettings
from vbct.structures.lattice import Counters, VoxelAccumulators
from vbct.transforms import look_at, ortho, perspective, world_to_lattice

# Looking from near one end wall into a corner of the atrium: most of the hall is behind the camera.
CORNER = Camera(eye=(-4.0, 2.0, 2.0), target=(-10.0, 1.0, 6.0), fov_y_deg=50.0, near=0.05, far=100.0)


@pytest.fixture(scope="module")
def atrium() -> Any:
    return load_scene("atrium")


@pytest.fixture(scope="module")
def scene(gpu: Gpu, atrium: Any) -> GpuScene:
    s = GpuScene(gpu, atrium)
    yield s
    s.release()


def unculled(scene: GpuScene, run: Any) -> Any:
    scene.culling = False
    try:
        return run()
    finally:
        scene.culling = True


# --- chunks and cull volumes (numpy) ------------------------------------------------------------------------
@pytest.mark.parametrize("shuffled", [False, True])
def test_chunks_partition_the_static_triangles(atrium: Any, shuffled: bool) -> None:
    """Source order kept where its runs are compact (the atrium's are); a shuffled triangle soup gets Morton
    chunks instead. Either way: contiguous ranges, each triangle once, source order inside a chunk."""
    origin = buffer_origin(atrium.parts)
    vertices, triangles = _interleave(atrium.parts, origin)
    if shuffled:
        triangles = triangles[np.random.default_rng(11).permutation(len(triangles))]
    ordered, _, chunks = build_chunks(vertices["p"], triangles, origin)
    assert np.array_equal(ordered, triangles) != shuffled
    assert len(chunks.first) == 32  # 8172 triangles / 256
    # Contiguous ranges covering the buffer, every triangle exactly once.
    assert chunks.first[0] == 0 and np.array_equal(chunks.first[1:], chunks.first[:-1] + chunks.count[:-1])
    assert chunks.first[-1] + chunks.count[-1] == triangles.size
    key = triangles.astype(np.int64) @ np.array([1, 1 << 20, 1 << 40], np.int64)
    where = {k: i for i, k in enumerate(key.tolist())}
    assert len(where) == len(key)  # no duplicate triangle in the scene: the mapping below is a permutation
    source = np.array([where[k] for k in (ordered.astype(np.int64) @ np.array([1, 1 << 20, 1 << 40])).tolist()])
    assert np.array_equal(np.sort(source), np.arange(len(triangles)))
    p = vertices["p"].astype(np.float64)[ordered] + origin
    for f, c, corners in zip(chunks.first // 3, chunks.count // 3, chunks.corners, strict=True):
        assert np.all(np.diff(source[f:f + c]) > 0)  # original order inside a chunk
        box = p[f:f + c].reshape(-1, 3)
        assert np.all(box >= corners.min(axis=0)) and np.all(box <= corners.max(axis=0))
    # Spatially compact: a chunk's box is a small part of the scene's.
    scene_extent = np.ptp(p.reshape(-1, 3), axis=0)
    chunk_extent = chunks.corners.max(axis=1) - chunks.corners.min(axis=1)
    assert np.median(np.prod(chunk_extent / scene_extent, axis=1)) < 0.1


def _points_inside_clip(points: np.ndarray, m: np.ndarray) -> np.ndarray:
    h = points @ m[:3, :3].T + m[:3, 3]
    w = points @ m[3, :3] + m[3, 3]
    return np.all(np.abs(h) <= w[..., None], axis=-1)


@pytest.mark.parametrize("projection", ["perspective", "ortho"])
def test_clip_volume_culls_only_boxes_outside(projection: str) -> None:
    """Boxes with a sample point inside the clip volume are never culled; culled boxes have none; most boxes
    that have none are culled (the test is not vacuous)."""
    rng = np.random.default_rng(3)
    lo = rng.uniform(-20, 20, (4000, 3))
    hi = lo + rng.uniform(0.1, 4, (4000, 3))
    proj = perspective(60, 1.5, 0.5, 30) if projection == "perspective" else ortho(-6, 6, -4, 4, 1, 25)
    m = proj @ look_at((1.0, 2.0, 3.0), (-5.0, 0.0, -4.0))
    keep = ClipVolume(m).overlaps(box_corners_many(lo, hi))
    t = np.linspace(0, 1, 9)
    grid = np.stack(np.meshgrid(t, t, t, indexing="ij"), -1).reshape(-1, 3)
    samples = lo[:, None] + grid[None] * (hi - lo)[:, None]  # (N, 729, 3)
    touched = _points_inside_clip(samples, m).any(axis=1)
    assert not np.any(touched & ~keep)
    assert touched.sum() > 100 and (~keep).sum() > 0.8 * (~touched).sum()


def test_box_volume_matches_interval_overlap() -> None:
    rng = np.random.default_rng(5)
    lo = rng.uniform(-10, 10, (2000, 3))
    hi = lo + rng.uniform(0, 3, (2000, 3))
    m = world_to_lattice(np.array([-4.0, -2.0, -3.0]), 0.25)
    keep = BoxVolume(m, (4.0, 8.0, 2.0), (20.0, 16.0, 30.0)).overlaps(box_corners_many(lo, hi))
    shift = np.array([4.0, 2.0, 3.0])
    f_lo, f_hi = (lo + shift) / 0.25, (hi + shift) / 0.25
    expect = np.all((f_hi >= [4, 8, 2]) & (f_lo <= [20, 16, 30]), axis=1)
    assert np.array_equal(keep, expect) and 0 < expect.sum() < len(expect)


# --- culled renders equal unculled ones ----------------------------------------------------------------------
def _snapshot(scene: GpuScene, run: Any) -> tuple[list[bytes], dict[str, int]]:
    scene.draw_counts.reset()
    images = run()
    c = scene.draw_counts
    return images, {"triangles": c.static_triangles, "chunks": c.static_chunks, "objects": c.dynamic_objects}


def test_gbuffer_culled_equals_unculled(gpu: Gpu, scene: GpuScene) -> None:
    settings = RenderSettings.create(width=96, height=64, temporal="off")
    gbuffer = GBufferPass(PassContext(gpu, scene, settings))
    frame = Frame(time=0.0, camera=CORNER, size=settings.render_size)

    def run() -> list[bytes]:
        gbuffer.execute(frame)
        g = gbuffer.gbuffer
        return [t.read() for t in g.textures.values()] + [g.depth.read()]

    culled, counts = _snapshot(scene, run)
    full, full_counts = _snapshot(scene, lambda: unculled(scene, run))
    assert culled == full
    assert np.frombuffer(full[-1], np.float32).min() < 1.0  # the camera sees geometry
    assert full_counts["chunks"] == len(scene.chunks.first)
    assert counts["chunks"] <= 0.5 * full_counts["chunks"], counts  # a corner: most chunks are behind the eye


def test_shadow_depth_culled_equals_unculled(gpu: Gpu, scene: GpuScene) -> None:
    """A light's ortho box over one corner of the hall (the shared DepthDrawer of every shadow map)."""
    depth = gpu.memory.depth_texture("test_culling", "depth", (128, 128))
    fbo = gpu.memory.framebuffer("test_culling", depth=depth)
    drawer = DepthDrawer(gpu, scene)
    centre = np.array([-9.0, 1.0, 5.0])
    view_proj = ortho(-2.0, 2.0, -2.0, 2.0, 0.5, 30.0) @ look_at(centre + 15.0 * np.array([0.32, 0.91, 0.27]),
                                                                centre)

    def run() -> list[bytes]:
        drawer.begin()
        drawer.draw(fbo, view_proj, centre, 0.0)
        drawer.end()
        return [depth.read()]

    culled, counts = _snapshot(scene, run)
    full, full_counts = _snapshot(scene, lambda: unculled(scene, run))
    assert culled == full
    d = np.frombuffer(full[0], np.float32)
    assert d.min() < 1.0 and (d < 1.0).mean() > 0.5  # the box is full of casters
    assert counts["chunks"] <= 0.5 * full_counts["chunks"], counts


@pytest.mark.parametrize("coverage,exact_clip", [("conservative", False), ("msaa", False), ("conservative", True)])
def test_region_voxelization_culled_equals_unculled(gpu: Gpu, scene: GpuScene, atrium: Any, coverage: str,
                                                    exact_clip: bool) -> None:
    """Re-voxelizing the static geometry of one box (a dirty region, a clipmap slab) into a cleared lattice."""
    lattice = Lattice.cube_around(*atrium.bounds(), 32)
    voxelizer = Voxelizer(gpu, scene, coverage, directional=True)
    counters = Counters(gpu, "test_culling", f"counters_{coverage}_{exact_clip}")
    acc = VoxelAccumulators(gpu, "test_culling", (32, 32, 32), False, prefix=f"{coverage}_{exact_clip}_",
                            directional=True)
    box = ((2, 2, 2), (10, 10, 12))  # a corner of the hall: 7 of 32 chunks reach it (22 % of the triangles)

    def run() -> list[bytes]:
        acc.clear()
        counters.reset()
        voxelizer.run(lattice, "accumulate", counters, accumulators=acc, clip_min=box[0], clip_max=box[1],
                      static=True, dynamic=False, exact_clip=exact_clip)
        return [img.read() for img in acc.images] + [counters.buffer.read()]

    culled, counts = _snapshot(scene, run)
    full, full_counts = _snapshot(scene, lambda: unculled(scene, run))
    assert culled == full
    assert np.frombuffer(full[-1], np.uint32)[0] > 100  # fragments were written in the box (floor and walls)
    total = scene.static.index_count // 3
    assert full_counts["triangles"] == total
    assert counts["triangles"] < 0.3 * total, counts


@pytest.mark.parametrize("config", [{"structure": "dense", "voxels": 32},
                                    {"structure": "clipmap", "voxels": 32, "levels": 3}])
def test_frames_culled_equal_unculled(gpu: Gpu, atrium: Any, config: dict[str, Any]) -> None:
    """Whole frames (every pass: cascades, G-buffer, voxelization of the moving block, clipmap slabs as the
    camera moves), culled and unculled."""
    cameras = [CORNER, Camera(eye=(-2.0, 2.5, 1.0), target=(-9.0, 1.5, 5.0), fov_y_deg=50.0, near=0.05, far=100.0)]
    images = []
    for culling in (True, False):
        with Renderer(atrium, RenderSettings.create(width=48, height=32, **config), gpu=gpu) as r:
            assert r.gpu_scene is not None
            r.gpu_scene.culling = culling
            images.append([r.render(time=t, camera=c).hdr for t, c in zip((0.0, 0.5), cameras, strict=True)])
    for a, b in zip(*images, strict=True):
        assert np.array_equal(a, b)


def test_depth_map_without_a_fragment_stage_for_opaque_chunks_is_the_same(gpu: Gpu, scene: GpuScene) -> None:
    """DepthDrawer draws static chunks and dynamic objects without a cut-out material with no fragment stage
    (shaders/shadow_opaque.frag) and the others with shadow.frag's discard: the depth map equals the one
    program's bit for bit (nearest depth whatever the order), the dynamic objects' too (the mover alone, as the
    shadow caches draw it), and the cut-out chunks must take the discarding program (all through the empty one,
    the holes fill in)."""
    depth = gpu.memory.depth_texture("test_culling", "depth_split", (256, 256))
    fbo = gpu.memory.framebuffer("test_culling", depth=depth)
    drawer = DepthDrawer(gpu, scene)
    lo, hi = scene.scene.bounds()
    centre = (np.asarray(lo) + np.asarray(hi)) / 2
    r = float(np.linalg.norm(np.asarray(hi) - np.asarray(lo))) / 2
    view_proj = ortho(-r, r, -r, r, 0.1 * r, 3.0 * r) @ look_at(centre + 1.5 * r * np.array([0.32, 0.91, 0.27]),
                                                               centre)

    def draw(cutout: np.ndarray, dynamic_cutout: list[bool], **only: Any) -> bytes:
        kept = scene.cutout_chunks, scene.cutout_dynamic
        scene.cutout_chunks, scene.cutout_dynamic = cutout, dynamic_cutout
        try:
            drawer.begin()
            drawer.draw(fbo, view_proj, centre, 0.0, **only)
            drawer.end()
            return depth.read()
        finally:
            scene.cutout_chunks, scene.cutout_dynamic = kept

    cutout, movers = scene.cutout_chunks, scene.cutout_dynamic
    assert 0 < cutout.sum() < len(cutout)  # the atrium has both kinds of chunk
    assert movers == [False]  # and a mover without a cut-out: drawn with no fragment stage
    split = draw(cutout, movers)
    assert split == draw(np.ones_like(cutout), [True])  # everything through shadow.frag
    assert split != draw(np.zeros_like(cutout), [False])  # everything without a fragment stage: the cut-outs cast
    mover = draw(cutout, movers, static=False, only_dynamic=0)
    assert np.frombuffer(mover, "f4").min() < 1.0  # the mover is in the map
    assert mover == draw(cutout, [True], static=False, only_dynamic=0)
