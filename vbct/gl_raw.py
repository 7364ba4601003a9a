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
