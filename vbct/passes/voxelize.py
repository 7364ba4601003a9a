"""The one voxelization pass shared by every structure, and the resolve/injection passes after it.

``Voxelizer.run`` rasterizes the scene (or one dynamic object) onto any ``Lattice`` (a dense grid, a clipmap
level, an SVO's finest level), clipped to a sub-box before rasterization, into one of three outputs:
``accumulate`` (exact integer sums in ``VoxelAccumulators``), ``count`` (fragment count only) or ``append``
(packed fragments into a list). Coverage: ``binary`` (MSAA 4x generates fragments, each counts once),
``msaa`` (weighted by covered samples) or ``conservative`` (triangle expansion in the geometry stage).

Fragment-list entry (uvec4, 16 bytes): x = position x<<20 | y<<10 | z (10 bits per axis: lattices up to
1024^3); y = albedo r | g<<8 | b<<16 | (weight | two_sided<<3)<<24; z = normal (n*0.5+0.5)*255 in r|g<<8|b<<16;
w = emission relative to the emission scale, 8 bits per channel.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import moderngl
import numpy as np

from vbct.errors import VbctError
from vbct.gl import Gpu
from vbct.gpu_scene import GpuScene, set_uniforms
from vbct.scene.emitters import voxel_emitters
from vbct.scene.model import light_defines
from vbct.scene_chunks import BoxVolume
from vbct.structures.lattice import (  # noqa: F401  (re-exported: the voxel passes' storage)
    ACC_CHANNELS_BASE,
    ACC_CHANNELS_DIRECTIONAL,
    ACC_CHANNELS_DIRECTIONAL_EMISSION,
    ACC_CHANNELS_EMISSION,
    COUNTER_WORDS,
    MAX_FRAGMENTS_PER_VOXEL_MSAA,
    MAX_WEIGHT_PER_VOXEL,
    AccumulatorOverflowError,
    AccumulatorRecord,
    Counters,
    VoxelAccumulators,
    check_accumulator_overflow,
)
from vbct.transforms import world_to_lattice

COVERAGES = ("binary", "msaa", "conservative")
OUTPUTS = ("accumulate", "count", "append")
EXACT_CLIP_MARGIN = 3.0  # voxels between an exact_clip box and its hardware clip (shaders/voxelize.geom)
MAX_APPEND_LATTICE = 1024  # 10 bits per axis in the packed fragment position
# Image units of voxel_resolve.comp / voxel_inject.comp (the accumulators take 0 and 1): all below GL's 8.
IMAGE_UNIT_ALBEDO, IMAGE_UNIT_NORMAL, IMAGE_UNIT_EMISSION, IMAGE_UNIT_RADIANCE = 2, 3, 4, 5
# Chunks and objects are culled against the clip box grown by this many voxels: the geometry stage keeps every
# triangle within 2 voxels of the box (shaders/voxelize.geom), so anything 3 voxels out draws nothing.
CULL_MARGIN_VOXELS = 3.0
BIN_PIXELS = 64  # llvmpipe's screen tile (bin), rasterized by one thread: voxelizer tiles start on bin edges


@dataclass(frozen=True)
class InjectFrame:
    """Where injection computes a moving lattice's voxel positions: lattice voxel v is voxel v + ``shift`` of a
    fixed reference lattice whose voxel 0's min corner is ``origin`` (float64 world; lights are bound relative
    to it). A clipmap level's voxel then gets the same float arithmetic, hence the same light, wherever its
    window is: an incremental update equals a rebuild (shaders/common/voxel_lattice.glsl voxel_centre)."""

    origin: np.ndarray
    shift: tuple[int, int, int]

    def uniforms(self) -> dict[str, object]:
        return {"u_voxel_shift": tuple(int(x) for x in self.shift)}


@dataclass
class Lattice:
    """A voxel lattice. ``origin`` is float64 world; the GPU only ever gets it relative to a nearby point
    (``uniforms(relative_to=...)``), and the voxelizer draws straight into lattice coordinates."""

    origin: np.ndarray  # world position of voxel (0,0,0)'s min corner (float64)
    voxel_size: float
    dims: tuple[int, int, int]
    storage_dims: tuple[int, int, int] | None = None  # toroidal window (clipmap); default = dims
    wrap_origin: tuple[int, int, int] = (0, 0, 0)
    storage_offset: tuple[int, int, int] = (0, 0, 0)

    def uniforms(self, relative_to: np.ndarray | None = None) -> dict[str, object]:
        """The shaders' lattice uniforms; ``u_lattice_origin`` is origin - relative_to (float64, then cast)."""
        origin = np.asarray(self.origin, np.float64) - (0.0 if relative_to is None else np.asarray(relative_to))
        return {"u_lattice_origin": tuple(float(x) for x in origin), "u_voxel_size": float(self.voxel_size),
                "u_lattice_dims": tuple(int(d) for d in self.dims),
                "u_storage_dims": tuple(int(d) for d in (self.storage_dims or self.dims)),
                "u_wrap_origin": tuple(int(x) for x in self.wrap_origin),
                "u_storage_offset": tuple(int(x) for x in self.storage_offset), "u_voxel_shift": (0, 0, 0)}

    def storage_boxes(self, box_min: tuple[int, int, int], box_max: tuple[int, int, int]
                      ) -> list[tuple[tuple[int, int, int], tuple[int, int, int]]]:
        """A box of lattice voxels as storage-texel boxes: toroidal addressing splits it into up to 8."""
        dims = self.storage_dims or self.dims
        pieces: list[list[tuple[int, int]]] = []
        for a in range(3):
            lo, hi = int(box_min[a]), int(box_max[a])
            if hi <= lo:
                return []
            n = int(dims[a])
            if hi - lo >= n:
                ranges = [(0, n)]
            else:
                s0 = (lo + int(self.wrap_origin[a])) % n
                s1 = s0 + (hi - lo)
                ranges = [(s0, s1)] if s1 <= n else [(s0, n), (0, s1 - n)]
            pieces.append([(r0 + int(self.storage_offset[a]), r1 + int(self.storage_offset[a])) for r0, r1 in ranges])
        return [((x[0], y[0], z[0]), (x[1], y[1], z[1])) for x in pieces[0] for y in pieces[1] for z in pieces[2]]

    @classmethod
    def on_grid(cls, anchor: np.ndarray, voxel_size: float, index: np.ndarray, dims: tuple[int, int, int],
                storage_dims: tuple[int, int, int] | None = None) -> Lattice:
        """The lattice whose voxel 0 is voxel ``index`` (int64) of the global grid anchored at ``anchor`` (float64):
        origin = anchor + index * voxel in float64. Toroidal storage wraps by index mod storage dims."""
        idx = np.asarray(index, dtype=np.int64)
        wrap = tuple(int(i) % int(d) for i, d in zip(idx, storage_dims, strict=True)) if storage_dims else (0, 0, 0)
        return cls(origin=np.asarray(anchor, np.float64) + idx.astype(np.float64) * float(voxel_size),
                   voxel_size=float(voxel_size), dims=dims, storage_dims=storage_dims,
                   wrap_origin=wrap)  # type: ignore[arg-type]

    @classmethod
    def cube_around(cls, lo: np.ndarray, hi: np.ndarray, n: int, margin_voxels: float = 2.5) -> Lattice:
        """A cubic N^3 lattice over the bounds (cubic voxels), with a small margin so surfaces on the bounds
        are inside. The default margin of 2.5 voxels puts the largest axis's bounds mid-voxel: a wall on the
        bounds never lies on a voxel face, where the last bit of rounding (the scene's position or scale)
        would decide between two voxel layers (with 2.0, the atrium's end walls flipped a whole layer)."""
        extent = float(np.max(hi - lo))
        voxel = extent / (n - 2 * margin_voxels) if n > 2 * margin_voxels else extent / n
        centre = (np.asarray(lo) + np.asarray(hi)) / 2
        return cls(origin=centre - voxel * n / 2, voxel_size=voxel, dims=(n, n, n))


