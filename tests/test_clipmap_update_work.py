"""The clipmap's update work outside its own passes: a level's sun injection map is kept while the level's part
within the scene stays inside it (vbct/passes/sun_inject.py leaves_box), and what it then injects equals what a
map fitted afresh at the new place gives.

atrium_static (it has a sun), 3 levels of 32^3 with the finest extent of tests/test_clipmap.py: the coarsest
level spans the scene's diagonal, so a camera move of a few of its voxels keeps the scene inside its map.
"""

from __future__ import annotations

import numpy as np
import pytest
from drive import StructureFrames, moved_camera, structure_step

from vbct.gl import Gpu
from vbct.gpu_scene import GpuScene
from vbct.passes.sun_inject import FOOTPRINT_MARGIN_TEXELS, in_footprint, lattice_key, leaves_box, scene_part
from vbct.passes.voxel_faces import FaceShading
from vbct.passes.voxelize import Lattice
from vbct.renderer import RenderSettings
from vbct.scenes import load_scene
from vbct.shadow_fit import fit_lattice, sun_rotation
from vbct.structures.clipmap import ClipmapStructure

N, LEVELS = 32, 3
SCENE = (np.array([0.0, 0.0, 0.0]), np.array([10.0, 4.0, 10.0]))


def _window(origin: tuple[float, float, float]) -> Lattice:
    return Lattice(origin=np.asarray(origin, np.float64), voxel_size=1.0, dims=(N,) * 3, storage_dims=(N,) * 3)


def test_scene_part_and_footprint() -> None:
    # The part of a window within the scene, padded by SCENE_PAD_VOXELS voxels; None outside it.
    lo, hi = scene_part(_window((-14.0, -4.0, -4.0)), SCENE)  # type: ignore[misc]
    np.testing.assert_array_equal(lo, [-2.0, -2.0, -2.0])
    np.testing.assert_array_equal(hi, [12.0, 6.0, 12.0])
    assert scene_part(_window((100.0, 0.0, 0.0)), SCENE) is None
    # A map fitted to a box holds the box, and points past the box within its square footprint; a point within
    # FOOTPRINT_MARGIN_TEXELS of the footprint's edge counts as outside.
    sun = np.array([0.3, 0.9, 0.2])
    box = (np.array([-8.0, -8.0, -8.0]), np.array([24.0, 24.0, 24.0]))
    fit = fit_lattice(sun, box[0], box[1], 128, *SCENE)
    assert in_footprint(fit, *box)
    centre = np.linalg.inv(fit.view_proj)[:3, 3]  # world point at the map's centre (clip x = y = 0)
    right = sun_rotation(sun)[:3, :3].T @ np.array([1.0, 0.0, 0.0])  # the map's x axis in the world
    half, texel = fit.size / 2 * fit.texel_world, fit.texel_world

    def at(d: float) -> bool:
        p = centre + right * d
        return in_footprint(fit, p, p + 1e-9)

    far = centre + right * 0.9 * half
    assert at(0.9 * half) and not np.all((box[0] <= far) & (far <= box[1])), "past the box, in the footprint"
    assert at(half - (FOOTPRINT_MARGIN_TEXELS + 0.5) * texel)
    assert not at(half - (FOOTPRINT_MARGIN_TEXELS - 0.5) * texel)
    assert not at(-half - texel)


@pytest.fixture(scope="module")
def world():
    gpu = Gpu.create()
    scene = load_scene("atrium_static")
    gscene = GpuScene(gpu, scene, texture_size=128)
    yield gpu, scene, gscene
    gscene.release()
    gpu.release()


def _settings(update: str = "incremental") -> RenderSettings:
    lo, hi = load_scene("atrium_static").bounds()
    return RenderSettings.create(width=64, height=64, structure="clipmap", voxels=N, levels=LEVELS,
                                 clipmap_extent=float(np.linalg.norm(hi - lo)) / 2 ** (LEVELS - 1),
                                 clipmap_update=update)


