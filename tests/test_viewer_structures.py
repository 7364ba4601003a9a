"""The viewer's structure cache on a real Renderer: switching back reuses the kept structure (same object, same
image), a build that would exceed the memory budget evicts the least recently used one, and nothing survives
the renderer's release."""

from __future__ import annotations

import numpy as np

from vbct.gl import Gpu
from vbct.renderer import Renderer
from vbct.scenes import load_scene
from vbct.settings import RenderSettings
from vbct.viewer_structures import StructureCache


def _settings() -> RenderSettings:
    return RenderSettings.create("dense", width=48, height=36, voxels=16, shadow_size=256)


def test_switching_back_reuses_the_kept_structure(gpu: Gpu) -> None:
    cache = StructureCache()
    with Renderer(load_scene("cornell"), _settings(), gpu=gpu, structures=cache) as r:
        first = r.render().hdr
        dense = r.structure
        r.configure(structure="svo")
        r.render()
        assert "dense" in cache.kept and r.structure.name == "svo"
        r.configure(structure="none")
        assert set(cache.kept) == {"dense", "svo"}
        r.configure(structure="dense", voxels=16)
        assert r.structure is dense and cache.last_built is None  # not rebuilt
        assert np.array_equal(r.render().hdr, first)  # and still holds the same voxels
        r.configure(voxels=32)  # same kind, other settings: a new one, the old one released (one per kind)
        assert r.structure is not dense and r.structure.n == 32 and "dense" not in cache.kept
        namespace = r.namespace
    assert gpu.memory.live_objects(namespace) == []


def _total(gpu: Gpu) -> int:
    return sum(e.bytes for e in gpu.memory.entries.values())


def test_a_build_over_the_budget_evicts_the_least_recently_used(gpu: Gpu) -> None:
    clipmap = {"structure": "clipmap", "levels": 2, "voxels": 16}
    none = RenderSettings.create("none", width=48, height=36, shadow_size=256)
    with Renderer(load_scene("cornell"), none, gpu=gpu) as probe:  # the peak while building a clipmap
        before, peak = _total(gpu), [0]
        reserve = gpu.memory._reserve

        def watch(group: str, name: str, nbytes: int, replace: bool) -> None:
            peak[0] = max(peak[0], _total(gpu) + nbytes)
            reserve(group, name, nbytes, replace)

        gpu.memory._reserve = watch  # type: ignore[method-assign]
        try:
            probe.configure(**clipmap)
        finally:
            del gpu.memory._reserve
        clipmap_bytes = peak[0] - before
    cache = StructureCache()
    with Renderer(load_scene("cornell"), _settings(), gpu=gpu, structures=cache) as r:
        r.render()
        dense_bytes = r.structure.memory_bytes()
        r.configure(structure="svo")
        r.render()
        r.configure(structure="none")
        # Half the dense grid short of keeping everything (the clipmap's passes need a little more than none's,
        # far less than that half): the build is refused until the oldest structure goes, then fits.
        gpu.memory.budget = _total(gpu) + clipmap_bytes - dense_bytes // 2
        try:
            r.configure(**clipmap)
        finally:
            gpu.memory.budget = None
        assert cache.evicted == ["dense"] and list(cache.kept) == ["svo"]  # dense was left before svo
        assert r.structure.name == "clipmap" and r.render().hdr.mean() > 0
