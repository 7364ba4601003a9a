"""The scene on the GPU: geometry uploaded once, materials in one SSBO, textures in three texture arrays.

All static geometry is one vertex buffer (the material index is a vertex attribute) whose index buffer is
ordered in spatial chunks (vbct/scene_chunks.py); each dynamic object is one more draw with its model matrix.
Every pass that draws the scene (shadow maps, G-buffer, voxelization) uses ``draw`` and the shared vertex
layout of shaders/common/scene.vert, and passes ``draw`` its cull volume (its frustum, its light's clip volume,
its clip box): static chunks and dynamic objects outside it are not drawn (the visible chunks in few merged
ranges), which never changes an image. ``draw_counts`` counts what was drawn.

Precision: each vertex buffer holds float32 positions relative to its own origin (the centre of its
bounds, float64 on the CPU). ``draw`` takes the pass's world -> frame matrix (camera-relative, light-relative
or world -> lattice) and composes frame @ model @ T(buffer origin) in float64, so ``u_model`` maps the small
buffer coordinates straight into the pass's small coordinates: no large number ever reaches float32.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

import moderngl
import numpy as np

from vbct.gl import Gpu
from vbct.scene.emitters import check_emitters, voxel_emitters
from vbct.scene.model import MeshPart, Scene, Texture
from vbct.scene_chunks import (
    CullVolume,
    box_corners_many,
    build_chunks,
    chunks_with,
    padded,
    visible_ranges,
)
from vbct.transforms import translation

VERTEX_FORMAT = "3f 3f 2f 1i"
VERTEX_ATTRIBUTES = ("in_position", "in_normal", "in_uv", "in_material")
VERTEX_DTYPE = np.dtype([("p", "f4", 3), ("n", "f4", 3), ("uv", "f4", 2), ("m", "i4")])
MATERIAL_STRUCT_BYTES = 64  # std430 layout of `Material` in shaders/common/material.glsl

# Material flag bits (shaders/common/material.glsl has the same numbers).
FLAG_TWO_SIDED = 1
FLAG_NORMAL_GREEN_DOWN = 2
FLAG_ALPHA_MASK = 4
FLAG_INJECT_EMISSION = 8

TEXTURE_UNIT_ALBEDO = 0
TEXTURE_UNIT_NORMAL = 1
TEXTURE_UNIT_SPECULAR = 2
SSBO_MATERIALS = 0


def set_uniforms(program: moderngl.Program | moderngl.ComputeShader, **values: object) -> None:
    """Set the uniforms a program actually has (the compiler drops unused ones)."""
    for name, value in values.items():
        if name in program:
            member = program[name]
            if isinstance(value, np.ndarray):
                data = np.ascontiguousarray(value, dtype="f4").tobytes()
                # The compiler may shorten an array to the elements a shader really indexes.
                size = member.array_length * member.dimension * 4  # type: ignore[union-attr]
                member.write(data[:size])  # type: ignore[union-attr]
            else:
                member.value = value  # type: ignore[union-attr]


def mat4_bytes(m: np.ndarray) -> bytes:
    """Row-major numpy (column-vector convention) to GLSL's column-major mat4."""
    return np.ascontiguousarray(np.asarray(m, dtype="f4").T).tobytes()


def buffer_origin(parts: list[MeshPart]) -> np.ndarray:
    """The float64 centre of the parts' bounds: the origin their vertex buffer is relative to."""
    if not parts:
        return np.zeros(3)
    lo = np.min([p.bounds()[0] for p in parts if len(p.positions)] or [np.zeros(3)], axis=0)
    hi = np.max([p.bounds()[1] for p in parts if len(p.positions)] or [np.zeros(3)], axis=0)
    return (np.asarray(lo, np.float64) + np.asarray(hi, np.float64)) / 2


