"""Lattice code every structure shares: integer voxel boxes, object bounds (the 8-corner transform), world
boxes to lattice boxes, the integer accumulators and counters of the voxel passes, and read-backs of 3D
textures in lattice order ([x, y, z], GL storing x fastest).

The voxelizer (vbct/passes/voxelize.py) writes the accumulators; dense, the clipmap levels and the SVO's
leaves read them with the same exact-integer scheme.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import moderngl
import numpy as np

from vbct.errors import VbctError
from vbct.gl import Gpu, read_texture_level
from vbct.gl_limits import SUPPORTED_LIMITS
from vbct.gl_raw import clear_uint_image

if TYPE_CHECKING:
    from vbct.passes.voxelize import Lattice

Box = tuple[tuple[int, int, int], tuple[int, int, int]]  # [min, max) in lattice voxels

ACC_CHANNELS_BASE = 8  # shaders/common/voxel_accumulators.glsl
ACC_CHANNELS_EMISSION = 11
# Directional voxels (ACC_DIRECTIONAL in the shaders): albedo rgb, coverage, 2 sums per face, albedo weight,
# + emission.
ACC_CHANNELS_DIRECTIONAL = 17
ACC_CHANNELS_DIRECTIONAL_EMISSION = 20
# 8-bit values times weights must fit a uint32 sum: (2^32 - 1) // 255. The shaders' copy is the one define
# in shaders/common/voxel_weight.glsl (tests/test_voxelize.py checks the two agree).
MAX_WEIGHT_PER_VOXEL = (2**32 - 1) // 255
MAX_FRAGMENTS_PER_VOXEL_MSAA = MAX_WEIGHT_PER_VOXEL // 4
COUNTER_WORDS = 8  # [0] fragments emitted [1] FS invocations [2] list overflow [3] append index
#                    [4] voxels resolved [5] accumulator overflow [6] voxels injected [7] voxels filtered (clipmap)


# --- boxes ------------------------------------------------------------------------------------------
def whole(n: int) -> Box:
    return ((0, 0, 0), (n, n, n))


def box_volume(box: Box) -> int:
    return int(np.prod([max(0, b - a) for a, b in zip(box[0], box[1], strict=True)]))


def box_intersect(a: Box, b: Box) -> Box | None:
    lo = tuple(max(x, y) for x, y in zip(a[0], b[0], strict=True))
    hi = tuple(min(x, y) for x, y in zip(a[1], b[1], strict=True))
    if any(h <= lo_ for lo_, h in zip(lo, hi, strict=True)):
        return None
    return (lo, hi)  # type: ignore[return-value]


def box_union(a: Box, b: Box) -> Box:
    """The smallest box holding both."""
    return (tuple(map(min, a[0], b[0])), tuple(map(max, a[1], b[1])))  # type: ignore[return-value]


def box_difference(a: Box, b: Box) -> list[Box]:
    """a minus b as disjoint boxes (at most 6): the slabs a camera move exposes, level by level."""
    inter = box_intersect(a, b)
    if inter is None:
        return [a] if box_volume(a) else []
    out: list[Box] = []
    lo, hi = list(a[0]), list(a[1])
    for axis in range(3):
        if lo[axis] < inter[0][axis]:
            h = list(hi)
            h[axis] = inter[0][axis]
            out.append((tuple(lo), tuple(h)))  # type: ignore[arg-type]
        if inter[1][axis] < hi[axis]:
            lo2 = list(lo)
            lo2[axis] = inter[1][axis]
            out.append((tuple(lo2), tuple(hi)))  # type: ignore[arg-type]
        lo[axis], hi[axis] = inter[0][axis], inter[1][axis]
    return out


def disjoint(boxes: tuple[Box, ...] | list[Box]) -> list[Box]:
    """The boxes' union as disjoint boxes (each later box less the earlier ones): each voxel resolved once."""
    out: list[Box] = []
    for box in boxes:
        pieces = [box]
        for done in out:
            pieces = [p for q in pieces for p in box_difference(q, done)]
        out.extend(pieces)
    return out


