"""OpenGL context (headless EGL or a glfw window), capability checks; the Gpu bundle (its pass clock:
vbct.pass_clock)."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
from dataclasses import dataclass, field
from typing import Any

import moderngl

from vbct.errors import CapabilityError
from vbct.gl_limits import SUPPORTED_LIMITS, driver_limits
from vbct.gl_raw import raw_gl
from vbct.gpu_memory import GpuMemory
from vbct.pass_clock import PassClock
from vbct.shaders import ShaderLibrary, glsl_version

# What later passes need is checked once at start-up, so a missing feature fails with its name, not deep
# inside a pass: every entry of vbct.gl_limits.SUPPORTED_LIMITS, the table every shader is checked against
# (tests/test_gl_limits.py), so the requirements are what the shaders bind.

GL_MAX_IMAGE_UNITS = 0x8F38
GL_MAX_SHADER_STORAGE_BUFFER_BINDINGS = 0x90DD
GL_MAX_COMPUTE_WORK_GROUP_INVOCATIONS = 0x90EB
GL_MAX_GEOMETRY_OUTPUT_VERTICES = 0x8DE0


def enable_mesa_gl46() -> None:
    """Mesa llvmpipe implements all of 4.6 but advertises 4.5; the override must be set before the context."""
    os.environ.setdefault("MESA_GL_VERSION_OVERRIDE", "4.6")
    os.environ.setdefault("MESA_GLSL_VERSION_OVERRIDE", "460")


def create_headless_context() -> moderngl.Context:
    enable_mesa_gl46()
    errors = []
    for version in (460, 450):
        try:
            return moderngl.create_standalone_context(backend="egl", require=version)
        except Exception as exc:  # moderngl raises plain Exception when EGL or the version is missing
            errors.append(f"{version // 100}.{version % 100 // 10}: {exc}")
    raise CapabilityError(
        "no headless OpenGL 4.5+ core context via EGL (" + "; ".join(errors) + "). "
        "Install Mesa's EGL/DRI drivers (Debian: libegl1 libegl-mesa0 libgl1-mesa-dri) or a GPU driver.")


_EGL_DRAW, _EGL_READ = 0x3059, 0x305A


def _egl() -> ctypes.CDLL | None:
    try:
        lib = ctypes.CDLL(ctypes.util.find_library("EGL") or "libEGL.so.1")
    except OSError:
        return None
    for fn in ("eglGetCurrentContext", "eglGetCurrentDisplay", "eglGetCurrentSurface"):
        getattr(lib, fn).restype = ctypes.c_void_p
    lib.eglGetCurrentSurface.argtypes = [ctypes.c_int]
    lib.eglMakeCurrent.argtypes = [ctypes.c_void_p] * 4
    return lib


def current_egl_context() -> tuple[int, int, int, int] | None:
    """The EGL context current on this thread (display, draw, read, context), to restore after a context of
    our own was made and destroyed: making a standalone context current silently orphans the previous one."""
    egl = _egl()
    if egl is None or not egl.eglGetCurrentContext():
        return None
    return (egl.eglGetCurrentDisplay(), egl.eglGetCurrentSurface(_EGL_DRAW), egl.eglGetCurrentSurface(_EGL_READ),
            egl.eglGetCurrentContext())


def restore_egl_context(saved: tuple[int, int, int, int] | None) -> None:
    egl = _egl()
    if saved is not None and egl is not None:
        egl.eglMakeCurrent(*saved)


@dataclass
class Capabilities:
    renderer: str
    vendor: str
    version: str
    version_code: int
    glsl_version: int
    max_3d_texture_size: int
    max_array_texture_layers: int
    max_texture_size: int
    max_image_units: int
    max_ssbo_bindings: int
    max_compute_invocations: int
    max_geometry_output_vertices: int
    atomic_float: bool
    is_llvmpipe: bool
    limits: dict[str, int] = field(default_factory=dict)  # the driver's values of SUPPORTED_LIMITS' keys

    @classmethod
    def query(cls, ctx: moderngl.Context) -> Capabilities:
        info = ctx.info
        ext = ctx.extensions

        def get(name: int | str, default: int = 0) -> int:
            try:
                if isinstance(name, str):
                    return int(info.get(name, default))
                return int(_gl_get_integer(name))
            except Exception:
                return default

        renderer = str(info.get("GL_RENDERER", "?"))
        return cls(
            renderer=renderer,
            vendor=str(info.get("GL_VENDOR", "?")),
            version=str(info.get("GL_VERSION", "?")),
            version_code=ctx.version_code,
            glsl_version=glsl_version(ctx),
            max_3d_texture_size=get("GL_MAX_3D_TEXTURE_SIZE"),
            max_array_texture_layers=get("GL_MAX_ARRAY_TEXTURE_LAYERS"),
            max_texture_size=get("GL_MAX_TEXTURE_SIZE"),
            max_image_units=get(GL_MAX_IMAGE_UNITS),
            max_ssbo_bindings=get(GL_MAX_SHADER_STORAGE_BUFFER_BINDINGS),
            max_compute_invocations=get(GL_MAX_COMPUTE_WORK_GROUP_INVOCATIONS),
            max_geometry_output_vertices=get(GL_MAX_GEOMETRY_OUTPUT_VERTICES),
            atomic_float="GL_NV_shader_atomic_float" in ext,
            is_llvmpipe="llvmpipe" in renderer.lower() or "softpipe" in renderer.lower(),
            limits=driver_limits() if ctx.version_code >= 430 else {},
        )

    def missing(self) -> list[str]:
        """Names of the features later passes need that this context lacks."""
        out = []
        if self.version_code < 450:
            out.append(f"OpenGL 4.5 core (have {self.version})")
        for name, need in SUPPORTED_LIMITS.items():
            have = self.limits.get(name)
            if have is not None and have < need:
                out.append(f"GL_{name} >= {need} (have {have})")
        return out

    def require(self) -> None:
        missing = self.missing()
        if missing:
            raise CapabilityError(f"OpenGL context '{self.renderer}' lacks: " + "; ".join(missing))

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _gl_get_integer(pname: int) -> int:
    value = ctypes.c_int(0)
    raw_gl().glGetIntegerv(ctypes.c_uint(pname), ctypes.byref(value))
    return value.value


@dataclass
class Gpu:
    """The context and what every pass shares: capabilities, clock, GL object accounting, shader library."""

    ctx: moderngl.Context
    caps: Capabilities
    clock: PassClock
    memory: GpuMemory
    shaders: ShaderLibrary

    @classmethod
    def create(cls, ctx: moderngl.Context | None = None, clock: str | None = None) -> Gpu:
        ctx = ctx or create_headless_context()
        caps = Capabilities.query(ctx)
        caps.require()
        return cls(ctx, caps, PassClock(ctx, caps, clock), GpuMemory(ctx), ShaderLibrary(ctx))

    def release(self) -> None:
        self.clock.release()
        self.memory.release_all()
        self.shaders.release()


_GL_FORMATS = {1: 0x1903, 2: 0x8227, 3: 0x1907, 4: 0x1908}  # RED, RG, RGB, RGBA
_GL_INTEGER_FORMATS = {1: 0x8D94, 2: 0x8228, 3: 0x8D98, 4: 0x8D99}
_GL_TYPES = {"f1": 0x1401, "f2": 0x140B, "f4": 0x1406, "u4": 0x1405, "i4": 0x1404}
_NUMPY_TYPES = {"f1": "u1", "f2": "f2", "f4": "f4", "u4": "u4", "i4": "i4"}


def read_texture_level(texture: Any, level: int, size: tuple[int, ...], components: int, dtype: str) -> Any:
    """Read one mip level of a texture (moderngl reads only level 0 of 3D textures): glGetTextureImage."""
    import numpy as np

    count = int(np.prod(size)) * components
    out = np.empty(count, dtype=_NUMPY_TYPES[dtype])
    fmt = (_GL_INTEGER_FORMATS if dtype in ("u4", "i4") else _GL_FORMATS)[components]
    gl = raw_gl()
    gl.glPixelStorei(0x0D05, 1)  # GL_PACK_ALIGNMENT
    gl.glGetTextureImage(ctypes.c_uint(texture.glo), ctypes.c_int(level), ctypes.c_uint(fmt),
                         ctypes.c_uint(_GL_TYPES[dtype]), ctypes.c_int(out.nbytes),
                         out.ctypes.data_as(ctypes.c_void_p))
    return out
