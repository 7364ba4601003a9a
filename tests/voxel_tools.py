"""Test-only writes into the voxel passes' storage (sentinels, overflow weights)."""

from __future__ import annotations

import dataclasses

import numpy as np

from vbct.scene.model import PointLight
from vbct.structures.lattice import VoxelAccumulators


def doubled_light(light: PointLight) -> PointLight:
    """The light twice as bright: its intensity, and an area light's radiance (which it emits by)."""
    radiance = None if light.area_radiance is None else tuple(2.0 * c for c in light.area_radiance)
    return dataclasses.replace(light, intensity=light.intensity * 2.0, area_radiance=radiance)  # type: ignore[arg-type]


def write_channel(acc: VoxelAccumulators, channel: int, values: np.ndarray) -> None:
    """Overwrite one accumulator channel's sums with (z, y, x) uint32 ``values``."""
    index, offset = acc.tile(channel)
    sx, sy, sz = (int(v) for v in acc.size)
    data = np.ascontiguousarray(values, dtype=np.uint32).reshape(sz, sy, sx)
    acc.images[index].write(data.tobytes(), viewport=(*offset, sx, sy, sz))


def expected_region(lat, inv, n: int) -> np.ndarray:
    """What a changed-region update may touch on lattice ``lat`` (n^3): (old box U new box U their shadow
    volumes, ``inv``: a vbct.shadow_regions invalidation) dilated by one voxel, [x, y, z] bool."""
    from scipy.ndimage import binary_dilation

    from vbct.structures.lattice import lattice_box

    axes = [lat.origin[a] + (np.arange(n) + 0.5) * lat.voxel_size for a in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    inside = inv.contains(pts).reshape(n, n, n)
    for lo, hi in inv.boxes:  # every voxel a box touches, not only those with their centre in it
        (x0, y0, z0), (x1, y1, z1) = lattice_box(lat, lo, hi, n, margin=0)
        inside[x0:x1, y0:y1, z0:z1] = True
    return binary_dilation(inside, structure=np.ones((3, 3, 3), bool))