def snap_index(point: np.ndarray, anchor: np.ndarray, voxel_size: float, multiple: int = 1) -> np.ndarray:
    """int64 index of the global grid voxel (grid anchored at ``anchor``, float64) holding ``point``, rounded
    down to a multiple of ``multiple`` voxels. int64: a 10^-4 voxel 10^6 units away is voxel 10^10, past int32."""
    q = np.floor((np.asarray(point, np.float64) - np.asarray(anchor, np.float64)) / (multiple * float(voxel_size)))
    if not np.all(np.abs(q) < 2.0 ** 62 / max(multiple, 1)):
        raise VbctError(f"point {point} is too far from the voxel grid's anchor for 64-bit voxel indices")
    return q.astype(np.int64) * np.int64(multiple)


class Voxelizer:
    """Rasterizes triangles onto a lattice. One GLSL path; the output and coverage are defines."""

    def __init__(self, gpu: Gpu, scene: GpuScene, coverage: str = "msaa", directional: bool = False,
                 face_mean: bool = False, face_projected: bool = False) -> None:
        if coverage not in COVERAGES:
            raise VbctError(f"unknown coverage '{coverage}' (choose from {', '.join(COVERAGES)})")
        self.gpu = gpu
        self.scene = scene
        self.coverage = coverage
        self.emission = scene_has_injected_emission(scene)
        self.emission_scale = emission_scale(scene)
        self.directional = directional  # accumulate per-face sums (directional voxels)
        self.face_mean = face_mean  # the dense grid's face model (shaders/common/voxel_faces.glsl FACE_MEAN)
        self.face_projected = face_projected  # FACE_PROJECTED (voxelize.frag FACE_IN_FRONT)
        self._fbos: dict[tuple[int, int], moderngl.Framebuffer] = {}

    def program(self, output: str, record: bool = False) -> moderngl.Program:
        """``record``: accumulate into a dense mover's record buffer (ACC_BUFFER), not the images."""
        if output not in OUTPUTS:
            raise ValueError(output)
        defines: dict[str, object] = {f"VOXELIZE_{output.upper()}": 1, f"COVERAGE_{self.coverage.upper()}": 1,
                                      "ACC_CHANNELS": ACC_CHANNELS_EMISSION if self.emission else ACC_CHANNELS_BASE}
        if self.directional and output == "accumulate":
            defines.update(ACC_DIRECTIONAL=1, ACC_CHANNELS=ACC_CHANNELS_DIRECTIONAL_EMISSION if self.emission
                           else ACC_CHANNELS_DIRECTIONAL, **({"FACE_MEAN": 1} if self.face_mean else {}),
                           **({"FACE_PROJECTED": 1} if self.face_projected else {}))
        elif self.directional:  # the SVO's fragment lists: face records (voxelize.frag FACE_RECORDS)
            defines["FACE_RECORDS"] = 1
        if record and output == "accumulate":
            defines["ACC_BUFFER"] = 1
        return self.gpu.shaders.program("common/scene.vert", "voxelize.frag", "voxelize.geom", defines=defines)

    def _framebuffer(self, raster: int, tile: tuple[int, int]) -> moderngl.Framebuffer:
        """The empty framebuffer of a raster x raster voxelization in tile k of ``tile`` (k, count) side by side,
        bound. One pixel is still one voxel (shaders/voxelize.frag u_raster_offset). llvmpipe rasterizes each
        64^2 screen tile on one thread, and a small object covers a few pixels of one: draws in different
        tiles, with no ``run(barrier=...)`` (a finish on llvmpipe) between them, are shaded on different
        threads. Tile 0 is the usual raster, bit for bit; another gives the same fragments, whose interpolated
        attributes may differ in the last float bit (larger window coordinates): a caller keeps an object in
        one tile."""
        key = (raster, tile[1])
        stride = tile_stride(raster)
        if key not in self._fbos:
            samples = 0 if self.coverage == "conservative" else 4
            size = (stride * (tile[1] - 1) + raster, raster)
            self._fbos[key] = self.gpu.memory.track("voxelizer", self.gpu.ctx.empty_framebuffer(size, samples=samples))
        fbo = self._fbos[key]
        fbo.viewport = (tile[0] * stride, 0, raster, raster)
        fbo.use()
        return fbo

    def run(self, lattice: Lattice, output: str, counters: Counters, *, time: float = 0.0,
            accumulators: VoxelAccumulators | AccumulatorRecord | None = None,
            fragment_list: moderngl.Buffer | None = None, capacity: int = 0,
            clip_min: tuple[float, float, float] | None = None,
            clip_max: tuple[float, float, float] | None = None, static: bool = True, dynamic: bool = True,
            only_dynamic: int | None = None, subtract: bool = False, exact_clip: bool = False,
            tile: tuple[int, int] = (0, 1), barrier: bool = True) -> None:
        """Voxelize into ``output``. ``clip_min/max`` is a sub-box in lattice voxels (default: the lattice).

        ``exact_clip``: hardware clipping only EXACT_CLIP_MARGIN voxels outside the box, where it changes no
        fragment of the box; triangles wholly outside the box (2-voxel margin) are culled in the geometry
        stage and the fragment stage keeps only voxels inside the box, so every voxel in the box receives
        exactly the fragments a whole-lattice voxelization gives it (shaders/voxelize.geom). (Clipping a
        triangle at a box face that crosses its dominant axis moves the MSAA centroid and splits the coverage
        weight between the voxels on both sides; the clipmap re-voxelizes slabs beside old data and needs the
        exact form.) ``tile`` (k, count) and ``barrier``: see ``_framebuffer``."""
        if output == "append" and max(lattice.dims) > MAX_APPEND_LATTICE:
            raise VbctError(f"fragment lists pack 10 bits per axis: lattices up to {MAX_APPEND_LATTICE}^3, "
                            f"asked for {max(lattice.dims)}")
        ctx = self.gpu.ctx
        prog = self.program(output, record=isinstance(accumulators, AccumulatorRecord))
        raster = int(max(lattice.dims))
        self._framebuffer(raster, tile)
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        self.scene.bind_materials()
        counters.bind()
        acc_uniforms: dict[str, object] = {}
        if accumulators is not None:
            accumulators.bind()
            acc_uniforms = accumulators.uniforms()
        if fragment_list is not None:
            fragment_list.bind_to_storage_buffer(2)
        identity = np.eye(4, dtype="f4")
        prog["u_view_proj"].write(identity.tobytes())  # type: ignore[union-attr]
        # The vertex stage outputs lattice coordinates (buffer -> world -> lattice composed in float64).
        to_lattice = world_to_lattice(lattice.origin, lattice.voxel_size)
        box_lo = tuple(float(c) for c in (clip_min or (0.0, 0.0, 0.0)))
        box_hi = tuple(float(c) for c in (clip_max or lattice.dims))
        cull = BoxVolume(to_lattice, tuple(c - CULL_MARGIN_VOXELS for c in box_lo),
                         tuple(c + CULL_MARGIN_VOXELS for c in box_hi))
        set_uniforms(prog, **lattice.uniforms(relative_to=lattice.origin), **self.scene.material_uniforms(),
                     u_clip_min=box_lo, u_clip_max=box_hi,
                     u_raster_size=float(raster), u_emission_scale=tuple(self.emission_scale),
                     u_subtract=int(subtract), u_capacity=int(capacity),
                     u_clip_margin=EXACT_CLIP_MARGIN if exact_clip else 0.0,
                     u_raster_offset=float(tile[0] * tile_stride(raster)), **acc_uniforms)
        clip_planes = 6
        for i in range(clip_planes):
            ctx.enable_direct(0x3000 + i)  # GL_CLIP_DISTANCE0..5: the sub-box clip
        try:
            self.scene.draw(prog, time, static=static, dynamic=dynamic, only_dynamic=only_dynamic,
                            world_to_frame=to_lattice, cull=cull)
        finally:
            for i in range(clip_planes):
                ctx.disable_direct(0x3000 + i)
        if barrier:
            ctx.memory_barrier()


