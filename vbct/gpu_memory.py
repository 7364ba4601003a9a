"""GPU object accounting: every texture, buffer, framebuffer, vertex array and sampler vbct makes, with exact bytes."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import moderngl

from vbct.errors import MemoryBudgetError
from vbct.gl_memory import format_bytes

_BYTES_PER_COMPONENT = {"f1": 1, "u1": 1, "i1": 1, "f2": 2, "u2": 2, "i2": 2, "f4": 4, "u4": 4, "i4": 4}
MIB = 1024 * 1024


@dataclass
class _Entry:
    bytes: int
    obj: Any


@dataclass
class GpuMemory:
    """Every GL object made for vbct goes through here: textures and buffers with their exact byte size (so
    reported memory is that of the real resources), and framebuffers, vertex arrays and samplers (0 bytes) so
    that nothing is left alive. moderngl keeps no list of live objects (``Context.objects`` is only its
    release queue), hence this one.

    Keys are (namespace, group, name). A Renderer allocates in a namespace of its own (``scope``), so several
    renderers, scenes and structures can share one context; queries and releases see the current namespace
    only. Allocating a key that is live is an error unless ``replace=True`` says the old object goes.
    ``budget`` (bytes, None = unlimited) is checked before any GL object is made."""

    ctx: moderngl.Context
    entries: dict[tuple[str, str, str], _Entry] = field(default_factory=dict)
    namespace: str = ""
    budget: int | None = None
    _anonymous: Any = field(default_factory=lambda: itertools.count())

    @contextmanager
    def scope(self, namespace: str) -> Iterator[None]:
        previous, self.namespace = self.namespace, namespace
        try:
            yield
        finally:
            self.namespace = previous

    @contextmanager
    def subscope(self, name: str) -> Iterator[None]:
        """A namespace inside the current one: released on its own, counted with its parent."""
        with self.scope(f"{self.namespace}/{name}" if self.namespace else name):
            yield

    def child_namespace(self, prefix: str) -> str:
        """A fresh namespace inside the current one, for an owner that releases its objects on its own."""
        name = f"{prefix}{next(self._anonymous)}"
        return f"{self.namespace}/{name}" if self.namespace else name

    def _inside(self, namespace: str) -> bool:
        ns = self.namespace
        return namespace == ns or (bool(ns) and namespace.startswith(ns + "/"))

    def _own(self) -> list[tuple[tuple[str, str, str], _Entry]]:
        return [(k, e) for k, e in list(self.entries.items()) if self._inside(k[0])]

    def _reserve(self, group: str, name: str, nbytes: int, replace: bool) -> None:
        """Refuse a live key (unless replaced) and an allocation over the budget, before the GL object exists."""
        key = (self.namespace, group, name)
        old = self.entries.get(key)
        if old is not None and not replace:
            raise RuntimeError(f"GPU resource {group}/{name} is already allocated; release it first")
        if self.budget is not None:
            total = self.total_bytes() - (old.bytes if old else 0)
            if total + nbytes > self.budget:
                raise MemoryBudgetError(
                    f"{group}/{name} needs {format_bytes(nbytes)}, and {format_bytes(total)} are in use of the "
                    f"{format_bytes(self.budget)} GPU memory budget; use smaller sizes or a larger --memory-budget")
        if old is not None:
            self.entries.pop(key).obj.release()

    def _add(self, group: str, name: str, nbytes: int, obj: Any) -> Any:
        self.entries[(self.namespace, group, name)] = _Entry(int(nbytes), obj)
        return obj

    def track(self, group: str, obj: Any, name: str | None = None) -> Any:
        """Record a GL object without memory of its own (framebuffer, vertex array, sampler, query)."""
        name = name or f"{type(obj).__name__.lower()}#{next(self._anonymous)}"
        self._reserve(group, name, 0, replace=False)
        return self._add(group, name, 0, obj)

    def release(self, name: str, group: str | None = None) -> None:
        """Free ``name`` (in ``group``, or in whichever group holds it) in the current namespace."""
        keys = [k for k, _ in self._own() if k[2] == name and (group is None or k[1] == group)]
        if len(keys) > 1:
            raise RuntimeError(f"GPU resource name '{name}' is in groups {[k[1] for k in keys]}: name the group")
        for key in keys:
            self.entries.pop(key).obj.release()

    def release_group(self, group: str) -> None:
        for key, _ in self._own():
            if key[1] == group:
                self.entries.pop(key).obj.release()

    def release_namespace(self) -> None:
        """Free everything of the current namespace (a Renderer's release)."""
        for key, _ in self._own():
            self.entries.pop(key).obj.release()

    def buffer(self, group: str, name: str, data: bytes | None = None, reserve: int = 0,
               replace: bool = False) -> moderngl.Buffer:
        nbytes = len(data) if data is not None else max(int(reserve), 4)
        self._reserve(group, name, nbytes, replace)
        buf = self.ctx.buffer(data) if data is not None else self.ctx.buffer(reserve=nbytes)
        return self._add(group, name, buf.size, buf)

    def texture(self, group: str, name: str, size: tuple[int, int], components: int, dtype: str = "f1",
                data: bytes | None = None, samples: int = 0, mipmaps: bool = False,
                replace: bool = False) -> moderngl.Texture:
        nbytes = size[0] * size[1] * components * _BYTES_PER_COMPONENT[dtype] * max(samples, 1)
        nbytes = int(nbytes * (4 / 3 if mipmaps else 1))
        self._reserve(group, name, nbytes, replace)
        return self._add(group, name, nbytes, self.ctx.texture(size, components, data, samples=samples, dtype=dtype))

    def depth_texture(self, group: str, name: str, size: tuple[int, int], replace: bool = False) -> moderngl.Texture:
        nbytes = size[0] * size[1] * 4
        self._reserve(group, name, nbytes, replace)
        return self._add(group, name, nbytes, self.ctx.depth_texture(size))

    def texture_array(self, group: str, name: str, size: tuple[int, int, int], components: int,
                      dtype: str = "f1", mipmaps: bool = False, replace: bool = False) -> moderngl.TextureArray:
        nbytes = size[0] * size[1] * size[2] * components * _BYTES_PER_COMPONENT[dtype]
        nbytes = int(nbytes * (4 / 3 if mipmaps else 1))
        self._reserve(group, name, nbytes, replace)
        return self._add(group, name, nbytes, self.ctx.texture_array(size, components, dtype=dtype))

    def texture_cube(self, group: str, name: str, size: tuple[int, int], components: int,
                     dtype: str = "f4", replace: bool = False) -> moderngl.TextureCube:
        nbytes = size[0] * size[1] * 6 * components * _BYTES_PER_COMPONENT[dtype]
        self._reserve(group, name, nbytes, replace)
        return self._add(group, name, nbytes, self.ctx.texture_cube(size, components, dtype=dtype))

    def texture3d(self, group: str, name: str, size: tuple[int, int, int], components: int, dtype: str = "f1",
                  mipmap_levels: int = 1, replace: bool = False) -> moderngl.Texture3D:
        texel = components * _BYTES_PER_COMPONENT[dtype]
        nbytes = 0
        for level in range(mipmap_levels):  # exact bytes of the mip chain that will be allocated
            nbytes += texel * max(1, size[0] >> level) * max(1, size[1] >> level) * max(1, size[2] >> level)
        self._reserve(group, name, nbytes, replace)
        tex = self.ctx.texture3d(size, components, dtype=dtype)
        if mipmap_levels > 1:
            tex.build_mipmaps(0, mipmap_levels - 1)  # allocate the chain now so the accounting is true
        return self._add(group, name, nbytes, tex)

    def renderbuffer(self, group: str, name: str, size: tuple[int, int], components: int, samples: int = 0,
                     dtype: str = "f1", replace: bool = False) -> moderngl.Renderbuffer:
        nbytes = size[0] * size[1] * components * _BYTES_PER_COMPONENT[dtype] * max(samples, 1)
        self._reserve(group, name, nbytes, replace)
        return self._add(group, name, nbytes, self.ctx.renderbuffer(size, components, samples=samples, dtype=dtype))

    def framebuffer(self, group: str, color: list[Any] | None = None, depth: Any = None) -> moderngl.Framebuffer:
        return self.track(group, self.ctx.framebuffer(color or [], depth))

    def sampler(self, group: str, **kwargs: Any) -> moderngl.Sampler:
        return self.track(group, self.ctx.sampler(**kwargs))

    def vertex_array(self, group: str, program: Any, content: Any, index_buffer: Any = None) -> moderngl.VertexArray:
        return self.track(group, self.ctx.vertex_array(program, content, index_buffer))

    def by_group(self) -> dict[str, int]:
        """Bytes per group of the current namespace (groups of byte-less objects only are left out)."""
        out: dict[str, int] = {}
        for (_, group, _), e in self._own():
            if e.bytes:
                out[group] = out.get(group, 0) + e.bytes
        return dict(sorted(out.items()))

    def total_bytes(self) -> int:
        """Bytes allocated in every namespace: what the budget is checked against."""
        return sum(e.bytes for e in self.entries.values())

    def by_name(self, group: str | None = None) -> dict[str, int]:
        return {name: e.bytes for (_, g, name), e in self._own() if e.bytes and (group is None or g == group)}

    def live_objects(self, namespace: str | None = None) -> list[tuple[str, str, str]]:
        """Keys of the live objects of a namespace and those inside it (all when None)."""
        return [k for k in self.entries if namespace is None or k[0] == namespace or k[0].startswith(namespace + "/")]

    def release_all(self) -> None:
        """Free every namespace: the Gpu's own release, never a way to hide a leak."""
        for key in list(self.entries):
            self.entries.pop(key).obj.release()
