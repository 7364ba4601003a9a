"""libOpenGL entry points moderngl does not expose (64-bit timer queries, integer queries, sampler unbinds).
Its own module so that gl, gl_limits, gl_memory and units can all use it without importing each other."""

from __future__ import annotations

import ctypes
import ctypes.util

_libgl: ctypes.CDLL | None = None


def raw_gl() -> ctypes.CDLL:
    """libOpenGL (glvnd) for the few calls moderngl lacks; they act on the current context."""
    global _libgl
    if _libgl is None:
        name = ctypes.util.find_library("OpenGL") or "libOpenGL.so.0"
        _libgl = ctypes.CDLL(name)
    return _libgl


GL_TEXTURE_2D, GL_TEXTURE_3D = 0x0DE1, 0x806F


def copy_image(src: object, dst: object, target: int, at: tuple[int, int, int], to: tuple[int, int, int],
               size: tuple[int, int, int]) -> None:
    """glCopyImageSubData (GL 4.3) of level 0: the texels ``size`` at ``at`` of moderngl texture ``src`` into
    ``dst`` (same format) at ``to``, on the GPU; nothing when the region is empty."""
    if min(size) <= 0:
        return
    name = ctypes.c_uint(target)
    raw_gl().glCopyImageSubData(ctypes.c_uint(src.glo), name, 0, *at,  # type: ignore[attr-defined]
                                ctypes.c_uint(dst.glo), name, 0, *to, *size)  # type: ignore[attr-defined]


GL_RED_INTEGER, GL_UNSIGNED_INT = 0x8D94, 0x1405
_ZERO = (ctypes.c_uint * 4)(0, 0, 0, 0)


def clear_uint_image(texture: object, at: tuple[int, int, int], size: tuple[int, int, int]) -> None:
    """glClearTexSubImage (GL 4.4) of level 0 of an r32ui moderngl texture to zero over the texels ``size`` at
    ``at``; nothing when the region is empty. llvmpipe clears by memset (0.9 ms for 128^3 texels) where a
    compute pass of imageStores takes ~17 ns a texel (78 ms for a clipmap level's 17 channels of 64^3)."""
    if min(size) <= 0:
        return
    raw_gl().glClearTexSubImage(ctypes.c_uint(texture.glo), 0, *at, *size,  # type: ignore[attr-defined]
                                ctypes.c_uint(GL_RED_INTEGER), ctypes.c_uint(GL_UNSIGNED_INT), _ZERO)
