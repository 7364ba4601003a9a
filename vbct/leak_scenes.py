"""Scenes for light leaks through thin geometry (tests/test_directional.py, and the leak study of ``vbct report``:
vbct/report_studies.py), each built unrotated and turned about the vertical axis by ``yaw_deg`` (geometry, sun
and camera together), so the same configuration can be tested axis-aligned and at 45 degrees to the lattice.

- ``thin_wall``: a wall 1/8 voxel thick spanning the volume (x = 0, the full floor length and the volume's
  height), a sunlit floor on both sides and a sunlit wall facing the thin wall's ends on the sun side. The sun
  (45 degrees up) lights the thin wall's -x face; the +x side is in its shadow. Variants: a closed slab (a box
  of one-sided outward faces) or a single two-sided quad.
- ``sealed_room``: a 4 x 3 x 4 m room of 2 cm closed-slab walls and roof on a 20 x 20 m sunlit ground, the
  camera inside; no ambient.
- ``furnace``: a closed 2 m box of six inward faces, albedo FURNACE_ALBEDO, every wall emitting FURNACE_LE
  (injected as voxel emission: no light, no sky, no ambient), the camera at its centre (tests/test_furnace.py,
  tests/test_bounces.py). Every wall point sees the enclosure and nothing else, so the radiance is the same
  everywhere and in every direction: L = Le + rho pi L / pi (irradiance pi L, Lambertian reflection rho / pi),
  L = Le / (1 - rho) = 5 Le converged, and Le (1 - rho^(N+1)) / (1 - rho) after N bounces
  (:func:`furnace_radiance`).
"""

from __future__ import annotations

import numpy as np

from vbct.scene.builtin import _Builder
from vbct.scene.model import Camera, Material, Scene, SunLight
from vbct.structures.lattice import box_corners

FLOOR_HALF = 4.0       # thin wall: the floor is [-4, 4]^2
WALL_HEIGHT = 8.0      # the volume's height: the thin wall spans it
MARGIN_VOXELS = 2.5    # the dense lattice's margin (vbct.passes.voxelize.Lattice.cube_around)
SUN_IRRADIANCE = 3.0
# The sunlit ground's outgoing diffuse radiance (albedo 1), E cos 45 deg / pi: what a leak is measured against.
SUNLIT_GROUND = SUN_IRRADIANCE * float(np.sqrt(0.5)) / float(np.pi)
ROOM_HALF, ROOM_HEIGHT, ROOM_WALL = 2.0, 3.0, 0.02
GROUND_HALF = 10.0
FURNACE_ALBEDO, FURNACE_LE, FURNACE_HALF = 0.8, 0.25, 1.0