def _interleave(parts: list[MeshPart], origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(interleaved vertices, (T, 3) uint32 triangles) of the parts, positions relative to ``origin``."""
    vertex_chunks, index_chunks, base = [], [], 0
    for part in parts:
        n = part.positions.shape[0]
        v = np.zeros(n, dtype=VERTEX_DTYPE)
        shift = np.asarray(part.origin, np.float64) - origin  # float64: small once both origins are subtracted
        v["p"] = part.positions if not shift.any() else np.asarray(part.positions, np.float64) + shift
        v["n"], v["uv"], v["m"] = part.normals, part.uvs, part.material
        vertex_chunks.append(v)
        index_chunks.append(part.indices.astype(np.uint32).reshape(-1) + np.uint32(base))
        base += n
    if not vertex_chunks:
        return np.zeros(0, VERTEX_DTYPE), np.zeros((0, 3), np.uint32)
    return np.concatenate(vertex_chunks), np.concatenate(index_chunks).reshape(-1, 3)


@dataclass
class MeshBuffers:
    vbo: moderngl.Buffer
    ibo: moderngl.Buffer
    index_count: int
    vaos: dict[int, moderngl.VertexArray]
    origin: np.ndarray  # float64 point the buffer's positions are relative to
    corners: np.ndarray  # (8, 3) float64 corners of the padded bounds, buffer coordinates


@dataclass
class DrawCounts:
    """What ``GpuScene.draw`` drew since the last reset (tests and benchmarks read it)."""

    static_triangles: int = 0
    static_chunks: int = 0
    draw_calls: int = 0
    dynamic_objects: int = 0
    dynamic_culled: int = 0

    def reset(self) -> None:
        self.__init__()  # type: ignore[misc]


class TextureArrayPacker:
    """Packs textures of any size into one array of equal layers (resampled), deduplicated by identity."""

    def __init__(self, layer_size: int, channels: int) -> None:
        self.layer_size = layer_size
        self.channels = channels
        self.layers: list[np.ndarray] = []
        self._index: dict[tuple, int] = {}

    def add(self, texture: Texture | None, alpha: Texture | None = None) -> int:
        if texture is None and alpha is None:
            return -1
        key = (id(texture), id(alpha))
        if key in self._index:
            return self._index[key]
        from vbct.scene.images import resize_rgba

        size = self.layer_size
        if texture is not None:
            px = texture.load()
        else:
            px = np.full((size, size, 4), 255, np.uint8)
        px = _to_channels(px, 4)
        if alpha is not None:
            mask = alpha.load()
            mask = mask[..., 0] if mask.ndim == 3 else mask
            mask_rgba = np.repeat(mask[..., None], 4, axis=2)
            px = px.copy()
            px[..., 3] = resize_rgba(mask_rgba, (px.shape[1], px.shape[0]))[..., 0]
        layer = resize_rgba(px, (size, size)) if px.shape[:2] != (size, size) else px
        # Texture rows are top-first; GL's t = 0 is the first row uploaded, and UV v = 0 is the bottom.
        self.layers.append(np.ascontiguousarray(np.flipud(layer[..., : self.channels])))
        self._index[key] = len(self.layers) - 1
        return self._index[key]


def _to_channels(px: np.ndarray, channels: int) -> np.ndarray:
    if px.ndim == 2:
        px = px[..., None]
    c = px.shape[2]
    if c == channels:
        return px
    if c == 1:
        rgb = np.repeat(px, 3, axis=2)
    elif c == 2:
        rgb = np.repeat(px[..., :1], 3, axis=2)
    else:
        rgb = px[..., :3]
    alpha = px[..., 3:4] if c == 4 else (px[..., 1:2] if c == 2 else np.full((*px.shape[:2], 1), 255, np.uint8))
    return np.concatenate([rgb, alpha], axis=2)[..., :channels]


class GpuScene:
    """Owns the scene's GPU resources (memory group 'scene')."""

    def __init__(self, gpu: Gpu, scene: Scene, texture_size: int = 512) -> None:
        self.gpu = gpu
        self.scene = scene
        # A namespace of its own (inside the current one): two scenes on one context never share names, and
        # the vertex arrays made on first draw (inside some pass) stay with the scene.
        self._scope = gpu.memory.child_namespace("scene")
        with gpu.memory.scope(self._scope):
            self._upload(scene, texture_size)

    def _upload(self, scene: Scene, texture_size: int) -> None:
        self._vaos: dict[tuple[int, int], moderngl.VertexArray] = {}
        self.draw_counts = DrawCounts()
        self.culling = True  # False: every draw draws everything (the oracle tests/test_culling.py compares with)
        origin = buffer_origin(scene.parts)
        vertices, triangles = _interleave(scene.parts, origin)
        # Chunk by chunk: each chunk one contiguous range of the index buffer (vbct/scene_chunks.py).
        triangles, _, self.chunks = build_chunks(vertices["p"], triangles, origin)
        # Chunks with a cut-out (alpha-masked) material: depth maps draw the others without a fragment stage.
        self.cutout_chunks = chunks_with(self.chunks, triangles, vertices["m"],
                                         np.array([m.has_alpha_mask for m in scene.materials] or [False]))
        self.static = self._buffers("static", vertices, triangles, origin)
        # Dynamic objects with a cut-out material: depth maps draw the others without a fragment stage too.
        self.cutout_dynamic = [any(scene.materials[p.material].has_alpha_mask for p in obj.parts)
                               for obj in scene.dynamic_objects]
        self.dynamic: list[MeshBuffers] = []
        for i, obj in enumerate(scene.dynamic_objects):
            origin = buffer_origin(obj.parts)
            self.dynamic.append(self._buffers(f"dynamic{i}", *_interleave(obj.parts, origin), origin))
        self._upload_materials(texture_size)

    def _buffers(self, name: str, vertices: np.ndarray, triangles: np.ndarray, origin: np.ndarray) -> MeshBuffers:
        mem = self.gpu.memory
        p = vertices["p"].astype(np.float64)
        lo, hi = (p.min(axis=0), p.max(axis=0)) if len(p) else (np.zeros(3), np.zeros(3))
        lo, hi = padded(lo[None], hi[None], 0.0)
        return MeshBuffers(mem.buffer("scene", f"{name}_vertices", vertices.tobytes()),
                           mem.buffer("scene", f"{name}_indices", np.ascontiguousarray(triangles).tobytes()),
                           int(triangles.size), {}, origin, box_corners_many(lo, hi)[0])

    # --- materials and textures ---------------------------------------------------------------------
    def _upload_materials(self, texture_size: int) -> None:
        scene = self.scene
        largest = 4
        for m in scene.materials:
            for t in (m.base_color_texture, m.alpha_texture, m.normal_texture, m.specular_texture):
                if t is not None:
                    largest = max(largest, *t.load().shape[:2])
        size = min(texture_size, 1 << (largest - 1).bit_length())
        albedo, normal, spec = TextureArrayPacker(size, 4), TextureArrayPacker(size, 4), TextureArrayPacker(size, 1)
        check_emitters(scene)
        injected = voxel_emitters(scene)  # the rule: vbct/scene/emitters.py
        records = []
        for index, m in enumerate(scene.materials):
            flags = (FLAG_TWO_SIDED * m.two_sided) | (FLAG_NORMAL_GREEN_DOWN * m.normal_green_down)
            if m.has_alpha_mask:
                flags |= FLAG_ALPHA_MASK
            if index in injected:
                flags |= FLAG_INJECT_EMISSION
            layers = (albedo.add(m.base_color_texture, m.alpha_texture), normal.add(m.normal_texture),
                      spec.add(m.specular_texture), flags)
            records.append(struct.pack("4f4f4f4i", *m.base_color, m.alpha_cutoff, *m.emission, m.specular,
                                       m.roughness, 0.0, 0.0, 0.0, *layers))
        mem = self.gpu.memory
        self.materials = mem.buffer("scene", "materials", b"".join(records) or bytes(MATERIAL_STRUCT_BYTES))
        self.texture_size = size
        # moderngl cannot make an sRGB texture array: base colour stays sRGB-encoded RGBA8 and the shader
        # decodes after filtering (shaders/common/material.glsl), a small filtering difference only.
        self.albedo_array = self._array("albedo_textures", albedo)
        self.normal_array = self._array("normal_textures", normal)
        self.specular_array = self._array("specular_textures", spec)

    def _array(self, name: str, packer: TextureArrayPacker) -> moderngl.TextureArray:
        layers = packer.layers or [np.full((1, 1, packer.channels), 255, np.uint8)]
        h, w = layers[0].shape[:2]
        tex = self.gpu.memory.texture_array("scene", name, (w, h, len(layers)), packer.channels, mipmaps=True)
        tex.write(np.stack(layers).tobytes())
        tex.build_mipmaps()
        tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        # Anisotropic filtering costs ~3.5x G-buffer time on llvmpipe (measured on Sponza) and is free on GPUs.
        tex.anisotropy = 1.0 if self.gpu.caps.is_llvmpipe else 8.0
        return tex

    def bind_materials(self) -> None:
        self.materials.bind_to_storage_buffer(SSBO_MATERIALS)
        self.albedo_array.use(TEXTURE_UNIT_ALBEDO)
        self.normal_array.use(TEXTURE_UNIT_NORMAL)
        self.specular_array.use(TEXTURE_UNIT_SPECULAR)

    def material_uniforms(self) -> dict[str, int]:
        return {"u_albedo_tex": TEXTURE_UNIT_ALBEDO, "u_normal_tex": TEXTURE_UNIT_NORMAL,
                "u_specular_tex": TEXTURE_UNIT_SPECULAR}

    # --- drawing ------------------------------------------------------------------------------------
    def _vao(self, program: moderngl.Program, buffers: MeshBuffers) -> moderngl.VertexArray:
        key = id(program)
        if key not in buffers.vaos:
            names = [a for a in VERTEX_ATTRIBUTES if a in program]
            # Attributes a program does not read become padding (every attribute is 4-byte components).
            fmt = " ".join(f if a in names else f"{int(f[:-1]) * 4}x"
                           for f, a in zip(VERTEX_FORMAT.split(), VERTEX_ATTRIBUTES, strict=True))
            with self.gpu.memory.scope(self._scope):
                buffers.vaos[key] = self.gpu.memory.vertex_array("scene", program, [(buffers.vbo, fmt, *names)],
                                                                 buffers.ibo)
        return buffers.vaos[key]

    def model_matrices(self, time: float) -> list[np.ndarray]:
        return [obj.animation.matrix(time) for obj in self.scene.dynamic_objects]

    def draw(self, program: moderngl.Program, time: float = 0.0, static: bool = True, dynamic: bool = True,
             mode: int = moderngl.TRIANGLES, only_dynamic: int | None = None,
             world_to_frame: np.ndarray | None = None,
             previous: tuple[np.ndarray, Sequence[np.ndarray]] | None = None,
             cull: CullVolume | None = None, cutout: bool | None = None) -> None:
        """Draw the static geometry and/or the dynamic objects at ``time`` with ``program``. ``u_model`` maps
        buffer coordinates into the pass's frame: ``world_to_frame`` (float64; default identity = world).
        ``previous`` = (world -> the previous frame's clip, each dynamic object's previous transform) also sets
        ``u_prev_model_clip`` per draw (motion vectors); ``u_object_id`` and ``u_first_triangle`` are set per draw
        where the program has them (the G-buffer's visibility ids). ``cull``: the
        world-space volume outside which nothing the pass draws can land (vbct/scene_chunks.py); static chunks
        and dynamic objects wholly outside it are skipped. ``cutout``: only the static chunks that hold a cut-out
        material (True) or only those that do not (False); None: all."""
        frame = np.eye(4) if world_to_frame is None else np.asarray(world_to_frame, np.float64)
        cull = cull if self.culling else None
        if static and only_dynamic is None and self.static.index_count:
            keep = None if cutout is None else self.cutout_chunks == cutout
            self._draw_static(program, frame, previous, mode, cull, keep)
        if dynamic or only_dynamic is not None:
            for i, (buffers, m) in enumerate(zip(self.dynamic, self.model_matrices(time), strict=True)):
                if only_dynamic is not None and i != only_dynamic:
                    continue
                model = m @ translation(buffers.origin)
                if cull is not None and not cull.overlaps((buffers.corners @ model[:3, :3].T + model[:3, 3])[None])[0]:
                    self.draw_counts.dynamic_culled += 1
                    continue
                self._set_model(program, frame @ model)
                self._set_object(program, i + 1, 0)
                if previous is not None:
                    self._set_previous(program, previous[0] @ previous[1][i] @ translation(buffers.origin))
                self._vao(program, buffers).render(mode, vertices=buffers.index_count)
                self.draw_counts.dynamic_objects += 1
                self.draw_counts.draw_calls += 1

    def _draw_static(self, program: moderngl.Program, frame: np.ndarray,
                     previous: tuple[np.ndarray, Sequence[np.ndarray]] | None, mode: int,
                     cull: CullVolume | None, keep: np.ndarray | None = None) -> None:
        """The static chunks that may reach ``cull`` (of those ``keep`` marks), adjacent ones merged into one draw
        each."""
        first, count, chunks = visible_ranges(self.chunks, cull, keep)
        if not chunks:
            return
        self._set_model(program, frame @ translation(self.static.origin))
        if previous is not None:
            self._set_previous(program, previous[0] @ translation(self.static.origin))
        vao = self._vao(program, self.static)
        for f, c in zip(first.tolist(), count.tolist(), strict=True):
            self._set_object(program, 0, f // 3)
            vao.render(mode, vertices=c, first=f)
        counts = self.draw_counts
        counts.static_triangles += int(count.sum()) // 3
        counts.static_chunks += chunks
        counts.draw_calls += len(first)

    @staticmethod
    def _set_previous(program: moderngl.Program, buffer_to_clip: np.ndarray) -> None:
        """Motion vectors: the draw's buffer -> previous frame's clip matrix."""
        program["u_prev_model_clip"].write(mat4_bytes(buffer_to_clip))  # type: ignore[union-attr]

    @staticmethod
    def _set_object(program: moderngl.Program, object_id: int, first_triangle: int) -> None:
        """Which triangles a draw holds, for programs that ask (the G-buffer's visibility ids): its object ID
        (0 static, i + 1 dynamic object i) and its first triangle's index in the object's index list."""
        for name, value in (("u_object_id", object_id), ("u_first_triangle", first_triangle)):
            if name in program:
                program[name].value = value  # type: ignore[union-attr]

    @staticmethod
    def _set_model(program: moderngl.Program, model: np.ndarray) -> None:
        if "u_model" in program:
            program["u_model"].write(mat4_bytes(model))  # type: ignore[union-attr]

    def release(self) -> None:
        for b in [self.static, *self.dynamic]:
            b.vaos.clear()  # the vertex arrays are tracked in the "scene" group
        with self.gpu.memory.scope(self._scope):
            self.gpu.memory.release_namespace()