def test_coarse_level_keeps_its_sun_map_and_injects_what_a_fresh_map_gives(world) -> None:
    gpu, scene, gscene = world
    frames = StructureFrames(gpu, gscene)
    a = ClipmapStructure(gpu, gscene, _settings())
    cam0 = moved_camera(scene.camera, (0.05, 0.05, 0.05))
    structure_step(a, frames, cam0)
    top = LEVELS - 1
    maps = frames.shadow.injection.maps
    key = lattice_key(a.lattice(top))
    fit0 = maps[key].fit.view_proj.copy()
    cam1 = moved_camera(cam0, (6.0 * a.level_voxel(top), 0.0, 0.0))  # past the map's margin of N / 8 voxels
    structure_step(a, frames, cam1)
    assert leaves_box(a.lattice(top), maps[key].box), "the move must take the window out of the map's box"
    assert np.array_equal(maps[key].fit.view_proj, fit0), "the coarsest level's map was refitted"
    # The same update with a map fitted afresh at the new place (a ShadowPass of its own).
    with gpu.memory.scope("test_fresh_sun_map"):  # its maps beside the first ShadowPass's
        fresh = StructureFrames(gpu, gscene)
        b = ClipmapStructure(gpu, gscene, _settings("full"))
        structure_step(b, fresh, cam1)
    assert not np.array_equal(fresh.shadow.injection.maps[key].fit.view_proj, fit0)
    got, want = a.read_faces(top, raw=True), b.read_faces(top, raw=True)
    # Both maps share the texel grid (snapped through the scene's centre) and the depth range (the scene's), so
    # a surface stores the same depth in either; only the rasterizer's fixed-point snapping of the map's
    # triangles, which is not translation invariant, may flip a texel at a silhouette: measured 0.075 % of the
    # face values (99.92 % bit-equal), the largest change 0.12 of the level's peak (one lit tap of a PCF
    # lookup); the bound leaves that 2.7x room and fails on any systematic shift of the map.
    step = np.maximum(np.abs(want), 2.0 ** -14) * 2.0 ** -10
    close = np.abs(got - want) <= step
    assert close.mean() >= 0.998, f"{1 - close.mean():.3%} of face values differ by more than one fp16 step"


def test_two_pass_injection_equals_one_pass_and_lights_only_voxels_with_fragments(world) -> None:
    """The clipmap's directional injection lists the voxels holding fragments, then lights them densely
    (voxel_inject_faces.comp INJECT_LIST): every level's faces equal the one-pass injection's bit for bit, and
    the lit pass runs over exactly the voxels whose coverage or albedo weight is non-zero."""
    gpu, scene, gscene = world
    with gpu.memory.scope("test_two_pass"):  # a ShadowPass beside the other tests'
        _two_pass_levels(gpu, scene, gscene)


def _two_pass_levels(gpu: Gpu, scene: object, gscene: GpuScene) -> None:
    frames = StructureFrames(gpu, gscene)
    c = ClipmapStructure(gpu, gscene, _settings())
    structure_step(c, frames, moved_camera(scene.camera, (0.05, 0.05, 0.05)))  # type: ignore[attr-defined]
    store = c.store
    tiny = gpu.memory.buffer("test", "tiny_inject_list", reserve=4 * (1 + 5 * N * N))
    for k in range(LEVELS):
        compact = store.shading[k]
        assert isinstance(compact, FaceShading) and compact.compact is not None

        def inject(shading: FaceShading, k: int = k) -> np.ndarray:
            """The whole level injected (its inner region too, unlike an update) by ``shading``."""
            shading.inject(c.lattice(k), store.counters[k], frames.shadow, store.atlas, (0, 0, 0), (N, N, N),
                           face_stride=store.block, out_offset=(1, 1, 1 + k * store.block),
                           bias_voxels=c.updater.bias_voxels, prepare=lambda p: store.use_region(p, None),
                           frame=c.geometry.inject_frame(k))
            return c.read_faces(k, raw=True)

        two_pass = inject(compact)
        with_fragments = (c.read_accumulator(k, 3) > 0) | (c.read_accumulator(k, 16) > 0)  # coverage, albedo weight
        assert int(np.frombuffer(compact.compact.read(4), np.uint32)[0]) == int(with_fragments.sum()) > 0
        assert two_pass.any()
        one_pass = inject(FaceShading(gpu, gscene, c.coverage, store.accumulators[k], region_mask=True))
        assert np.array_equal(one_pass, two_pass), f"level {k}: the one-pass injection differs"
        # A list that holds 5 rows of the box at a time: the box is injected in z slabs, with the same faces.
        small = FaceShading(gpu, gscene, c.coverage, store.accumulators[k], region_mask=True, compact=tiny)
        atlas_zero(store)
        assert np.array_equal(inject(small), two_pass), f"level {k}: the slab-wise injection differs"


def atlas_zero(store: object) -> None:
    """Every face of every level zero, so that what an injection leaves unwritten shows."""
    atlas = store.atlas  # type: ignore[attr-defined]
    atlas.write(bytes(atlas.width * atlas.height * atlas.depth * 8))
