"""Directional voxels in the clipmap (--structure clipmap --voxel-model directional, issue 11) on the real GL:
light stays on its side of thin geometry, the face convention, the inner regions' per-face front-to-back
downsample, incremental update equal to a full rebuild, and memory within 2.5x the isotropic clipmap.

Leak scenes and measures are tests/test_directional.py's (tests/leak_scenes.py) at 64^3 x 6 levels, the finest
level sized to hold the test's box from the camera (leak_scenes.clipmap_extent_holding): the thin wall's whole
volume (finest voxel 0.51 m: the camera is 14 m above the floor; the slab stays 1/8 of the dense voxel, 1/30 of
this one), the sealed room's outer box (finest voxel 0.13 / 0.15 m: 31 / 27 voxels across inside). Bounds from
issue 11: 2 % axis-aligned, 5 % turned 45 degrees for the wall, 2 % for the room. Measured on llvmpipe:
directional wall slab 0.16 % / 2.5 %, quad 0.16 % / 2.5 %, room 1.04 % / 1.94 %; isotropic (msaa, the
clipmap's former default) 34 % / 12 %, 47 % / 67 %, 7.2 % / 3.9 %.
"""

from __future__ import annotations

import numpy as np
import pytest
from drive import StructureFrames, exposed_voxels, moved_camera, structure_step
from leak_scenes import clipmap_extent_holding, room_bounds, sealed_room, thin_wall
from test_directional import N, _lit_quad, _mip_faces, room_leak, wall_leak
from voxel_tools import write_channel

from vbct.gl import Gpu
from vbct.gpu_scene import GpuScene
from vbct.renderer import Renderer, RenderSettings
from vbct.scenes import load_scene
from vbct.structures.clipmap import ClipmapStructure
from vbct.structures.probe import probe_samples

SENTINEL = 0xA5A5A5A5


def _wall_extent(kind: str, yaw: float) -> float:
    scene = thin_wall(N, kind, yaw)
    return clipmap_extent_holding(scene, *scene.bounds(), N)


@pytest.mark.parametrize("yaw", [0.0, 45.0])
@pytest.mark.parametrize("kind", ["slab", "quad"])
def test_thin_wall_keeps_the_far_side_dark(gpu: Gpu, kind: str, yaw: float) -> None:
    leak = wall_leak(gpu, kind, yaw, structure="clipmap", clipmap_extent=_wall_extent(kind, yaw))
    assert leak <= (0.02 if yaw == 0.0 else 0.05), (kind, yaw, leak)


@pytest.mark.parametrize("yaw", [0.0, 45.0])
def test_sealed_room_stays_dark_inside(gpu: Gpu, yaw: float) -> None:
    extent = clipmap_extent_holding(sealed_room(yaw), *room_bounds(yaw), N)
    leak = room_leak(gpu, yaw, structure="clipmap", clipmap_extent=extent)
    assert leak <= 0.02, (yaw, leak)


def test_isotropic_clipmap_leaks_through_the_same_quad(gpu: Gpu) -> None:
    """The measure can fail for the clipmap too: isotropic levels show the lit side's light behind (47 %)."""
    assert wall_leak(gpu, "quad", 0.0, "isotropic", "clipmap", clipmap_extent=_wall_extent("quad", 0.0)) > 0.3


