"""Lifetime: 20 renderers of each structure built, rendered and released on one shared Gpu leave 0 accounted
bytes and no GL object alive. GpuMemory records every object it makes; after each release the GL itself is asked
(glIsBuffer, glIsTexture, ...) whether the names that renderer held still exist, before anything reuses them."""

from __future__ import annotations

import ctypes

import moderngl
import pytest

from vbct.gl import Gpu
from vbct.gl_raw import raw_gl
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import closed_box

CONFIGS = {"none": {}, "dense": {"voxels": 16}, "clipmap": {"voxels": 16, "levels": 2}, "svo": {"voxels": 16}}
_IS = {moderngl.Buffer: "glIsBuffer", moderngl.Texture: "glIsTexture", moderngl.Texture3D: "glIsTexture",
       moderngl.TextureArray: "glIsTexture", moderngl.Framebuffer: "glIsFramebuffer",
       moderngl.VertexArray: "glIsVertexArray", moderngl.Sampler: "glIsSampler"}


def _alive(obj: object) -> bool:
    fn = _IS.get(type(obj))
    glo = getattr(obj, "glo", getattr(obj, "_glo", 0))
    if fn is None or not glo or glo < 0:
        return False
    return bool(getattr(raw_gl(), fn)(ctypes.c_uint(glo)))


@pytest.mark.parametrize("structure", list(CONFIGS))
def test_twenty_renderers_release_everything(structure: str) -> None:
    gpu = Gpu.create()
    try:
        scene = closed_box()
        for i in range(20):
            settings = RenderSettings.create(structure, width=16, height=16, shadow_size=64, **CONFIGS[structure])
            r = Renderer(scene, settings, gpu=gpu)
            r.render(time=0.1 * i)
            held = [e.obj for k, e in gpu.memory.entries.items() if k[0].startswith(r.namespace)]
            assert held and all(_alive(o) for o in held if type(o) in _IS)
            assert sum(r.gpu.memory.by_group().values()) == 0  # queried outside its namespace: nothing of ours
            r.release()
            assert gpu.memory.live_objects(r.namespace) == []
            assert not [o for o in held if _alive(o)], f"renderer {i}: GL objects outlive release"
        assert gpu.memory.entries == {}
        assert sum(gpu.memory.by_group().values()) == 0
    finally:
        gpu.release()
        gpu.ctx.release()


@pytest.mark.parametrize("structure", ["dense", "clipmap", "svo"])
def test_a_constructor_refused_part_way_leaves_nothing(structure: str) -> None:
    """A budget that holds the constructor's first sized allocation but not its second: the build raises
    MemoryBudgetError, and what it had already made is freed (accounting and GL), as nobody holds the half-built
    structure to release it."""
    from vbct.errors import MemoryBudgetError
    from vbct.gpu_scene import GpuScene
    from vbct.structures import structure_class

    gpu = Gpu.create()
    try:
        gscene = GpuScene(gpu, closed_box(), texture_size=64)
        settings = RenderSettings.create(structure, width=16, height=16, **CONFIGS[structure])
        before = dict(gpu.memory.entries)
        built = structure_class(structure)(gpu, gscene, settings)
        sized = [e.bytes for k, e in gpu.memory.entries.items() if k not in before and e.bytes > 0]
        assert len(sized) >= 2
        built.release()
        base = sum(e.bytes for e in gpu.memory.entries.values())
        gpu.memory.budget = base + sized[0] + sized[1] // 2  # the first sized allocation fits, the second does not
        first: list[object] = []
        with pytest.raises(MemoryBudgetError):
            original = gpu.memory._add

            def spy(group: str, name: str, nbytes: int, obj: object) -> object:
                first.append(obj)
                return original(group, name, nbytes, obj)

            gpu.memory._add = spy  # type: ignore[method-assign]
            try:
                structure_class(structure)(gpu, gscene, settings)
            finally:
                gpu.memory._add = original  # type: ignore[method-assign]
        assert first, "nothing was allocated before the refusal: the test would prove nothing"
        assert dict(gpu.memory.entries) == before
        assert not [o for o in first if type(o) in _IS and _alive(o)]
    finally:
        gpu.memory.budget = None
        gpu.release()
        gpu.ctx.release()
