"""Clipmap movers drawn beside the static geometry (vbct/structures/clipmap/movers.py LevelMovers.update): every
replay level's records are drawn together after the levels' static draws, with no finish between, each
(level, object) record in a tile of a 2-tile raster balanced by triangles (movers.record_tiles), and each
level's static geometry in tile k mod 2 (update.static_tile), so llvmpipe shades them on two threads at once.
A tile other than 0 may change an interpolated attribute in its last bit, so a full rebuild draws the objects
in the records' tiles too (ClipmapUpdater.tiled): with two objects, the incremental update's sums equal a full
rebuild's bit for bit with the camera still, and within the rasterizer's translation jitter of the kept voxels
(1 %, tests/test_clipmap.py) with it moving.

Real GL: the atrium with a second mover on another path (tests/test_dense_movers.py two_movers), 3 levels of
32^3 over it, the camera between the movers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from drive import StructureFrames, moved_camera, structure_step
from test_dense_movers import two_movers

from vbct.gl import Gpu
from vbct.gpu_scene import GpuScene
from vbct.renderer import RenderSettings
from vbct.structures.clipmap import ClipmapStructure
from vbct.structures.clipmap.movers import record_tiles

N, LEVELS = 32, 3
T0, T1 = 0.0, 0.7


@pytest.fixture(scope="module")
def world():
    gpu = Gpu.create()
    scene = two_movers()
    scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, eye=(-1.5, 1.5, 0.8),
                                                                  target=(-5.3, 0.35, 1.2)))
    gscene = GpuScene(gpu, scene, texture_size=128)
    yield gpu, scene, gscene, StructureFrames(gpu, gscene)
    gscene.release()
    gpu.release()
    gpu.ctx.release()


def make(world, **kw) -> ClipmapStructure:
    gpu, scene, gscene, _ = world
    lo, hi = scene.bounds()
    settings = RenderSettings.create(width=64, height=64, structure="clipmap", voxels=N, levels=LEVELS,
                                     shadow_size=512, clipmap_extent=float(np.linalg.norm(hi - lo)) / 2 ** (LEVELS - 1),
                                     **kw)
    return ClipmapStructure(gpu, gscene, settings)


def sums(c: ClipmapStructure, k: int) -> np.ndarray:
    return np.stack([c.read_accumulator(k, ch) for ch in range(c.accumulators[k].channels)])


@pytest.mark.parametrize("camera_moves", [False, True])
def test_two_movers_in_two_tiles_equal_a_full_rebuild(world, camera_moves: bool) -> None:
    gpu, scene, _, frames = world
    gpu.ctx.__enter__()
    a = make(world)
    assert all(a.updater.replay), a.updater.replay
    assert a.updater.tiles == [[(0, 2), (1, 2)]] * LEVELS, a.updater.tiles  # equal objects: one in each tile
    cam1 = moved_camera(scene.camera, (0.4, -0.3, 0.5)) if camera_moves else scene.camera
    structure_step(a, frames, scene.camera, T0)
    structure_step(a, frames, cam1, T1)
    b = make(world, clipmap_update="full")
    assert all(b.updater.tiled)
    structure_step(b, frames, cam1, T1)
    both = [k for k in range(LEVELS) if all(a.updater.movers.records.get((k, i)) is not None and
                                            a.updater.movers.records[(k, i)].box is not None for i in range(2))]
    assert len(both) >= 2, both  # levels recording both objects, one in each tile: the comparison means something
    for k in range(LEVELS):
        assert np.array_equal(a.origins[k], b.origins[k])
        got, want = sums(a, k), sums(b, k)
        if camera_moves:  # kept voxels were voxelized in the old window: the rasterizer's translation jitter
            differs = np.any(got != want, axis=0).mean()
            assert differs <= 0.01, (k, float(differs))
        else:
            assert np.array_equal(got, want), f"level {k}: {int(np.any(got != want, axis=0).sum())} voxels differ"


def test_record_tiles_balance_every_level_and_object() -> None:
    # Sponza's three movers (bunny 16301, teapot 6320, small bunny 3851 triangles) at its four replay levels.
    tiles = record_tiles([16301, 6320, 3851], [False, False, True, True, True, True])
    assert tiles[0] == tiles[1] == [(0, 2)] * 3  # levels that do not record: the static tile, never used
    load = [0, 0]
    for level in tiles[2:]:
        for tri, (t, count) in zip([16301, 6320, 3851], level, strict=True):
            assert count == 2
            load[t] += tri
    assert {t for level in tiles[2:] for t, _ in level} == {0, 1}
    assert abs(load[0] - load[1]) <= 3851, load  # within the smallest object of an even split