def test_face_convention(gpu: Gpu) -> None:
    """Face +x holds the radiance leaving towards +x: a level-0 voxel lit on its +x face only is seen by a cone
    travelling -x (at the Lambert value albedo E / pi = 0.509, within 1 %: 8-bit albedo and fp16) and not by one
    travelling +x, nor along z. The voxels the quad covers are opaque to all of them (coverage on all six faces).
    The lit face may lie in the voxel in front of the covered one (voxelize.frag's face sums, at this phase:
    the quad is 69 % across its voxel), so the two are checked at their own voxels."""
    scene = _lit_quad()
    extent = clipmap_extent_holding(scene, np.array([0.0, -1.0, -1.0]), np.array([0.1, 1.0, 1.0]), 32)
    s = RenderSettings.create(width=16, height=16, structure="clipmap", voxels=32, levels=2,
                              voxel_model="directional", clipmap_extent=extent, terms=("diffuse",))
    with Renderer(scene, s, gpu=gpu) as r:
        r.render(0.0)
        st = r.structure
        faces = st.read_faces(0)
        lit = faces[..., :3].mean(axis=-1) > 0
        assert lit[0].sum() >= 36 and not lit[1:].any(), [int(lit[f].sum()) for f in range(6)]  # +x face only
        covered = faces[..., 3] > 0
        assert all(np.array_equal(covered[0], covered[f]) for f in range(6))  # one opacity on all six faces
        voxel_lit = np.argwhere(lit[0])[len(np.argwhere(lit[0])) // 2]
        voxel_covered = np.argwhere(covered[0])[len(np.argwhere(covered[0])) // 2]
        want = 0.8 * 2.0 / np.pi
        for direction, expected in (((-1, 0, 0), want), ((1, 0, 0), 0.0), ((0, 0, 1), 0.0), ((0, 0, -1), 0.0)):
            at = np.stack([st.lattice(0).origin + (v + 0.5) * st.voxel_size() for v in (voxel_lit, voxel_covered)])
            got = probe_samples(gpu, st, at, np.array([st.voxel_size()] * 2), direction=direction)
            radiance = got[0, :3] / st.radiance_scale
            assert abs(got[1, 3] - 1.0) < 1e-3, (direction, got)
            assert np.allclose(radiance, expected, rtol=0.01, atol=1e-6), (direction, radiance, expected)


# --- update and filter on a real scene (atrium), 32^3 x 3 as tests/test_clipmap.py ----------------------------
CN, LEVELS = 32, 3


@pytest.fixture(scope="module")
def world():
    gpu = Gpu.create()
    scene = load_scene("atrium_static")
    # With the atrium's sky: a level's sky maps are fitted to the scene, not to the level (vbct/passes/sky_inject.py),
    # so kept voxels read the maps a rebuild reads. (With maps fitted to each level and refitted as it moved,
    # 1.1 % of level 1's voxels differed from a rebuild after the (3, -2, 5) move, 0.2 % without the sky.)
    assert scene.sky is not None  # the update-equals-rebuild tests run with the sky injected
    gscene = GpuScene(gpu, scene, texture_size=128)
    yield gpu, scene, gscene, StructureFrames(gpu, gscene)
    gscene.release()
    gpu.release()


def _settings(**kw: object) -> RenderSettings:
    lo, hi = load_scene("atrium_static").bounds()
    base = dict(width=64, height=64, structure="clipmap", voxels=CN, levels=LEVELS, voxel_model="directional",
                clipmap_extent=float(np.linalg.norm(hi - lo)) / 2 ** (LEVELS - 1))
    return RenderSettings.create(**(base | kw))





@pytest.mark.parametrize("move", [(7, 0, 0), (3, -2, 5)])
def test_incremental_equals_full_rebuild(world, move) -> None:
    """The sums of the exposed slabs equal the full rebuild's exactly and the rest keep sentinels (structure a);
    without sentinels (structure c: a sentinel read by a re-injected inner exit would count as a difference),
    the faces of the exposed slabs (radiance and opacity, inner regions refiltered included) equal the full
    rebuild's bit for bit, and the kept voxels equal it but where the rasterizer's fixed-point vertex snapping is
    not translation invariant (a conservative fragment flips a kept voxel's face sums, hence a face normal, and
    the inner-region downsample carries it up a level). With the atrium's sky on (every face lit, so every
    flipped normal shows): measured 0.10 / 0.04 / 0.12 % of the voxels per level for (7, 0, 0), 0.42 / 0.90 /
    0.35 % for (3, -2, 5); bound 1 % (tests/test_clipmap.py bounds isotropic attributes alike). Before the
    sky's scene-wide maps and the fixed injection frame (vbct/passes/sky_inject.py, InjectFrame): 1.1-1.5 % on
    level 1 for (3, -2, 5)."""
    gpu, scene, gscene, frames = world
    a = ClipmapStructure(gpu, gscene, _settings())
    c = ClipmapStructure(gpu, gscene, _settings())
    cam0 = moved_camera(scene.camera, (0.05, 0.05, 0.05))
    structure_step(a, frames, cam0)
    structure_step(c, frames, cam0)
    old = [o.copy() for o in a.origins]
    for acc in a.accumulators:
        write_channel(acc, 7, np.full(CN ** 3, SENTINEL, np.uint32))
    cam1 = moved_camera(cam0, np.asarray(move, float) * a.voxel0)
    assert structure_step(a, frames, cam1)["voxelize"]
    structure_step(c, frames, cam1)
    b = ClipmapStructure(gpu, gscene, _settings(clipmap_update="full"))
    structure_step(b, frames, cam1)
    for k in range(LEVELS):
        assert np.array_equal(a.origins[k], b.origins[k])
        exposed = exposed_voxels(old[k], a.origins[k], CN)
        ch7_a, ch7_b = a.read_accumulator(k, 7), b.read_accumulator(k, 7)
        assert np.array_equal(ch7_a[exposed], ch7_b[exposed]), f"level {k}: re-voxelized slab differs"
        assert np.all(ch7_a[~exposed] == SENTINEL), f"level {k}: voxels outside the slabs were rewritten"
        differs = np.any(c.read_faces(k) != b.read_faces(k), axis=(0, -1))  # any face of the voxel
        assert not differs[exposed].any(), f"level {k}: faces of the re-voxelized slabs differ"
        print(f"level {k}: {100 * differs.mean():.3f} % of the voxels differ from the rebuild")
        assert differs.mean() <= 0.01, (k, float(differs.mean()))


def test_dynamic_object_boxes_equal_full_rebuild() -> None:
    """A moving object re-voxelized in its old and new boxes, still camera (same origins): the sums and faces
    equal a full rebuild's bit for bit on every level. (Level 2 once missed a few fragments in voxels on the
    box's faces, 5 of 32^3: llvmpipe clipped against the voxelizer's clip distances with clipping disabled,
    cutting conservatively grown triangles at the box; shaders/voxelize.geom u_hardware_clip.)"""
    gpu = Gpu.create()
    try:
        scene = load_scene("atrium")
        gscene = GpuScene(gpu, scene, texture_size=128)
        frames = StructureFrames(gpu, gscene)
        a = ClipmapStructure(gpu, gscene, _settings())
        structure_step(a, frames, scene.camera, time=0.0)
        assert structure_step(a, frames, scene.camera, time=0.7)["voxelize"]
        assert 0 < int(a.read_counters()[:, 4].sum()) < LEVELS * CN ** 3 // 4  # only the boxes
        b = ClipmapStructure(gpu, gscene, _settings(clipmap_update="full"))
        structure_step(b, frames, scene.camera, time=0.7)
        for k in range(LEVELS):
            for ch in range(a.accumulators[k].channels):
                assert np.array_equal(a.read_accumulator(k, ch), b.read_accumulator(k, ch)), (k, ch)
            differs = np.any(a.read_faces(k, raw=True) != b.read_faces(k, raw=True), axis=(0, -1))
            assert not differs.any(), (k, int(differs.sum()))
        gscene.release()
    finally:
        gpu.release()
        gpu.ctx.release()


def test_inner_regions_compose_faces_front_to_back(world) -> None:
    """After an incremental move, level k's inner region (the voxels level k-1 covers) holds, per face, the dense
    mips' front-to-back rule applied to level k-1 (tests/test_directional.py _mip_faces), within fp16 rounding
    of the one stored level (2^-10 relative, plus 1e-6)."""
    gpu, scene, gscene, frames = world
    world[0].ctx.__enter__()  # the dynamic-object test made its own context current
    c = ClipmapStructure(gpu, gscene, _settings())
    structure_step(c, frames, scene.camera)
    structure_step(c, frames, moved_camera(scene.camera, (5.3 * c.voxel0, -1.1 * c.voxel0, 2.7 * c.voxel0)))
    for k in range(1, LEVELS):
        lo, hi = c.inner_box(k)  # type: ignore[misc]
        sl = (slice(None), *(slice(x, y) for x, y in zip(lo, hi, strict=True)))
        got = c.read_faces(k, raw=True)[sl].astype(np.float64)
        want = _mip_faces(c.read_faces(k - 1, raw=True).astype(np.float64)).astype(np.float16).astype(np.float64)
        assert np.allclose(got, want, rtol=2 ** -10, atol=1e-6), (k, float(np.abs(got - want).max()))
        assert (got[..., 3] > 0).any(), k  # the region holds geometry (the test can fail)


def _bytes(gpu: Gpu, structure: ClipmapStructure) -> int:
    prefix = structure.store.prefix  # every allocation of the clipmap's storage is named with it
    total = sum(e.bytes for (_, _, name), e in gpu.memory.entries.items() if name.startswith(prefix))
    assert total > 0
    return total


def test_memory_within_two_and_a_half_times_isotropic(world) -> None:
    """Issue 11: radiance x6 and accumulators not: the directional clipmap's allocations (sums, face atlas,
    counters) at most 2.5x the isotropic one's (sums, attributes, per-level radiance, atlas). Measured 2.1x
    at 64^3 x 6 (N^3 per level: 68 bytes of sums + 6 x 8 (66/64)^3 of faces against 32 + 8 + 8 + 8.8)."""
    gpu, _, gscene, _ = world
    iso = ClipmapStructure(gpu, gscene, _settings(voxels=64, levels=6, voxel_model="isotropic"))
    faces = ClipmapStructure(gpu, gscene, _settings(voxels=64, levels=6))
    ratio = _bytes(gpu, faces) / _bytes(gpu, iso)
    print(f"directional / isotropic clipmap memory: {ratio:.3f}")
    assert 1.5 < ratio <= 2.5, ratio
