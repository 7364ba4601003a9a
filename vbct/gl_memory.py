"""The default GPU memory budget (``--memory-budget``): what the driver says is free, else a safe guess.

Order: ``GL_NVX_gpu_memory_info`` (NVIDIA: currently available video memory), ``GL_ATI_meminfo`` (AMD:
free texture memory), then for a software renderer (llvmpipe, softpipe, SwiftShader: "GPU" memory is
system memory) half of ``MemAvailable`` from /proc/meminfo, else 4 GiB. The budget is checked before each
allocation by vbct.gl.GpuMemory (MemoryBudgetError), so an oversized lattice fails with one line instead of
an out-of-memory driver abort half-way through a build.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path
from typing import Any

GIB = 1 << 30
FALLBACK_BUDGET = 4 * GIB
# GL_NVX_gpu_memory_info / GL_ATI_meminfo enums (both report KiB).
GL_GPU_MEMORY_INFO_CURRENT_AVAILABLE_VIDMEM_NVX = 0x9049
GL_TEXTURE_FREE_MEMORY_ATI = 0x87FC
_SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swiftshader", "software rasterizer")


@dataclass(frozen=True)
class MemoryBudget:
    nbytes: int
    source: str  # where the number came from, for `vbct info` and error messages


def mem_available(meminfo: Path = Path("/proc/meminfo")) -> int | None:
    """MemAvailable in bytes, or None where /proc/meminfo is missing or has no such line."""
    try:
        for line in meminfo.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024  # the kernel reports kB (KiB)
    except (OSError, ValueError, IndexError):
        return None
    return None


def _get_kib(pname: int, count: int) -> int | None:
    """glGetIntegerv of ``count`` ints on the current context; the first value in bytes, None on GL error."""
    from vbct.gl_raw import raw_gl

    gl = raw_gl()
    values = (ctypes.c_int * count)()
    gl.glGetError()  # clear an older error so the check below is about this call
    gl.glGetIntegerv(ctypes.c_uint(pname), values)
    if gl.glGetError() != 0 or values[0] <= 0:
        return None
    return int(values[0]) * 1024


def default_budget(renderer: str, extensions: set[str] | frozenset[str]) -> MemoryBudget:
    """The budget for the current context: driver report, else half of MemAvailable (software), else 4 GiB."""
    if "GL_NVX_gpu_memory_info" in extensions:
        free = _get_kib(GL_GPU_MEMORY_INFO_CURRENT_AVAILABLE_VIDMEM_NVX, 1)
        if free:
            return MemoryBudget(free, "GL_NVX_gpu_memory_info (available video memory)")
    if "GL_ATI_meminfo" in extensions:
        free = _get_kib(GL_TEXTURE_FREE_MEMORY_ATI, 4)  # [total free, largest block, aux total, aux largest]
        if free:
            return MemoryBudget(free, "GL_ATI_meminfo (free texture memory)")
    if any(name in renderer.lower() for name in _SOFTWARE_RENDERERS):
        available = mem_available()
        if available:
            return MemoryBudget(available // 2, "half of MemAvailable (software renderer)")
    return MemoryBudget(FALLBACK_BUDGET, "4 GiB (the driver reports no memory size)")


def format_bytes(nbytes: int) -> str:
    for unit, size in (("GiB", GIB), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if nbytes >= size:
            return f"{nbytes / size:.3g} {unit}"
    return f"{nbytes} B"


def budget_for(value: int | None, ctx: Any) -> int | None:
    """A budget setting (``RenderSettings.memory_budget``) in bytes for the context ``ctx``: bytes as given,
    None (unlimited), or for AUTO_BUDGET (-1: ``--memory-budget`` not given) this driver's default."""
    from vbct.argtypes import AUTO_BUDGET

    if value != AUTO_BUDGET:
        return value
    return default_budget(str(ctx.info.get("GL_RENDERER", "")), set(ctx.extensions)).nbytes
