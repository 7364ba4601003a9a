"""The scene's triangles as the G-buffer resolve (shaders/gbuffer.frag) reads them, in three textures (memory
group 'gbuffer'), texel k of each at (k % ROW, k // ROW):

- ``g_vertices`` (RGBA32F): two texels per vertex of every object, (position xyz, normal x), (normal yz, uv),
  positions relative to the vertex buffer's own origin as in the scene's vertex buffers;
- ``g_triangles`` (RGBA32UI): per triangle of every object, its three texels-of-``g_vertices`` vertex indices
  and its material (the last vertex's: GL's provoking vertex for the flat material input);
- ``g_objects`` (RGBA32UI, float bits; one row per object, 0 = the static geometry, i + 1 = dynamic object i):
  buffer -> camera-relative rows (3 texels), the normal matrix (3), buffer -> previous clip (4), and the
  object's first triangle; rewritten every frame.

Why textures, not the scene's buffers bound as storage blocks: llvmpipe loads a storage block word by word for
each pixel of a divergent address (the resolve's 78 words a pixel cost 110 of its 150 CPU ms on Sponza), while
texelFetch gathers four words at once; and the resolve's six outputs and the materials' block leave one of the
8 output resources (gl_limits MAX_COMBINED_SHADER_OUTPUT_RESOURCES) for geometry anyway. The copy is made once,
from the scene's buffers read back when the pass is built.
"""

from __future__ import annotations

from collections.abc import Sequence

import moderngl
import numpy as np

from vbct.errors import VbctError
from vbct.gl import Gpu
from vbct.gpu_memory import GpuMemory
from vbct.gpu_scene import VERTEX_DTYPE, GpuScene, MeshBuffers
from vbct.transforms import translation

ROW = 4096  # texels per row of the geometry textures (gl_limits MAX_TEXTURE_SIZE is 16384)
OBJECT_TEXELS = 11  # shaders/gbuffer.frag: model rows 0-2, normal rows 3-5, previous clip rows 6-9, first triangle 10
TRIANGLE_BITS = 26  # shaders/gbuffer_visibility.frag: id = object << 26 | (triangle + 1)


def visibility_id(object_id: int, triangle: int) -> int:
    """The visibility target's value for ``triangle`` (index in its object's index list) of ``object_id``."""
    return (object_id << TRIANGLE_BITS) | (triangle + 1)


def normal_matrix(linear: np.ndarray) -> np.ndarray:
    """shaders/common/scene.vert's normal transform: inverse transpose rescaled to determinant 1."""
    return np.linalg.inv(linear).T * abs(np.linalg.det(linear)) ** (1.0 / 3.0)


def _rows(texels: np.ndarray, dtype: str) -> tuple[tuple[int, int], bytes]:
    """(size, data) of an (N, 4) texel array laid out ROW texels a row, the last row padded."""
    n = max(len(texels), 1)
    height = -(-n // ROW)
    out = np.zeros((height * ROW, 4), dtype)
    out[:len(texels)] = texels
    return (ROW, height), out.tobytes()


def _check(meshes: Sequence[MeshBuffers]) -> None:
    if len(meshes) > 1 << (32 - TRIANGLE_BITS):
        raise VbctError(f"the visibility buffer holds at most {(1 << (32 - TRIANGLE_BITS)) - 1} dynamic objects, "
                        f"the scene has {len(meshes) - 1}")
    if max(m.index_count // 3 for m in meshes) >= (1 << TRIANGLE_BITS) - 1:
        raise VbctError(f"the visibility buffer holds at most {(1 << TRIANGLE_BITS) - 2} triangles per object")


class GeometryTextures:
    """The resolve's copy of the scene's triangles and the per-frame object table."""

    def __init__(self, gpu: Gpu, scene: GpuScene) -> None:
        meshes = [scene.static, *scene.dynamic]
        _check(meshes)
        self.meshes = meshes
        vertices, triangles, self.first_triangle, base = [], [], [], 0
        for m in meshes:
            v = np.frombuffer(m.vbo.read(), np.uint8)[:m.vbo.size // VERTEX_DTYPE.itemsize * VERTEX_DTYPE.itemsize]
            v = v.view(VERTEX_DTYPE)  # (an empty mesh's buffers hold a few bytes of padding)
            t = np.frombuffer(m.ibo.read(), np.uint32)[:m.index_count].reshape(-1, 3)
            self.first_triangle.append(sum(len(x) for x in triangles))
            vertices.append(np.concatenate([v["p"], v["n"], v["uv"]], axis=1).reshape(-1, 4))  # 2 texels each
            triangles.append(np.concatenate([t + np.uint32(base), v["m"][t[:, 2]].astype(np.uint32)[:, None]], axis=1))
            base += len(v)
        mem = gpu.memory
        self.vertices = self._texture(mem, "g_vertices", np.concatenate(vertices), "f4")
        self.triangles = self._texture(mem, "g_triangles", np.concatenate(triangles), "u4")
        self.objects = mem.texture("gbuffer", "g_objects", (OBJECT_TEXELS, len(meshes)), 4, "u4")
        self.objects.filter = (moderngl.NEAREST, moderngl.NEAREST)

    @staticmethod
    def _texture(mem: GpuMemory, name: str, texels: np.ndarray, dtype: str) -> moderngl.Texture:
        size, data = _rows(texels, {"f4": np.float32, "u4": np.uint32}[dtype])
        tex = mem.texture("gbuffer", name, size, 4, dtype, data=data)
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return tex

    def update(self, world_to_frame: np.ndarray, models: Sequence[np.ndarray], previous_clip: np.ndarray,
               previous_models: Sequence[np.ndarray]) -> None:
        """Rewrite the object table: each object's buffer -> frame (``world_to_frame`` @ model @ T(buffer origin),
        float64, as vbct/gpu_scene.py draws it) and buffer -> previous clip (``previous_clip`` @ previous model @ T)."""
        rows = np.zeros((len(self.meshes), OBJECT_TEXELS * 4), np.float32)
        for i, mesh in enumerate(self.meshes):
            now = world_to_frame @ self._model(mesh, models, i)
            rows[i, 0:12] = now[:3].reshape(-1)
            rows[i, 12:24] = np.pad(normal_matrix(now[:3, :3]), ((0, 0), (0, 1))).reshape(-1)
            rows[i, 24:40] = (previous_clip @ self._model(mesh, previous_models, i)).reshape(-1)
        words = rows.view(np.uint32)
        words[:, 40] = self.first_triangle
        self.objects.write(words.tobytes())

    @staticmethod
    def _model(mesh: MeshBuffers, models: Sequence[np.ndarray], i: int) -> np.ndarray:
        model = np.eye(4) if i == 0 else np.asarray(models[i - 1], np.float64)
        return model @ translation(mesh.origin)

    def bind(self, program: moderngl.Program, units: Sequence[int]) -> None:
        """Bind the three textures to ``units`` and point the resolve's samplers at them."""
        for tex, name, unit in zip((self.vertices, self.triangles, self.objects),
                                   ("g_vertices", "g_triangles", "g_objects"), units, strict=True):
            tex.use(unit)
            program[name].value = unit  # type: ignore[union-attr]


__all__ = ["OBJECT_TEXELS", "ROW", "TRIANGLE_BITS", "GeometryTextures", "normal_matrix", "visibility_id"]
