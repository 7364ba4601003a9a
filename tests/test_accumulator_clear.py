"""VoxelAccumulators.clear (glClearTexSubImage per channel tile): the box is zero in every channel, every texel
outside it keeps its value, in every voxel model's tile layout and through a toroidal lattice's wrap."""

from __future__ import annotations

import numpy as np
import pytest

from vbct.passes.voxelize import Lattice
from vbct.structures.lattice import VoxelAccumulators

SIZE = (8, 12, 16)  # unequal sides: a swapped axis or a wrong tile offset shows


def _fill(acc: VoxelAccumulators) -> list[np.ndarray]:
    """Every image texel a distinct non-zero sentinel; returns each channel's (z, y, x) values."""
    for i, img in enumerate(acc.images):
        w, h, d = img.size
        img.write((np.arange(w * h * d, dtype=np.uint32) * 7 + 1 + i * 1_000_003).tobytes())
    return [acc.read_channel(c) for c in range(acc.channels)]


@pytest.mark.parametrize("directional,emission", [(False, False), (False, True), (True, False), (True, True)])
def test_clear_box_zeroes_it_in_every_channel_and_keeps_the_rest(gpu, directional: bool, emission: bool) -> None:
    acc = VoxelAccumulators(gpu, "test_clear", SIZE, emission, prefix=f"clear_{directional}_{emission}_",
                            directional=directional)
    before = _fill(acc)
    lo, hi = (1, 3, 5), (6, 12, 9)  # storage texels (x, y, z), one side at the tile's edge
    acc.clear(lo, hi)
    inside = np.zeros(SIZE[::-1], bool)
    inside[lo[2]:hi[2], lo[1]:hi[1], lo[0]:hi[0]] = True
    for c in range(acc.channels):
        after = acc.read_channel(c)
        assert not after[inside].any(), f"channel {c}: the box is not zero"
        np.testing.assert_array_equal(after[~inside], before[c][~inside], err_msg=f"channel {c}: outside changed")


def test_clear_lattice_box_wraps_toroidally(gpu) -> None:
    acc = VoxelAccumulators(gpu, "test_clear", SIZE, False, prefix="clear_wrap_")
    before = _fill(acc)
    wrap = (5, 10, 3)  # lattice voxel v at storage texel (v + wrap) mod size
    lattice = Lattice(origin=np.zeros(3), voxel_size=1.0, dims=SIZE, storage_dims=SIZE, wrap_origin=wrap)
    lo, hi = (2, 0, 10), (5, 4, 16)
    acc.clear_lattice_box(lattice, lo, hi)
    inside = np.zeros(SIZE[::-1], bool)
    for x in range(lo[0], hi[0]):
        for y in range(lo[1], hi[1]):
            for z in range(lo[2], hi[2]):
                inside[(z + wrap[2]) % SIZE[2], (y + wrap[1]) % SIZE[1], (x + wrap[0]) % SIZE[0]] = True
    assert inside.sum() == 3 * 4 * 6
    for c in range(acc.channels):
        after = acc.read_channel(c)
        assert not after[inside].any()
        np.testing.assert_array_equal(after[~inside], before[c][~inside])