def tile_stride(raster: int) -> int:
    """Pixels from one voxelizer tile to the next: the raster rounded up to whole bins, so no bin holds two."""
    return -(-raster // BIN_PIXELS) * BIN_PIXELS


def scene_has_injected_emission(scene: GpuScene) -> bool:
    return bool(voxel_emitters(scene.scene))  # the rule: vbct/scene/emitters.py


def emission_scale(scene: GpuScene) -> tuple[float, float, float]:
    """Per-channel maximum emission: emission is stored as 8 bits relative to it (exact for one level)."""
    s = scene.scene
    top = np.zeros(3)
    for m in s.materials:
        top = np.maximum(top, np.asarray(m.emission, dtype=np.float64))
    return tuple(float(max(v, 1e-30)) for v in top)  # type: ignore[return-value]


def radiance_scale(scene: GpuScene) -> float:
    """Voxel radiance is stored times this factor so that fp16 keeps full precision for any light level:
    the brightest plausible injected radiance maps to about 1."""
    s = scene.scene
    lo, hi = s.bounds()
    diag = float(np.linalg.norm(hi - lo)) or 1.0
    ref = 0.0
    if s.sun is not None:
        ref = max(ref, s.sun.intensity * max(s.sun.color))
    for light in s.point_lights:
        ref = max(ref, light.intensity * max(light.color) / (0.05 * diag) ** 2)
    if scene_has_injected_emission(scene):
        ref = max(ref, max(emission_scale(scene)))
    if s.sky is not None:  # the irradiance of the brightest sky direction over a whole hemisphere
        ref = max(ref, math.pi * max(max(s.sky.zenith), max(s.sky.horizon), max(s.sky.ground)))
    return 1.0 / ref if ref > 0 else 1.0


class VoxelShading:
    """Resolve (integer sums -> albedo/opacity, normal, emission) and injection (-> radiance) over a box.

    Used by the dense grid and each clipmap level; the images are storage-sized and share the lattice's
    toroidal addressing."""

    def __init__(self, gpu: Gpu, scene: GpuScene, group: str, size: tuple[int, int, int], coverage: str,
                 accumulators: VoxelAccumulators, prefix: str = "", region_mask: bool = False) -> None:
        self.gpu = gpu
        self.scene = scene
        self.accumulators = accumulators
        mem = gpu.memory
        self.albedo = mem.texture3d(group, f"{prefix}voxel_albedo", size, 4, "f1")
        self.normal = mem.texture3d(group, f"{prefix}voxel_normal", size, 4, "f1")
        self.emission = None
        if accumulators.channels > ACC_CHANNELS_BASE:
            self.emission = mem.texture3d(group, f"{prefix}voxel_emission", size, 4, "f2")
        self.fractional = coverage == "msaa"
        self._resolve = gpu.shaders.compute("voxel_resolve.comp", accumulators.defines())
        inject_defines: dict[str, object] = {"HAS_EMISSION": 1} if self.emission is not None else {}
        if region_mask:  # the dense grid's per-voxel changed region (shaders/common/region_mask.glsl)
            inject_defines["REGION_MASK"] = 1
        inject_defines.update(light_defines(scene.scene))
        self._inject = gpu.shaders.compute("voxel_inject.comp", inject_defines)
        self.radiance_scale = radiance_scale(scene)
        self.emission_scale = emission_scale(scene)

    def resolve(self, lattice: Lattice, counters: Counters, box_min: tuple[int, int, int],
                box_max: tuple[int, int, int]) -> None:
        prog = self._resolve
        self.accumulators.bind()
        counters.bind()
        self.albedo.bind_to_image(IMAGE_UNIT_ALBEDO, read=False, write=True)
        self.normal.bind_to_image(IMAGE_UNIT_NORMAL, read=False, write=True)
        if self.emission is not None:
            self.emission.bind_to_image(IMAGE_UNIT_EMISSION, read=False, write=True)
        set_uniforms(prog, **lattice.uniforms(), u_box_min=tuple(box_min), u_box_max=tuple(box_max),
                     u_fractional=int(self.fractional), **self.accumulators.uniforms())
        dispatch_box(prog, box_min, box_max)
        self.gpu.ctx.memory_barrier()

    def inject(self, lattice: Lattice, counters: Counters, shadows: object, radiance: moderngl.Texture3D,
               box_min: tuple[int, int, int], box_max: tuple[int, int, int],
               out_offset: tuple[int, int, int] = (0, 0, 0), bias_voxels: float = 1.0,
               prepare: Callable[[moderngl.ComputeShader], None] | None = None,
               frame: InjectFrame | None = None) -> None:
        """Radiance of the voxels in the box; ``prepare`` binds what else the program needs (a region mask);
        ``frame``: positions in a fixed reference lattice (a moving one's)."""
        prog = self._inject
        # Lights relative to the lattice origin, with the sun map fitted to this lattice: first, since an
        # out-of-date map is drawn here, before this pass's images and buffers are bound.
        shadows.bind_injection(prog, lattice, origin=None if frame is None else frame.origin)  # type: ignore[attr-defined]
        counters.bind()
        self.albedo.bind_to_image(IMAGE_UNIT_ALBEDO, read=True, write=False)
        self.normal.bind_to_image(IMAGE_UNIT_NORMAL, read=True, write=False)
        if self.emission is not None:
            self.emission.bind_to_image(IMAGE_UNIT_EMISSION, read=True, write=False)
        radiance.bind_to_image(IMAGE_UNIT_RADIANCE, read=False, write=True, level=0)
        # Voxel positions relative to the lattice origin: small numbers wherever the lattice is.
        set_uniforms(prog, **lattice.uniforms(relative_to=lattice.origin), u_box_min=tuple(box_min),
                     u_box_max=tuple(box_max), u_out_offset=tuple(out_offset),
                     u_radiance_scale=float(self.radiance_scale),
                     u_emission_scale=tuple(self.emission_scale), u_bias_voxels=float(bias_voxels))
        if frame is not None:
            set_uniforms(prog, **frame.uniforms())
        if prepare is not None:
            prepare(prog)
        dispatch_box(prog, box_min, box_max)
        self.gpu.ctx.memory_barrier()


def dispatch_box(prog: moderngl.ComputeShader, box_min: tuple[int, int, int], box_max: tuple[int, int, int]) -> None:
    extent = [int(b) - int(a) for a, b in zip(box_min, box_max, strict=True)]
    if min(extent) > 0:
        prog.run(*(-(-e // 4) for e in extent))
