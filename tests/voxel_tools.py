"""Test-only writes into the voxel passes' storage (sentinels, overflow weights)."""

from __future__ import annotations

import numpy as np

from vbct.structures.lattice import VoxelAccumulators


def write_channel(acc: VoxelAccumulators, channel: int, values: np.ndarray) -> None:
    """Overwrite one accumulator channel's sums with (z, y, x) uint32 ``values``."""
    index, offset = acc.tile(channel)
    sx, sy, sz = (int(v) for v in acc.size)
    data = np.ascontiguousarray(values, dtype=np.uint32).reshape(sz, sy, sx)
    acc.images[index].write(data.tobytes(), viewport=(*offset, sx, sy, sz))
