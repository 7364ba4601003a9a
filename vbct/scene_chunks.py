"""Static geometry in spatial chunks, and culling them against what a pass draws into.

At upload the static triangles are cut into chunks of ~256 (all in numpy), each one contiguous range of the
index buffer: runs of the source order where those are compact (Sponza's are), else
chunks along the centroids' Morton curve, laid out in source order (``build_chunks``). Draw order matters to
llvmpipe's early depth test: Morton-ordered chunks made Sponza's depth maps 2-2.6x slower than its source
order. Visible chunks that are adjacent in the buffer are drawn as one range.

A pass says what it draws into with a cull volume (world-space test of boxes given as their 8 corners):

- ``ClipVolume(world -> clip)``: the rasterizer's clip volume -w <= x, y, z <= w (a camera frustum, a light's
  ortho box, a cube-map face). A box is culled when all its corners lie outside one of the six planes: the
  planes are linear in homogeneous space, so the whole box is then outside and the clipper leaves nothing.
- ``BoxVolume(world -> frame, lo, hi)``: an axis-aligned box in an affine frame (the voxelizer's clip box in
  lattice voxels). A box is culled when its corners' frame-space bounds miss [lo, hi].

Culling only ever drops triangles that produce no fragment, so a culled render equals the unculled one bit
for bit (tests/test_culling.py): chunk boxes are padded for the float32 the GPU computes in (PAD_RELATIVE).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TARGET_TRIANGLES = 256  # per chunk: ~1000 chunks for Sponza's 262k triangles
MAX_CHUNKS = 2048  # the numpy tests stay ~0.1 ms, the ranges few
SOURCE_RUN_SLACK = 2.0  # runs of the source order are kept while their mean box is at most this x Morton's
# Chunk boxes grow by this fraction of the static bounds' extent (and of the chunk's own): the GPU transforms
# in float32 (~1e-7 relative), so 1e-4 is a thousandfold margin that costs no visible culling.
PAD_RELATIVE = 1e-4


@dataclass(frozen=True)
class Chunks:
    """Contiguous index ranges of the reordered static index buffer, each with a padded world box."""

    first: np.ndarray  # (C,) int64 first index (not triangle) of each chunk
    count: np.ndarray  # (C,) int64 indices in each chunk
    corners: np.ndarray  # (C, 8, 3) float64 world corners of each chunk's padded box

    @property
    def triangles(self) -> np.ndarray:
        return self.count // 3


def morton_chunks(centroids: np.ndarray, target: int = TARGET_TRIANGLES) -> np.ndarray:
    """Chunk number of each point: points sorted along a Morton (Z-order) curve over cubic cells, cut into
    equal runs of about ``target`` (chunk numbers follow the curve, so they are spatially coherent). One
    integer sort (a k-d split needs one per level: twice the load time on Sponza)."""
    t = len(centroids)
    lo = centroids.min(axis=0)
    extent = float((centroids.max(axis=0) - lo).max()) or 1.0
    q = np.clip((centroids - lo) / extent * 1024.0, 0, 1023).astype(np.uint32)  # 10 bits per axis, cubic cells
    code = spread_bits(q[:, 0]) | (spread_bits(q[:, 1]) << 1) | (spread_bits(q[:, 2]) << 2)
    n = int(np.clip(round(t / target), 1, MAX_CHUNKS))
    chunk = np.empty(t, np.int64)
    chunk[np.argsort(code, kind="stable")] = (np.arange(t) * n) // t
    return chunk


def source_ordered(chunk: np.ndarray) -> np.ndarray:
    """Chunks renumbered by the mean source position of their triangles: the buffer then keeps the source's
    draw order at chunk granularity. Draw order decides how many fragments llvmpipe's early depth test rejects
    before shading; chunks laid out along the Morton curve made Sponza's depth maps 2-2.6x slower than the
    source order (which is about as good as front-to-back chunks for the sun), this order 1.0-1.2x."""
    n = int(chunk.max()) + 1
    mean = np.bincount(chunk, weights=np.arange(len(chunk), dtype=np.float64), minlength=n) / np.maximum(
        np.bincount(chunk, minlength=n), 1)
    rank = np.empty(n, np.int64)
    rank[np.argsort(mean, kind="stable")] = np.arange(n)
    return rank[chunk]


def spread_bits(x: np.ndarray) -> np.ndarray:
    """10-bit integers with two zero bits inserted after each bit (the Morton interleave, by magic masks)."""
    x = x.astype(np.uint32) & np.uint32(0x3FF)
    for shift, mask in ((16, 0x030000FF), (8, 0x0300F00F), (4, 0x030C30C3), (2, 0x09249249)):
        x = (x | (x << np.uint32(shift))) & np.uint32(mask)
    return x


def box_corners_many(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N, 8, 3) corners of N boxes [lo, hi] ((N, 3) each)."""
    sel = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], bool)  # (8, 3)
    return np.where(sel[None], hi[:, None, :], lo[:, None, :])


def padded(lo: np.ndarray, hi: np.ndarray, extent: float) -> tuple[np.ndarray, np.ndarray]:
    pad = PAD_RELATIVE * (extent + (hi - lo).max(axis=-1, keepdims=True))
    return lo - pad, hi + pad