def yaw_matrix(yaw_deg: float) -> np.ndarray:
    """Rotation about +y (right-handed): x towards -z."""
    a = np.radians(yaw_deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


class _Turned:
    """A builder whose every point and normal hint is turned by ``yaw_deg`` first."""

    def __init__(self, yaw_deg: float) -> None:
        self.r = yaw_matrix(yaw_deg)
        self.b = _Builder()

    def vec(self, v: object) -> tuple[float, float, float]:
        return tuple(float(x) for x in self.r @ np.asarray(v, np.float64))  # type: ignore[return-value]

    def quad(self, corners: list[tuple[float, float, float]], normal: tuple[float, float, float]) -> None:
        self.b.quad(*(self.vec(p) for p in corners), hint=np.asarray(self.vec(normal)))

    def box(self, lo: np.ndarray, hi: np.ndarray, inward: bool = False, skip: str = "") -> None:
        """Axis-aligned (before turning) box; faces named -x +x -y +y -z +z by ``skip`` are left out."""
        lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
        for axis in range(3):
            for sign, name in ((-1.0, "-"), (1.0, "+")):
                if f"{name}{'xyz'[axis]}" in skip:
                    continue
                corners = box_corners(lo, hi)
                side = corners[(corners[:, axis] > (lo[axis] + hi[axis]) / 2) == (sign > 0)]
                u, v = (axis + 1) % 3, (axis + 2) % 3
                # order the face's 4 corners around its edge (by angle about the face centre)
                centre = side.mean(axis=0)
                order = np.argsort(np.arctan2(side[:, v] - centre[v], side[:, u] - centre[u]))
                n = np.zeros(3)
                n[axis] = -sign if inward else sign
                self.quad([tuple(p) for p in side[order]], tuple(n))


def lattice_voxel(extent: float, n: int) -> float:
    """The dense lattice's voxel size for a scene of this largest extent (Lattice.cube_around)."""
    return extent / (n - 2 * MARGIN_VOXELS)


def thin_wall_extent(yaw_deg: float) -> float:
    """Largest axis extent of the turned floor square and the wall height."""
    corners = np.array([[x, 0.0, z] for x in (-FLOOR_HALF, FLOOR_HALF) for z in (-FLOOR_HALF, FLOOR_HALF)])
    turned = corners @ yaw_matrix(yaw_deg).T
    return float(max(np.ptp(turned[:, 0]), np.ptp(turned[:, 2]), WALL_HEIGHT))


def thin_wall(n: int, kind: str, yaw_deg: float = 0.0) -> Scene:
    """``kind``: "slab" (closed box, one-sided faces) or "quad" (one two-sided quad); the wall is 1/8 of the
    dense N^3 voxel thick (a quad: zero thick)."""
    t = _Turned(yaw_deg)
    f, h = FLOOR_HALF, WALL_HEIGHT
    t.quad([(-f, 0, -f), (f, 0, -f), (f, 0, f), (-f, 0, f)], (0, 1, 0))
    t.quad([(-f, 0, f), (0, 0, f), (0, h, f), (-f, h, f)], (0, 0, -1))  # the sunlit side wall (sun side)
    floor = t.b.part(0, "floor and side wall")
    w = _Turned(yaw_deg)
    if kind == "slab":
        half = lattice_voxel(thin_wall_extent(yaw_deg), n) / 16.0
        w.box(np.array([-half, 0.0, -f]), np.array([half, h, f]), skip="-y")
    else:
        w.quad([(0, 0, -f), (0, 0, f), (0, h, f), (0, h, -f)], (-1, 0, 0))
    wall = w.b.part(1 if kind == "quad" else 0, "thin wall")
    # towards the sun: 45 degrees up, from -x and -z (lights the wall's -x face and the side wall's -z face)
    sun = t.vec(np.array([-0.5, np.sqrt(0.5), -0.5]))
    eye, target = t.vec((0.0, 14.0, 0.0)), t.vec((0.0, 0.0, 0.0))
    return Scene(name=f"thin_wall_{kind}_{yaw_deg:g}",
                 materials=[Material("white", (0.8, 0.8, 0.8), roughness=1.0, two_sided=False),
                            Material("white two-sided", (0.8, 0.8, 0.8), roughness=1.0, two_sided=True)],
                 parts=[floor, wall],
                 camera=Camera(eye=eye, target=target, up=t.vec((1.0, 0.0, 0.0)), fov_y_deg=40.0, near=0.5,
                               far=40.0),
                 sun=SunLight(sun, intensity=SUN_IRRADIANCE), ambient=(0.0, 0.0, 0.0))


def sealed_room(yaw_deg: float = 0.0) -> Scene:
    t = _Turned(yaw_deg)
    g = GROUND_HALF
    t.quad([(-g, 0, -g), (g, 0, -g), (g, 0, g), (-g, 0, g)], (0, 1, 0))
    r, hgt, wall = ROOM_HALF, ROOM_HEIGHT, ROOM_WALL
    t.box(np.array([-r, 0.0, -r]), np.array([r, hgt, r]), inward=True, skip="-y")  # the ground is its floor
    t.box(np.array([-r - wall, 0.0, -r - wall]), np.array([r + wall, hgt + wall, r + wall]), skip="-y")
    sun = t.vec(np.array([-0.5, np.sqrt(0.5), -0.5]))
    return Scene(name=f"sealed_room_{yaw_deg:g}",
                 materials=[Material("white", (0.8, 0.8, 0.8), roughness=1.0, two_sided=False)],
                 parts=[t.b.part(0, "ground and room")],
                 camera=Camera(eye=t.vec((0.0, 1.6, 1.6)), target=t.vec((0.0, 1.0, -r)), fov_y_deg=90.0,
                               near=0.05, far=40.0),
                 sun=SunLight(sun, intensity=SUN_IRRADIANCE), ambient=(0.0, 0.0, 0.0))


def clipmap_extent_holding(scene: Scene, lo: np.ndarray, hi: np.ndarray, n: int, band_voxels: float = 2.0) -> float:
    """The clipmap's finest extent whose level 0 holds the box [lo, hi] from the scene's camera: level 0 is
    read up to half a texel inside its faces, less the blend band, and its window snaps to 2 voxels; so the
    camera's max-axis reach to the box's corners must stay within (N/2 - 0.5 - band - 2) voxels."""
    reach = float(np.abs(box_corners(np.asarray(lo), np.asarray(hi)) - np.asarray(scene.camera.eye)).max())
    return n * reach / (n / 2 - 0.5 - band_voxels - 2.0)


def room_bounds(yaw_deg: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The sealed room's outer box (walls and roof included), turned: the world box of its corners."""
    r, w = ROOM_HALF + ROOM_WALL, ROOM_WALL
    corners = box_corners(np.array([-r, 0.0, -r]), np.array([r, ROOM_HEIGHT + w, r])) @ yaw_matrix(yaw_deg).T
    return corners.min(axis=0), corners.max(axis=0)


def furnace() -> Scene:
    """The closed box of inward emitting faces (the module's docstring), the camera at its centre looking -z."""
    t = _Turned(0.0)
    h = FURNACE_HALF
    t.box(np.array([-h, -h, -h]), np.array([h, h, h]), inward=True)
    glow = Material("glow", (FURNACE_ALBEDO,) * 3, roughness=1.0, specular=0.0, emission=(FURNACE_LE,) * 3,
                    two_sided=False)
    return Scene(name="furnace", materials=[glow], parts=[t.b.part(0, "box")],
                 camera=Camera(eye=(0.0, 0.0, 0.0), target=(0.0, 0.0, -1.0), fov_y_deg=90.0, near=0.01, far=10.0))


def furnace_radiance(bounces: float = float("inf")) -> float:
    """The furnace's exact radiance with ``bounces`` bounces (inf: unlimited): Le (1 + rho + ... + rho^N)."""
    rho = FURNACE_ALBEDO
    return FURNACE_LE * (1.0 - rho ** (bounces + 1)) / (1.0 - rho) if bounces != float("inf") else \
        FURNACE_LE / (1.0 - rho)