def shift_box(box: Box, d: Any) -> Box:
    """``box`` moved by ``-d`` (global voxel indices -> a window whose voxel 0 is global voxel ``d``)."""
    return (tuple(int(x - o) for x, o in zip(box[0], d, strict=True)),  # type: ignore[return-value]
            tuple(int(x - o) for x, o in zip(box[1], d, strict=True)))


def window(origin: np.ndarray, size: int) -> Box:
    """The global voxels [origin, origin + size) as a box."""
    return (tuple(int(x) for x in origin), tuple(int(x) + size for x in origin))  # type: ignore[return-value]


# --- object bounds -----------------------------------------------------------------------------------
def box_corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The 8 corners of the box [lo, hi], (8, 3) float64."""
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])],
                    dtype=np.float64)


def transformed_bounds(lo: np.ndarray, hi: np.ndarray, matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World bounds of the box [lo, hi] under the 4x4 ``matrix`` (its 8 corners transformed)."""
    corners = np.concatenate([box_corners(lo, hi), np.ones((8, 1))], axis=1)
    world = (np.asarray(matrix) @ corners.T).T[:, :3]
    return world.min(axis=0), world.max(axis=0)


def parts_bounds(parts: Any) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of mesh parts' vertices (empty: an inverted infinite box that overlaps nothing)."""
    if not parts:
        return np.full(3, np.inf), np.full(3, -np.inf)
    return (np.min([p.bounds()[0] for p in parts], axis=0).astype(np.float64),
            np.max([p.bounds()[1] for p in parts], axis=0).astype(np.float64))


