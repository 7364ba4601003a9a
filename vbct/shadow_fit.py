"""Fitting the sun's orthographic shadow maps (float64, NumPy; no GL).

Two kinds of map share one light-space frame (``sun_rotation``: a fixed rotation per sun direction, so texel
grids stay put while anything else moves):

- **injection maps**, one per voxel lattice (dense grid, SVO leaves, each clipmap level): the lattice box, with
  a square extent equal to its diagonal, so the texel size depends on neither the sun direction nor the
  lattice's position, and ``inject_map_size`` gives >= ``texels_per_voxel`` texels per voxel of that lattice.
- **camera cascades**: the view frustum cut at ``cascade_splits`` (the practical split scheme, Zhang et al.
  2006), each slice bounded by a sphere (its radius does not change as the camera turns), so the extent and
  the texel size are constant and snapping the centre to whole texels keeps a moving camera from shimmering.

Both are snapped to whole texels of a light-space grid through the scene's centre (so a translated scene
renders the same), and their depth range spans the whole scene's bounds along the light, so casters outside
a map's footprint in x/y but between it and the sun are drawn.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from vbct.structures.lattice import box_corners
from vbct.transforms import look_at_rotation, normalize, ortho

# Maps [-1,1] clip space to [0,1] texture space.
CLIP_TO_TEXTURE = np.array([[0.5, 0, 0, 0.5], [0, 0.5, 0, 0.5], [0, 0, 0.5, 0.5], [0, 0, 0, 1.0]])


@dataclass(frozen=True)
class SunFit:
    """One orthographic sun map: world -> clip (float64) and the world size of one texel."""

    view_proj: np.ndarray  # world -> clip
    texel_world: float
    size: int  # texels per side

    @property
    def texture_matrix(self) -> np.ndarray:
        """World -> shadow texture coordinates [0,1]^3."""
        return CLIP_TO_TEXTURE @ self.view_proj


def sun_rotation(direction: np.ndarray) -> np.ndarray:
    """World -> light space rotation (4x4): light z points towards the sun (depth = -z), a fixed up vector."""
    d = normalize(np.asarray(direction, dtype=np.float64))
    return look_at_rotation(np.zeros(3), -d, (0.0, 1.0, 0.0))


def _depth_range(rotation: np.ndarray, scene_lo: np.ndarray, scene_hi: np.ndarray, lo: np.ndarray,
                 hi: np.ndarray) -> tuple[float, float]:
    """Near and far (ortho convention, distances along -z) covering the scene bounds: every caster and every
    receiver lies in them. Not the fitted box (``lo``, ``hi``; unused): depths then depend on the scene alone, so
    two fits of one texel grid (a moved clipmap level, a rebuild) store the same depth for the same surface."""
    z = box_corners(scene_lo, scene_hi) @ rotation[:3, :3].T[:, 2]
    # Padded relative to the scene's size, not its depth extent alone: a flat scene facing the sun (a ground
    # plane under a zenith sun) has no depth extent, and near == far would be a singular projection.
    size = float(np.linalg.norm(np.asarray(scene_hi, np.float64) - np.asarray(scene_lo, np.float64)))
    pad = 1e-3 * max(float(z.max() - z.min()), size, 1e-30)
    return -float(z.max()) - pad, -float(z.min()) + pad


def snapped_fit(rotation: np.ndarray, centre: np.ndarray, half_extent: float, size: int,
                depth: tuple[float, float], anchor: np.ndarray) -> SunFit:
    """A square map of ``2 * half_extent`` around ``centre`` (world), its centre snapped to whole texels of a
    grid through ``anchor`` (the scene's centre: the grid moves with the scene, so a translated scene renders
    the same, and stays put while the camera moves)."""
    texel = 2.0 * half_extent / size
    a = rotation[:3, :3] @ np.asarray(anchor, dtype=np.float64)
    c = rotation[:3, :3] @ np.asarray(centre, dtype=np.float64) - a
    cx, cy = (math.floor(float(v) / texel + 0.5) * texel + float(a[i]) for i, v in enumerate(c[:2]))
    proj = ortho(cx - half_extent, cx + half_extent, cy - half_extent, cy + half_extent, depth[0], depth[1])
    return SunFit(proj @ rotation, texel, size)


def lattice_diagonal(voxel_size: float, dims: tuple[int, int, int]) -> float:
    return float(voxel_size) * math.sqrt(sum(float(d) ** 2 for d in dims))


MIN_TEXELS_PER_VOXEL = 2.0  # the design's floor: never fewer texels per voxel unless the GL or the budget caps
SOFT_CAP = 2048  # above this, a map gets only the floor's texels per voxel (memory, and llvmpipe fill time)


def inject_map_size(voxel_size: float, dims: tuple[int, int, int], texels_per_voxel: float, cap: int) -> int:
    """Texels per side for ``texels_per_voxel`` texels per voxel over the lattice's diagonal (its largest extent
    seen from any sun direction) plus the texel of margin each side that ``fit_lattice`` adds, rounded up to 16;
    no more than SOFT_CAP unless MIN_TEXELS_PER_VOXEL needs more; at most ``cap``."""
    def size(tpv: float) -> int:
        need = tpv * lattice_diagonal(voxel_size, dims) / float(voxel_size) + 2.0
        return 16 * math.ceil(need / 16.0)

    return int(min(cap, max(min(size(texels_per_voxel), SOFT_CAP), size(min(texels_per_voxel, MIN_TEXELS_PER_VOXEL)))))


def fit_lattice(direction: np.ndarray, lo: np.ndarray, hi: np.ndarray, size: int, scene_lo: np.ndarray,
                scene_hi: np.ndarray) -> SunFit:
    """The injection map of the world box [lo, hi] (a lattice's bounds)."""
    rot = sun_rotation(direction)
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    half = 0.5 * float(np.linalg.norm(hi - lo)) * (1.0 + 2.0 / size)  # a texel of margin for the PCF taps
    return snapped_fit(rot, (lo + hi) / 2, half, size, _depth_range(rot, scene_lo, scene_hi, lo, hi),
                       (np.asarray(scene_lo, np.float64) + scene_hi) / 2)


def cascade_splits(near: float, far: float, count: int, blend: float = 0.75) -> list[float]:
    """Split distances (count + 1 values from near to far): ``blend`` of the logarithmic split plus the rest
    of the uniform one (the practical split scheme)."""
    out = []
    for i in range(count + 1):
        t = i / count
        out.append(blend * near * (far / near) ** t + (1.0 - blend) * (near + (far - near) * t))
    out[0], out[-1] = near, far
    return out


def slice_sphere(fov_y_deg: float, aspect: float, d0: float, d1: float) -> tuple[float, float]:
    """The smallest sphere holding the frustum slice between view distances d0 < d1: its centre's distance
    along the view axis and its radius. Depends only on the lens and the split, never on the pose."""
    ty = math.tan(math.radians(fov_y_deg) / 2.0)
    k2 = ty * ty * (1.0 + aspect * aspect)  # squared tan of the corner ray's angle
    # centre c on the axis with equal distance to the near and far corner rings, clamped into [d0, d1]
    c = min(max(0.5 * (d0 + d1) * (1.0 + k2), d0), d1)
    r = math.sqrt(max((d1 - c) ** 2 + (d1 * d1 * k2), (c - d0) ** 2 + d0 * d0 * k2))
    return c, r


def cascade_spheres(eye: np.ndarray, forward: np.ndarray, fov_y_deg: float, aspect: float, splits: list[float],
                    size: int) -> list[tuple[np.ndarray, float]]:
    """The bounding sphere (world centre, radius) of each frustum slice [splits[i], splits[i+1]] of a camera at
    ``eye`` looking along ``forward`` (unit), the radius padded by a texel of a ``size`` map for the snap and
    the PCF taps."""
    f = normalize(np.asarray(forward, dtype=np.float64))
    out = []
    for d0, d1 in itertools.pairwise(splits):
        c, r = slice_sphere(fov_y_deg, aspect, d0, d1)
        out.append((np.asarray(eye, np.float64) + f * c, r * (1.0 + 2.0 / size)))
    return out


def fit_square(direction: np.ndarray, centre: np.ndarray, half: float, size: int, scene_lo: np.ndarray,
               scene_hi: np.ndarray) -> SunFit:
    """A snapped sun map of half-extent ``half`` around ``centre`` (world), depths over the scene."""
    rot = sun_rotation(direction)
    lo, hi = np.asarray(centre, np.float64) - half, np.asarray(centre, np.float64) + half
    return snapped_fit(rot, centre, half, size, _depth_range(rot, scene_lo, scene_hi, lo, hi),
                       (np.asarray(scene_lo, np.float64) + scene_hi) / 2)


def fit_cascades(direction: np.ndarray, eye: np.ndarray, forward: np.ndarray, fov_y_deg: float, aspect: float,
                 splits: list[float], size: int, scene_lo: np.ndarray, scene_hi: np.ndarray) -> list[SunFit]:
    """One snapped map per frustum slice, around its bounding sphere."""
    return [fit_square(direction, c, r, size, scene_lo, scene_hi)
            for c, r in cascade_spheres(eye, forward, fov_y_deg, aspect, splits, size)]


def scene_square(direction: np.ndarray, scene_lo: np.ndarray, scene_hi: np.ndarray) -> float:
    """Half the side of the light-space square around the scene's centre that holds the whole scene (a box's
    corners are symmetric about its centre, so that square is centred on it), with a texel's worth of slack
    left to the caller."""
    q = box_corners(scene_lo, scene_hi) @ sun_rotation(direction)[:3, :3].T
    return 0.5 * float(np.max(q[:, :2].max(axis=0) - q[:, :2].min(axis=0)))


def covers(fit: SunFit, centre: np.ndarray, radius: float, margin_texels: float = 2.0) -> bool:
    """Whether ``fit``'s square holds the sphere (``centre``, ``radius``) with ``margin_texels`` to spare (the
    cascade lookup's own margin, shaders/common/sun_cascades.glsl)."""
    p = fit.view_proj @ np.append(np.asarray(centre, np.float64), 1.0)
    half = 0.5 * fit.texel_world * fit.size
    return max(abs(float(p[0])), abs(float(p[1]))) + radius / half <= 1.0 - 2.0 * margin_texels / fit.size


def shadow_distance(eye: np.ndarray, near: float, far: float, scene_lo: np.ndarray, scene_hi: np.ndarray) -> float:
    """How far the cascades reach: the camera's far plane, or the farthest corner of the scene if nearer."""
    reach = float(np.linalg.norm(box_corners(scene_lo, scene_hi) - np.asarray(eye, np.float64), axis=1).max())
    return max(min(float(far), reach), float(near) * 2.0)
