"""Probe a structure's GLSL sampling: ``sampleVoxels`` at chosen points and diameters, read back to NumPy.

Any VoxelStructure works (dense, clipmap, svo): the probe compute shader includes the structure's sampler
file as "structure.glsl" exactly as the cone tracer does, and the structure's ``bind`` sets its uniforms.
"""

from __future__ import annotations

import numpy as np

from vbct.gl import Gpu
from vbct.gpu_scene import set_uniforms
from vbct.units import Units


def probe_samples(gpu: Gpu, structure: object, positions: np.ndarray, diameters: np.ndarray,
                  origin: np.ndarray | None = None, direction: tuple[float, float, float] = (0.0, 0.0, 1.0)
                  ) -> np.ndarray:
    """(M, 4) float32: sampleVoxels(position, diameter) = premultiplied (radiance * radiance_scale, opacity);
    divide rgb by ``structure.radiance_scale`` for true radiance. ``positions`` (M, 3) world, ``diameters`` (M,).
    ``origin`` (float64 world): the sampler works relative to it, as the cone tracer does relative to the eye.
    ``direction``: the travel direction of the cone the samples belong to (directional voxels depend on it)."""
    o = np.zeros(3) if origin is None else np.asarray(origin, np.float64)
    pos = (np.asarray(positions, dtype=np.float64).reshape(-1, 3) - o).astype(np.float32)
    dia = np.broadcast_to(np.asarray(diameters, dtype=np.float32), (len(pos),))
    if len(pos) == 0:
        return np.zeros((0, 4), np.float32)
    data = np.concatenate([pos, dia[:, None]], axis=1).astype(np.float32)
    prog = gpu.shaders.compute("probe_samples.comp", dict(structure.glsl_defines()),  # type: ignore[attr-defined]
                               aliases={"structure.glsl": structure.sampler_glsl})  # type: ignore[attr-defined]
    src = gpu.memory.buffer("probe", "probe_in", data.tobytes())
    dst = gpu.memory.buffer("probe", "probe_out", reserve=data.nbytes)
    try:
        structure.bind(prog, Units.for_program("probe"), origin=o)  # type: ignore[attr-defined]
        src.bind_to_storage_buffer(6)
        dst.bind_to_storage_buffer(7)
        d = np.asarray(direction, np.float64)
        set_uniforms(prog, u_probe_count=len(pos), u_probe_direction=tuple(float(x) for x in d / np.linalg.norm(d)))
        prog.run(-(-len(pos) // 64))
        gpu.ctx.memory_barrier()
        return np.frombuffer(dst.read(), dtype=np.float32).reshape(-1, 4).copy()
    finally:  # scratch buffers, not structure memory: freed at once
        gpu.memory.release_group("probe")