def object_world_bounds(obj: Any, time: float, local: tuple[np.ndarray, np.ndarray] | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
    """World bounds of a dynamic object at ``time`` (``local``: its parts' bounds, if already known)."""
    lo, hi = local if local is not None else parts_bounds(obj.parts)
    return transformed_bounds(lo, hi, obj.animation.matrix(time))


def lattice_box(lattice: Lattice, lo: np.ndarray, hi: np.ndarray, n: int, margin: int = 1) -> Box:
    """Lattice voxels touching the world box [lo, hi] plus ``margin`` voxels, clipped to [0, n)."""
    a = np.floor((lo - lattice.origin) / lattice.voxel_size) - margin
    b = np.ceil((hi - lattice.origin) / lattice.voxel_size) + margin
    return (tuple(int(x) for x in np.clip(a, 0, n)), tuple(int(x) for x in np.clip(b, 0, n)))  # type: ignore


# --- read-backs --------------------------------------------------------------------------------------
def read_volume(texture: moderngl.Texture3D, size: tuple[int, int, int], components: int, dtype: str,
                level: int = 0) -> np.ndarray:
    """A 3D texture level as [x, y, z, component] in its stored dtype."""
    sx, sy, sz = size
    data = read_texture_level(texture, level, size, components, dtype)
    return data.reshape(sz, sy, sx, components).transpose(2, 1, 0, 3)


def unscaled_radiance(stored: np.ndarray, radiance_scale: float) -> np.ndarray:
    """Stored radiance (rgb times the radiance scale, opacity) as float32 true radiance."""
    out = stored.astype(np.float32)
    out[..., :3] /= radiance_scale
    return out


def unwrap(storage: np.ndarray, wrap_origin: Any) -> np.ndarray:
    """Toroidal storage order [x, y, z, ...] -> lattice order (lattice voxel v at index v)."""
    w = [int(x) for x in wrap_origin]
    return np.roll(storage, shift=(-w[0], -w[1], -w[2]), axis=(0, 1, 2))


# --- accumulators and counters ----------------------------------------------------------------------
class AccumulatorOverflowError(VbctError):
    pass


class Counters:
    """An SSBO of uint counters the voxel passes increment (fragments, invocations, overflow flags)."""

    def __init__(self, gpu: Gpu, group: str, name: str) -> None:
        self.buffer = gpu.memory.buffer(group, name, reserve=COUNTER_WORDS * 4)
        self.reset()

    def reset(self) -> None:
        self.buffer.write(bytes(COUNTER_WORDS * 4))

    def bind(self) -> None:
        self.buffer.bind_to_storage_buffer(1)

    def read(self) -> np.ndarray:
        return np.frombuffer(self.buffer.read(), dtype=np.uint32).copy()


def check_accumulator_overflow(counters: np.ndarray, where: str) -> None:
    if counters[5]:
        raise AccumulatorOverflowError(
            f"{where}: a voxel received more than {MAX_WEIGHT_PER_VOXEL:,} units of coverage weight "
            f"({MAX_FRAGMENTS_PER_VOXEL_MSAA:,} MSAA-4x fragments), past the exact 32-bit sums; use a finer lattice")


class VoxelAccumulators:
    """r32ui sums, 8 channels (11 when the scene injects emission) as tiles of two 3D images: channel c < 8 at
    tile (c&1, c>>1&1, c>>2) of a 2x2x2-tiled image, the emission channels along z of a second one
    (shaders/common/voxel_accumulators.glsl). One or two image uniforms instead of one per channel: GL
    guarantees 8 per stage (vbct/gl_limits.py); the sums are the same integers, the bytes the same."""

    def __init__(self, gpu: Gpu, group: str, size: tuple[int, int, int], emission: bool, prefix: str = "",
                 directional: bool = False) -> None:
        self.gpu = gpu
        self.size = size
        self.directional = directional
        sx, sy, sz = (int(v) for v in size)
        if directional:  # 0..15 in two 2x2x2-tiled images, 16 in a third, emission along z of a fourth
            self.channels = ACC_CHANNELS_DIRECTIONAL_EMISSION if emission else ACC_CHANNELS_DIRECTIONAL
            shapes = [(2 * sx, 2 * sy, 2 * sz)] * 2 + [(sx, sy, sz)] + ([(sx, sy, 3 * sz)] if emission else [])
        else:
            self.channels = ACC_CHANNELS_EMISSION if emission else ACC_CHANNELS_BASE
            shapes = [(2 * sx, 2 * sy, 2 * sz)] + ([(sx, sy, 3 * sz)] if emission else [])
        limit = int(SUPPORTED_LIMITS["MAX_3D_TEXTURE_SIZE"])
        if max(max(s) for s in shapes) > limit:
            raise VbctError(f"voxel accumulators of {sx}x{sy}x{sz} need a {max(max(s) for s in shapes)}-texel 3D "
                            f"texture, over the {limit} every supported driver allows; use fewer voxels")
        # prefix: memory names are global, so a structure holding several sets (clipmap levels) names them apart
        self.images = [gpu.memory.texture3d(group, f"{prefix}accumulators{i}", shape, 1, "u4")
                       for i, shape in enumerate(shapes)]
        self.clear()

    def tile(self, channel: int) -> tuple[int, tuple[int, int, int]]:
        """(image index, texel offset) of a channel's tile (shaders/common/voxel_accumulators.glsl)."""
        sx, sy, sz = (int(v) for v in self.size)
        if self.directional:
            if channel >= ACC_CHANNELS_DIRECTIONAL:
                return 3, (0, 0, sz * (channel - ACC_CHANNELS_DIRECTIONAL))
            if channel == ACC_CHANNELS_DIRECTIONAL - 1:
                return 2, (0, 0, 0)
            return channel >> 3, (sx * (channel & 1), sy * ((channel >> 1) & 1), sz * ((channel >> 2) & 1))
        if channel < ACC_CHANNELS_BASE:
            return 0, (sx * (channel & 1), sy * ((channel >> 1) & 1), sz * (channel >> 2))
        return 1, (0, 0, sz * (channel - ACC_CHANNELS_BASE))

    def bind(self) -> None:
        for unit, img in enumerate(self.images):  # image units 0.. (voxel_accumulators.glsl)
            img.bind_to_image(unit, read=True, write=True)

    def uniforms(self) -> dict[str, object]:
        return {"u_acc_tile": tuple(int(v) for v in self.size)}

    def read_channel(self, channel: int) -> np.ndarray:
        """One channel's sums, (z, y, x) uint32 as GL stores them."""
        index, (ox, oy, oz) = self.tile(channel)
        img = self.images[index]
        w, h, d = img.size
        data = np.frombuffer(img.read(), dtype=np.uint32).reshape(d, h, w)
        sx, sy, sz = (int(v) for v in self.size)
        return data[oz:oz + sz, oy:oy + sy, ox:ox + sx].copy()

    def read_lattice_channel(self, channel: int, wrap_origin: Any = (0, 0, 0)) -> np.ndarray:
        """One channel's sums as [x, y, z] in lattice order (``wrap_origin``: a toroidal window's)."""
        return unwrap(self.read_channel(channel).transpose(2, 1, 0), wrap_origin).copy()

    def clear(self, box_min: tuple[int, int, int] = (0, 0, 0), box_max: tuple[int, int, int] | None = None) -> None:
        """Zero a box of storage texels in every channel (the whole tiles by default)."""
        box_max = box_max or self.size
        extent = [b - a for a, b in zip(box_min, box_max, strict=True)]
        if min(extent) <= 0:
            return
        self.gpu.ctx.memory_barrier()  # shader writes before the clear (a texture update) are done first
        for c in range(self.channels):
            index, offset = self.tile(c)
            clear_uint_image(self.images[index], tuple(a + o for a, o in zip(box_min, offset, strict=True)),
                             tuple(extent))  # type: ignore[arg-type]
        self.gpu.ctx.memory_barrier()

    def clear_lattice_box(self, lattice: Lattice, box_min: tuple[int, int, int],
                          box_max: tuple[int, int, int]) -> None:
        """Zero a box given in lattice voxels, through the lattice's toroidal addressing (up to 8 storage boxes)."""
        for lo, hi in lattice.storage_boxes(box_min, box_max):
            self.clear(lo, hi)

    def defines(self) -> dict[str, object]:
        return {"ACC_CHANNELS": self.channels, **({"ACC_DIRECTIONAL": 1} if self.directional else {})}


class AccumulatorRecord:
    """A dense mover's record (vbct/structures/dense_movers.py): the channels of ``accumulators``' voxel model
    over a ``side``^3 box, channel-major in one SSBO (ACC_BUFFER in shaders/common/voxel_accumulators.glsl,
    binding 3), zero when created. The voxelizer sums into it with buffer atomics instead of image atomics."""

    BINDING = 3  # beside the voxelizer's counters (1) and fragment list (2)

    def __init__(self, gpu: Gpu, group: str, name: str, side: int, like: VoxelAccumulators) -> None:
        self.side = side
        self.channels = like.channels
        self.directional = like.directional
        self._key = (group, name)
        self.buffer = gpu.memory.buffer(group, name, data=bytes(4 * self.channels * side ** 3))
        self.gpu = gpu

    def bind(self, binding: int = BINDING) -> None:
        self.buffer.bind_to_storage_buffer(binding)

    def uniforms(self) -> dict[str, object]:
        return {"u_acc_tile": (self.side,) * 3}

    def read(self) -> np.ndarray:
        """(channel, z, y, x) uint32 sums, box-relative."""
        s = self.side
        return np.frombuffer(self.buffer.read(), dtype=np.uint32).reshape(self.channels, s, s, s).copy()

    def release(self) -> None:
        self.gpu.memory.release(self._key[1], self._key[0])