def _boxes(p: np.ndarray, chunk: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(order, starts, lo, hi): the triangles sorted chunk by chunk (stable: source order inside each), where
    each chunk starts in that order, and each chunk's bounds ((T, 3, 3) triangle vertices ``p``)."""
    order = np.argsort(chunk, kind="stable")
    sorted_chunk = chunk[order]
    starts = np.flatnonzero(np.r_[True, sorted_chunk[1:] != sorted_chunk[:-1]])
    q = p[order]
    return order, starts, np.minimum.reduceat(q.min(axis=1), starts, axis=0), \
        np.maximum.reduceat(q.max(axis=1), starts, axis=0)


def _mean_volume(lo: np.ndarray, hi: np.ndarray) -> float:
    return float(np.prod(hi - lo, axis=1).mean())


def build_chunks(positions: np.ndarray, triangles: np.ndarray, origin: np.ndarray,
                 target: int = TARGET_TRIANGLES) -> tuple[np.ndarray, np.ndarray, Chunks]:
    """(the triangles reordered chunk by chunk, each one's chunk, the chunks). ``positions`` are the buffer's
    float32 vertices (relative to the float64 ``origin``), ``triangles`` (T, 3) vertex indices.

    Two layouts, the first kept unless its chunks are much larger: equal runs of the source order (nothing
    moves: the unculled draw is the one of before, bit for bit and as fast; mesh files list neighbouring faces
    together, and Sponza's runs are as compact as Morton chunks, median box 0.8x their volume), else Morton
    chunks in source order (``source_ordered``)."""
    if len(triangles) == 0:
        empty = np.zeros(0, np.int64)
        return triangles, empty, Chunks(empty, empty, np.zeros((0, 8, 3)))
    p = positions.astype(np.float64)[triangles]  # (T, 3, 3): exactly the values the GPU reads
    t = len(triangles)
    n = int(np.clip(round(t / target), 1, MAX_CHUNKS))
    chunk = (np.arange(t) * n) // t  # runs of the source order
    order, starts, lo, hi = _boxes(p, chunk)
    morton = source_ordered(morton_chunks(p.mean(axis=1), target))
    m_order, m_starts, m_lo, m_hi = _boxes(p, morton)
    if _mean_volume(lo, hi) > SOURCE_RUN_SLACK * _mean_volume(m_lo, m_hi):
        chunk, order, starts, lo, hi = morton, m_order, m_starts, m_lo, m_hi
    lo, hi = lo + origin, hi + origin
    lo, hi = padded(lo, hi, float((hi.max(axis=0) - lo.min(axis=0)).max()))
    counts = np.diff(np.r_[starts, t]) * 3
    return triangles[order], chunk[order], Chunks(starts.astype(np.int64) * 3, counts.astype(np.int64),
                                                  box_corners_many(lo, hi))


@dataclass(frozen=True)
class ClipVolume:
    """What a rasterizer keeps: -w <= x, y, z <= w for the float64 world -> clip matrix (any projection)."""

    world_to_clip: np.ndarray

    def overlaps(self, corners: np.ndarray) -> np.ndarray:
        """(N,) bool: which of the N boxes ((N, 8, 3) world corners) may reach the clip volume."""
        m = np.asarray(self.world_to_clip, np.float64)
        c = corners @ m[:3, :3].T + m[:3, 3]  # (N, 8, 3) clip xyz
        w = corners @ m[3, :3] + m[3, 3]  # (N, 8)
        outside = (np.all(c > w[..., None], axis=1) | np.all(c < -w[..., None], axis=1)).any(axis=1)
        return ~outside


@dataclass(frozen=True)
class BoxVolume:
    """The box [lo, hi] in the frame of the float64 affine world -> frame matrix."""

    world_to_frame: np.ndarray
    lo: tuple[float, ...]
    hi: tuple[float, ...]

    def overlaps(self, corners: np.ndarray) -> np.ndarray:
        m = np.asarray(self.world_to_frame, np.float64)
        f = corners @ m[:3, :3].T + m[:3, 3]  # (N, 8, 3)
        return np.all((f.max(axis=1) >= np.asarray(self.lo)) & (f.min(axis=1) <= np.asarray(self.hi)), axis=1)


CullVolume = ClipVolume | BoxVolume


def visible_ranges(chunks: Chunks, volume: CullVolume | None, keep: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray, int]:
    """(first, count) index ranges of the chunks that may reach ``volume`` (None: all), of those ``keep`` (a (C,)
    bool mask; None: all) marks, adjacent visible chunks merged into one range, and how many chunks that is."""
    if volume is None:
        mask = np.ones(len(chunks.first), bool)
    else:
        mask = volume.overlaps(chunks.corners)
    if keep is not None:
        mask &= keep
    edges = np.diff(np.r_[0, mask.astype(np.int8), 0])
    begin, end = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    first = chunks.first[begin]
    return first, chunks.first[end - 1] + chunks.count[end - 1] - first, int(mask.sum())


def chunks_with(chunks: Chunks, triangles: np.ndarray, vertex_material: np.ndarray, flagged: np.ndarray
                ) -> np.ndarray:
    """(C,) bool: the chunks holding a triangle with a vertex whose material ``flagged`` marks (any vertex, not
    only the provoking one, so the answer is conservative). ``triangles``: the reordered (T, 3) indices."""
    tri = np.asarray(flagged, bool)[np.asarray(vertex_material)[triangles]].any(axis=1) if len(triangles) else \
        np.zeros(0, bool)
    csum = np.r_[0, np.cumsum(tri)]
    return (csum[(chunks.first + chunks.count) // 3] - csum[chunks.first // 3]) > 0
