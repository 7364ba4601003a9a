"""Region volumes tested over a grid of voxel centres (vbct/shadow_regions.py SunVolume.contains_grid, the
moved boxes' per-axis test in vbct/structures/region.py): the same answer as ``contains`` point by point, for
every point, including points exactly on a bound (an axis-aligned sun puts box faces on lattice rows) and
directions along and against every axis (the monotonic k term rising, falling and constant)."""

from __future__ import annotations

import numpy as np
import pytest

from vbct.passes.voxelize import Lattice
from vbct.shadow_regions import sun_volume
from vbct.structures.region import centre_axes, contains_box, voxel_centres

SCENE = (np.array([-10.0, -10.0, -10.0]), np.array([10.0, 10.0, 10.0]))
LATTICE = Lattice(origin=np.array([-8.0, -8.0, -8.0]), voxel_size=0.5, dims=(32, 32, 32))
BOX = ((0, 0, 0), (32, 32, 32))


def _per_point(volume) -> np.ndarray:
    return volume.contains(voxel_centres(LATTICE, BOX)).reshape(32, 32, 32)


@pytest.mark.parametrize("sun", [(0.3, 0.9, 0.2), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0),
                                 (0.0, 0.0, -1.0), (-0.5, 0.7, -0.5), (0.6, 0.0, 0.8)])
def test_sun_volume_grid_equals_per_point(sun) -> None:
    # Box corners on voxel centres (-8 + 0.5 (i + 0.5)): with an axis-aligned sun the prism's faces pass through
    # rows of centres, where only the exact test decides.
    lo, hi = np.array([-2.75, -1.25, 0.25]), np.array([1.25, 2.75, 3.25])
    volume, _ = sun_volume(np.asarray(sun, np.float64), lo, hi, SCENE)
    want = _per_point(volume)
    got = volume.contains_grid(centre_axes(LATTICE, BOX))
    assert 0 < want.sum() < want.size  # the prism cuts the grid: the comparison means something
    assert np.array_equal(got, want), int((got != want).sum())


def test_random_volumes_and_sub_boxes_equal_per_point() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        d = rng.normal(size=3)
        lo = rng.uniform(-6, 4, size=3)
        volume, _ = sun_volume(d, lo, lo + rng.uniform(0.1, 4, size=3), SCENE)
        a = rng.integers(0, 30, size=3)
        box = (tuple(int(x) for x in a), tuple(int(x) + int(rng.integers(1, 32 - x)) for x in a))
        pts = voxel_centres(LATTICE, box)
        shape = tuple(h - lo_ for lo_, h in zip(box[0], box[1], strict=True))
        assert np.array_equal(contains_box(volume, LATTICE, box), volume.contains(pts).reshape(shape))
