"""Built-in scenes made in code (no asset files): the measured Cornell box, the default ``atrium``
courtyard, and two tiny scenes for GL tests.

All geometry is a triangle soup built by ``_Builder``: every triangle gets its own three vertices, and its
winding is fixed against an orientation hint, so winding and normals always agree (CCW seen from the side
the normal points to).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from vbct.errors import SceneError
from vbct.scene.model import (
    Animation,
    Camera,
    DynamicObject,
    Keyframe,
    Material,
    MeshPart,
    PointLight,
    Scene,
    SunLight,
    Texture,
)
from vbct.scene.sky import Sky

Y = np.array([0.0, 1.0, 0.0])


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


class _Builder:
    """Collects triangles (T, 3, 3) with per-vertex normals and UVs, then emits one MeshPart."""

    def __init__(self) -> None:
        self._p: list[np.ndarray] = []
        self._n: list[np.ndarray] = []
        self._uv: list[np.ndarray] = []

    def tris(self, P: np.ndarray, hint: np.ndarray | None = None, N: np.ndarray | None = None,
             UV: np.ndarray | None = None) -> None:
        """Add triangles P (T, 3, 3). Winding is flipped where the face normal disagrees with ``hint``
        (T, 3) or (3,), or with the mean of the vertex normals N (T, 3, 3) when given. Without N the
        normals are flat (the face normal)."""
        P = np.asarray(P, np.float64).reshape(-1, 3, 3)
        T = P.shape[0]
        N = None if N is None else np.asarray(N, np.float64).reshape(T, 3, 3)
        UV = np.zeros((T, 3, 2)) if UV is None else np.asarray(UV, np.float64).reshape(T, 3, 2)
        face = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
        ref = N.sum(axis=1) if N is not None else np.broadcast_to(np.asarray(hint, np.float64), (T, 3))
        flip = np.einsum("ij,ij->i", face, ref) < 0
        order = np.where(flip[:, None], [0, 2, 1], [0, 1, 2])  # swap vertices 1 and 2 where flipped
        rows = np.arange(T)[:, None]
        P, UV = P[rows, order], UV[rows, order]
        if N is None:
            N = np.repeat(_unit(np.where(flip[:, None], -face, face))[:, None], 3, axis=1)
        else:
            N = _unit(N[rows, order])
        keep = np.linalg.norm(face, axis=1) > 1e-12  # drop degenerate slivers (no defined normal)
        self._p.append(P[keep])
        self._n.append(N[keep])
        self._uv.append(UV[keep])

    def quad(self, a, b, c, d, hint, uvs=None, max_edge: float | None = None) -> None:
        """A quad a-b-c-d (in order around its edge), split along a-c; flat normals per triangle.
        With ``max_edge`` a planar quad is tiled so no edge is longer (big walls: no huge triangles)."""
        q = np.array([a, b, c, d], np.float64)
        if max_edge is not None and uvs is None:
            nu = max(1, math.ceil(max(np.linalg.norm(q[1] - q[0]), np.linalg.norm(q[2] - q[3])) / max_edge))
            nv = max(1, math.ceil(max(np.linalg.norm(q[3] - q[0]), np.linalg.norm(q[2] - q[1])) / max_edge))
            if nu * nv > 1:
                s = np.linspace(0, 1, nu + 1)[:, None, None]
                t = np.linspace(0, 1, nv + 1)[None, :, None]
                G = (1 - s) * (1 - t) * q[0] + s * (1 - t) * q[1] + s * t * q[2] + (1 - s) * t * q[3]
                self.grid(G, hint=hint)
                return
        P = np.stack([q[[0, 1, 2]], q[[0, 2, 3]]])
        UV = None if uvs is None else np.asarray(uvs, np.float64)[[[0, 1, 2], [0, 2, 3]]]
        self.tris(P, hint=hint, UV=UV)

    def grid(self, G: np.ndarray, hint=None, N: np.ndarray | None = None, UV: np.ndarray | None = None) -> None:
        """A (nu+1, nv+1, 3) grid of points as quads; N / UV are matching per-point arrays."""
        def split(A: np.ndarray) -> np.ndarray:
            a, b, c, d = A[:-1, :-1], A[1:, :-1], A[1:, 1:], A[:-1, 1:]
            t1 = np.stack([a, b, c], axis=2).reshape(-1, 3, A.shape[-1])
            t2 = np.stack([a, c, d], axis=2).reshape(-1, 3, A.shape[-1])
            return np.concatenate([t1, t2])

        if hint is not None and np.ndim(hint) == 3:  # per-point hint: average it per triangle
            hint = split(np.asarray(hint, np.float64)).sum(axis=1)
        self.tris(split(G), hint=hint, N=None if N is None else split(N), UV=None if UV is None else split(UV))

    def box(self, lo, hi, inward: bool = False, yaw_deg: float = 0.0, faces: str = "xXyYzZ",
            max_edge: float | None = None) -> None:
        """Axis-aligned box [lo, hi] (optionally turned by yaw about its vertical centre line). Faces point
        outward, or inward for a room. ``faces`` picks sides: x/X = -x/+x, y/Y, z/Z."""
        lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
        c = (lo + hi) / 2
        a = math.radians(yaw_deg)
        R = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
        corners = lambda idx: [c + R @ (np.where(np.array(s) > 0, hi, lo) - c) for s in idx]  # noqa: E731
        sides = {
            "x": ([(0, 0, 0), (0, 1, 0), (0, 1, 1), (0, 0, 1)], (-1, 0, 0)),
            "X": ([(1, 0, 0), (1, 1, 0), (1, 1, 1), (1, 0, 1)], (1, 0, 0)),
            "y": ([(0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1)], (0, -1, 0)),
            "Y": ([(0, 1, 0), (1, 1, 0), (1, 1, 1), (0, 1, 1)], (0, 1, 0)),
            "z": ([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], (0, 0, -1)),
            "Z": ([(0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)], (0, 0, 1)),
        }
        for f in faces:
            idx, n = sides[f]
            hint = R @ np.array(n, np.float64) * (-1 if inward else 1)
            self.quad(*corners(idx), hint=hint, max_edge=max_edge)

    def cylinder(self, base, radius: float, height: float, segments: int = 16) -> None:
        """Vertical cylinder side (no caps: columns stand on bases and carry capitals), smooth normals."""
        th = np.linspace(0, 2 * np.pi, segments + 1)
        ring = np.stack([np.cos(th), np.zeros_like(th), np.sin(th)], axis=1)
        G = np.stack([np.asarray(base) + radius * ring, np.asarray(base) + radius * ring + height * Y], axis=1)
        self.grid(G, N=np.stack([ring, ring], axis=1))

    def sphere(self, center, radius: float, nu: int = 16, nv: int = 10) -> None:
        th = np.linspace(0, 2 * np.pi, nu + 1)[:, None]
        ph = np.linspace(1e-4, np.pi - 1e-4, nv + 1)[None, :]  # avoid exactly-degenerate pole triangles
        n = np.stack(np.broadcast_arrays(np.sin(ph) * np.cos(th), np.cos(ph), np.sin(ph) * np.sin(th)), axis=-1)
        self.grid(np.asarray(center) + radius * n, N=n)

    def arch_bay(self, origin, u_axis, w_axis, u0: float, u1: float, ys: float, yt: float, R: float,
                 depth: float, segments: int = 16) -> None:
        """One bay of an arcade wall: the rectangle [u0, u1] x [ys, yt] minus a half disc of radius R
        centred on (mid u, ys), extruded +-depth/2 along ``w_axis``. World = origin + u*u_axis + y*Y + w*w_axis.
        Emits front/back faces, the intrados (arch underside, normals toward the arch centre) and the top."""
        o, U, W = (np.asarray(v, np.float64) for v in (origin, u_axis, w_axis))
        uc, hw, hh = (u0 + u1) / 2, (u1 - u0) / 2, yt - ys
        th = np.linspace(np.pi, 0, segments + 1)
        corners = [math.atan2(hh, -hw), math.atan2(hh, hw)]  # outer strip must pass through both top corners
        th = np.unique(np.concatenate([th, corners]))[::-1]
        c, s = np.cos(th), np.sin(th)
        t = np.minimum(np.where(np.abs(c) > 1e-9, hw / np.maximum(np.abs(c), 1e-9), np.inf),
                       np.where(s > 1e-9, hh / np.maximum(s, 1e-9), np.inf))
        inner = np.stack([uc + R * c, ys + R * s], axis=1)
        outer = np.stack([uc + t * c, ys + t * s], axis=1)
        to3 = lambda uv, w: o + uv[..., :1] * U + uv[..., 1:2] * Y + w * W  # noqa: E731
        for w, sign in ((depth / 2, 1.0), (-depth / 2, -1.0)):
            G = np.stack([to3(inner, w), to3(outer, w)], axis=1)
            self.grid(G, hint=sign * W)
        n_in = -(c[:, None] * U + s[:, None] * Y)  # intrados normals point toward the arch centre
        G = np.stack([to3(inner, depth / 2), to3(inner, -depth / 2)], axis=1)
        self.grid(G, N=np.stack([n_in, n_in], axis=1))
        tl, tr = np.array([u0, yt]), np.array([u1, yt])
        self.quad(to3(tl, depth / 2), to3(tr, depth / 2), to3(tr, -depth / 2), to3(tl, -depth / 2), hint=Y)

    def cloth(self, top_a, top_b, length: float, out_dir, sag: float, bulge: float,
              nu: int = 16, nv: int = 12) -> None:
        """A thin hanging cloth between two top points: the top edge sags by ``sag`` (sine), the body
        billows by ``bulge`` toward ``out_dir`` with small folds; smooth normals facing ``out_dir``."""
        a, b, out = (np.asarray(v, np.float64) for v in (top_a, top_b, out_dir))
        u = np.linspace(0, 1, nu + 1)[:, None, None]
        v = np.linspace(0, 1, nv + 1)[None, :, None]
        drop = sag * np.sin(np.pi * u) + length * v
        billow = bulge * np.sin(np.pi * u) * np.sin(np.pi * v * 0.8) + 0.03 * np.sin(8 * np.pi * u) * v
        G = a + u * (b - a) - drop * Y + billow * out
        du = np.gradient(G, axis=0)
        dv = np.gradient(G, axis=1)
        N = _unit(np.cross(du, dv))
        N = np.where((N @ out)[..., None] < 0, -N, N)
        self.grid(G, N=N)

    def part(self, material: int, name: str) -> MeshPart:
        P = np.concatenate(self._p).reshape(-1, 3)
        return MeshPart(
            positions=P.astype(np.float32),
            normals=np.concatenate(self._n).reshape(-1, 3).astype(np.float32),
            uvs=np.concatenate(self._uv).reshape(-1, 2).astype(np.float32),
            indices=np.arange(P.shape[0], dtype=np.uint32).reshape(-1, 3),
            material=material,
            name=name,
        )


# --------------------------------------------------------------------------------------------- Cornell box
# Published coordinates (mm) of the Cornell Box Data page, as in /work/shared/scenes/cornell/cornell_box.obj:
# each entry is a list of quads (4 corners each).
_CORNELL_QUADS: dict[str, list[list[tuple[float, float, float]]]] = {
    "floor": [[(552.8, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 559.2), (549.6, 0.0, 559.2)]],
    "ceiling": [[(556.0, 548.8, 0.0), (556.0, 548.8, 559.2), (0.0, 548.8, 559.2), (0.0, 548.8, 0.0)]],
    "back": [[(549.6, 0.0, 559.2), (0.0, 0.0, 559.2), (0.0, 548.8, 559.2), (556.0, 548.8, 559.2)]],
    "right_green": [[(0.0, 0.0, 559.2), (0.0, 0.0, 0.0), (0.0, 548.8, 0.0), (0.0, 548.8, 559.2)]],
    "left_red": [[(552.8, 0.0, 0.0), (549.6, 0.0, 559.2), (556.0, 548.8, 559.2), (556.0, 548.8, 0.0)]],
    "short_block": [
        [(130.0, 165.0, 65.0), (82.0, 165.0, 225.0), (240.0, 165.0, 272.0), (290.0, 165.0, 114.0)],
        [(290.0, 0.0, 114.0), (290.0, 165.0, 114.0), (240.0, 165.0, 272.0), (240.0, 0.0, 272.0)],
        [(130.0, 0.0, 65.0), (130.0, 165.0, 65.0), (290.0, 165.0, 114.0), (290.0, 0.0, 114.0)],
        [(82.0, 0.0, 225.0), (82.0, 165.0, 225.0), (130.0, 165.0, 65.0), (130.0, 0.0, 65.0)],
        [(240.0, 0.0, 272.0), (240.0, 165.0, 272.0), (82.0, 165.0, 225.0), (82.0, 0.0, 225.0)],
    ],
    "tall_block": [
        [(423.0, 330.0, 247.0), (265.0, 330.0, 296.0), (314.0, 330.0, 456.0), (472.0, 330.0, 406.0)],
        [(423.0, 0.0, 247.0), (423.0, 330.0, 247.0), (472.0, 330.0, 406.0), (472.0, 0.0, 406.0)],
        [(472.0, 0.0, 406.0), (472.0, 330.0, 406.0), (314.0, 330.0, 456.0), (314.0, 0.0, 456.0)],
        [(314.0, 0.0, 456.0), (314.0, 330.0, 456.0), (265.0, 330.0, 296.0), (265.0, 0.0, 296.0)],
        [(265.0, 0.0, 296.0), (265.0, 330.0, 296.0), (423.0, 330.0, 247.0), (423.0, 0.0, 247.0)],
    ],
}
CORNELL_LIGHT_RADIANCE: tuple[float, float, float] = (18.387, 13.9873, 6.75357)
CORNELL_LIGHT_Y = 548.7  # 0.1 mm below the ceiling so the emissive quad never z-fights with it
CORNELL_LIGHT_EPS = 1.0  # the point light sits 1 mm below the ceiling, just under the emissive quad
# CCW seen from below (x 213..343, z 227..332): its normal points down.
CORNELL_LIGHT_QUAD: tuple[tuple[float, float, float], ...] = (
    (343.0, CORNELL_LIGHT_Y, 227.0), (343.0, CORNELL_LIGHT_Y, 332.0),
    (213.0, CORNELL_LIGHT_Y, 332.0), (213.0, CORNELL_LIGHT_Y, 227.0))
CORNELL_LIGHT_AREA = 130.0 * 105.0  # mm^2
CORNELL_LIGHTS = ("point", "area")  # --cornell-light: the cosine point proxy, or the real area light
CORNELL_DEFAULT_LIGHT = "area"  # passes tests/test_area_light.py (direct within 5 % of the reference)


def cornell_light(mode: str) -> PointLight:
    """'point': a cosine point light 1 mm under the quad's centre (I = L A cos theta); 'area': the quad itself
    (exact polygon irradiance, soft shadows). Either is the light the emissive quad stands for (never injected)."""
    if mode not in CORNELL_LIGHTS:
        raise SceneError(f"--cornell-light {mode}: choose one of {', '.join(CORNELL_LIGHTS)}")
    y = CORNELL_LIGHT_Y if mode == "area" else 548.8 - CORNELL_LIGHT_EPS
    return PointLight(position=(278.0, y, 279.5), color=CORNELL_LIGHT_RADIANCE, intensity=CORNELL_LIGHT_AREA,
                      profile="cosine" if mode == "point" else "area", axis=(0.0, -1.0, 0.0),
                      area_quad=CORNELL_LIGHT_QUAD, area_radiance=CORNELL_LIGHT_RADIANCE)


def cornell(light: str = CORNELL_DEFAULT_LIGHT) -> Scene:
    white = Material("white", (0.725, 0.71, 0.68), roughness=1.0, specular=0.0)
    red = Material("red", (0.63, 0.065, 0.05), roughness=1.0, specular=0.0)
    green = Material("green", (0.14, 0.45, 0.091), roughness=1.0, specular=0.0)
    light_mat = Material("light", (0.78, 0.78, 0.78), roughness=1.0, specular=0.0, emission=CORNELL_LIGHT_RADIANCE)
    mat_of = {"left_red": 1, "right_green": 2}
    room_centre = np.array([278.0, 274.4, 279.6])
    parts: list[MeshPart] = []
    for name, quads in _CORNELL_QUADS.items():
        b = _Builder()
        block = np.mean([p for q in quads for p in q], axis=0)
        for q in quads:
            c = np.mean(q, axis=0)
            # walls face into the room, block faces away from the block's centre
            hint = (c - block) if name.endswith("block") else (room_centre - c)
            b.quad(*q, hint=hint)
        parts.append(b.part(mat_of.get(name, 0), name))
    (b := _Builder()).quad(*CORNELL_LIGHT_QUAD, hint=(0.0, -1.0, 0.0))
    return Scene(
        name="cornell", materials=[white, red, green, light_mat], parts=[*parts, b.part(3, "light")],
        camera=Camera(eye=(278.0, 273.0, -800.0), target=(278.0, 273.0, 0.0), up=(0.0, 1.0, 0.0),
                      fov_y_deg=39.3077, near=10.0, far=3000.0),
        # The quad is a direct light as the light's area_quad (vbct/scene/emitters.py): other emitters are voxels'.
        sun=None, point_lights=[cornell_light(light)], ambient=(0.0, 0.0, 0.0),
    )


# ------------------------------------------------------------------------------------------------- atrium
# Layout (metres, Y up): court floor x -10..10, z -6..6; arcades (column lines) at z = +-3.5 with galleries
# behind them up to the outer walls at z = +-6; short end walls at x = +-10. Two storeys; open over the court.
_X0, _X1, _ZW, _ZA = -10.0, 10.0, 6.0, 3.5
_BAY = 2.5  # column spacing
_ARC_D = 0.5  # arcade wall thickness
_CAP = 0.3  # half width of capitals / the ledge each arch springs from
_STOREYS = ((0.0, 3.0, 4.5), (4.5, 2.5, 9.0))  # (floor y, column height incl. base+capital, wall top)
_WALL_TOP = 10.0


def _grille_texture(w: int = 128, h: int = 64) -> Texture:
    """Stone-white RGBA lattice: diamond bars plus a frame; alpha 0 in the holes (the cut-outs)."""
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    p = 16.0  # diamond period in texels
    d1 = np.abs(((x + y) % p) - p / 2)
    d2 = np.abs(((x - y) % p) - p / 2)
    bar = (d1 > p / 2 - 1.6) | (d2 > p / 2 - 1.6)
    frame = (x < 4) | (x >= w - 4) | (y < 4) | (y >= h - 4)
    rgba = np.full((h, w, 4), 255, np.uint8)
    rgba[..., 3] = np.where(bar | frame, 255, 0)
    return Texture(pixels=rgba)


def _atrium_materials() -> list[Material]:
    return [
        Material("stone", (0.70, 0.64, 0.55), roughness=0.8, specular=0.0),
        Material("floor", (0.52, 0.47, 0.41), roughness=0.6, specular=0.03),
        Material("column", (0.74, 0.70, 0.62), roughness=0.7, specular=0.01),
        Material("cloth_red", (0.70, 0.06, 0.05), roughness=0.9),
        Material("cloth_green", (0.08, 0.50, 0.10), roughness=0.9),
        Material("cloth_blue", (0.06, 0.12, 0.65), roughness=0.9),
        Material("grille", (0.68, 0.62, 0.52), base_color_texture=_grille_texture(), roughness=0.8, alpha_cutoff=0.5),
        Material("crate", (0.45, 0.30, 0.17), roughness=0.75, specular=0.02),
        Material("mover", (0.90, 0.55, 0.10), roughness=0.4, specular=0.04),
    ]


def _atrium_shell(mi: dict[str, int]) -> list[MeshPart]:
    """Floor (also under the galleries) and outer walls: thick boxes outside the footprint, faces inward."""
    b = _Builder()
    gx, gz = np.meshgrid(np.linspace(_X0, _X1, 11), np.linspace(-_ZW, _ZW, 7), indexing="ij")
    b.grid(np.stack([gx, np.zeros_like(gx), gz], axis=-1), hint=Y)  # 2 m tiles: no huge triangles
    floor = b.part(mi["floor"], "floor")
    b = _Builder()
    t = 0.4
    b.box((_X0 - t, 0, -_ZW - t), (_X1 + t, _WALL_TOP, -_ZW), faces="zZY", max_edge=2.5)  # long walls
    b.box((_X0 - t, 0, _ZW), (_X1 + t, _WALL_TOP, _ZW + t), faces="zZY", max_edge=2.5)
    b.box((_X0 - t, 0, -_ZW), (_X0, _WALL_TOP, _ZW), faces="xXY", max_edge=2.5)  # short end walls
    b.box((_X1, 0, -_ZW), (_X1 + t, _WALL_TOP, _ZW), faces="xXY", max_edge=2.5)
    return [floor, b.part(mi["stone"], "walls")]


def _atrium_arcades(mi: dict[str, int], bays: np.ndarray) -> list[MeshPart]:
    """Arch bays, columns (base + shaft + capital), end pilasters, gallery slabs, balustrade screens."""
    arches, cols, slabs, grille = _Builder(), _Builder(), _Builder(), _Builder()
    R = _BAY / 2 - _CAP
    for side in (-1.0, 1.0):
        zc = side * _ZA
        w_axis = np.array([0.0, 0.0, -side])  # toward the court
        for y0, hc, yt in _STOREYS:
            ys = y0 + hc
            for x in bays:
                arches.arch_bay((0, 0, zc), (1, 0, 0), w_axis, x, x + _BAY, ys, yt, R, _ARC_D)
            for x in bays[1:]:
                cols.box((x - 0.25, y0, zc - 0.25), (x + 0.25, y0 + 0.2, zc + 0.25), faces="xXzZY")
                cols.cylinder((x, y0 + 0.2, zc), 0.2, hc - 0.45, segments=16)
                cols.box((x - _CAP, ys - 0.25, zc - _ARC_D / 2), (x + _CAP, ys, zc + _ARC_D / 2), faces="xXzZy")
            for xe, f in ((_X0, "X"), (_X1, "x")):  # half pilasters carrying the end arches
                lo, hi = (xe, xe + _CAP) if f == "X" else (xe - _CAP, xe)
                cols.box((lo, y0, zc - _ARC_D / 2), (hi, ys, zc + _ARC_D / 2), faces=f + "zZ")
            if y0 > 0:  # balustrade screens in the upper arcade: alpha-masked lattice, two-sided quads
                for x in bays:
                    xa, xb = x + _CAP, x + _BAY - _CAP
                    zq = zc - side * 0.05
                    grille.quad((xa, y0, zq), (xb, y0, zq), (xb, y0 + 1.0, zq), (xa, y0 + 1.0, zq),
                                hint=w_axis, uvs=[(0, 0), (1, 0), (1, 1), (0, 1)])
        z_in, z_out = sorted((zc + side * _ARC_D / 2, side * _ZW))
        for ybot, ytop in ((4.3, 4.5), (8.8, 9.0)):  # gallery floor slab, gallery roof
            slabs.box((_X0, ybot, z_in), (_X1, ytop, z_out), faces="yY", max_edge=2.5)
    return [arches.part(mi["stone"], "arcades"), cols.part(mi["column"], "columns"),
            slabs.part(mi["stone"], "gallery_slabs"), grille.part(mi["grille"], "balustrades")]


def _atrium_cloths(mi: dict[str, int], mats: list[Material], bays: np.ndarray) -> list[MeshPart]:
    """Hanging cloths in the upper arcade, in front of the balustrades, alternating colours."""
    cloth_mats = [mi["cloth_red"], mi["cloth_green"], mi["cloth_blue"]]
    cloths = {m: _Builder() for m in cloth_mats}
    k = 0
    for side in (-1.0, 1.0):
        z = side * (_ZA - _ARC_D / 2 - 0.15)
        for x in bays[1:-1:2]:
            cloths[cloth_mats[k % 3]].cloth((x + 0.35, 7.6, z), (x + _BAY - 0.35, 7.6, z), 2.6,
                                           (0, 0, -side), sag=0.25, bulge=0.25)
            k += 1
    return [bld.part(m, f"cloth_{mats[m].name.split('_')[1]}") for m, bld in cloths.items()]


def _atrium_blocks(mi: dict[str, int]) -> MeshPart:
    """Blocks on the court floor (shadow casters)."""
    b = _Builder()
    b.box((-5.5, 0, -1.6), (-4.5, 1.0, -0.6))
    b.box((-5.3, 1.0, -1.4), (-4.7, 1.6, -0.8), yaw_deg=20)
    b.box((1.0, 0, 1.2), (4.0, 0.55, 1.8))
    b.box((-1.0, 0, -2.3), (-0.2, 0.8, -1.5), yaw_deg=35)
    b.box((-8.0, 0, 1.6), (-7.0, 1.4, 2.6), yaw_deg=-15)
    return b.part(mi["crate"], "blocks")


def _atrium_mover(mi: dict[str, int]) -> DynamicObject:
    b = _Builder()
    b.box((-0.35, -0.35, -0.35), (0.35, 0.35, 0.35))
    keys = [Keyframe(0.0, (-6.0, 0.35, 1.5), (0, 0, 0)), Keyframe(3.0, (0.0, 0.35, -1.0), (0, 120, 0)),
            Keyframe(6.0, (6.0, 0.35, 1.0), (0, 240, 0)), Keyframe(9.0, (-6.0, 0.35, 1.5), (0, 360, 0))]
    return DynamicObject("mover", [b.part(mi["mover"], "mover")], Animation(keys, loop=True))


# A clear-sky gradient: irradiance on open ground pi x (h + 2/3 (z - h)) = (0.25, 0.36, 0.59), 1/20-1/8 of the
# sun's 5 (a clear day's sky-to-sun ratio is about 1/10-1/5 in the blue, less in the red). It replaced the
# constant ambient (0.05, 0.07, 0.1) x AO: the sky now enters through the cones' visibility.
ATRIUM_SKY = Sky.gradient(zenith=(0.06, 0.10, 0.20), horizon=(0.12, 0.14, 0.16))


def _atrium_build(with_mover: bool) -> Scene:
    mats = _atrium_materials()
    mi = {m.name: i for i, m in enumerate(mats)}
    bays = np.arange(_X0, _X1 - 1e-6, _BAY)
    parts = [*_atrium_shell(mi), *_atrium_arcades(mi, bays), *_atrium_cloths(mi, mats, bays), _atrium_blocks(mi)]
    dynamic = [_atrium_mover(mi)] if with_mover else []
    sun_dir = _unit(np.array([0.35, 1.0, 0.3]))  # from +x+z: lights the -z arcade and the x=-10 wall
    return Scene(
        name="atrium" if with_mover else "atrium_static",
        materials=mats, parts=parts, dynamic_objects=dynamic,
        camera=Camera(eye=(9.0, 1.7, -0.6), target=(-10.0, 3.2, 0.4), fov_y_deg=65.0, near=0.05, far=100.0),
        sun=SunLight(tuple(float(v) for v in sun_dir), color=(1.0, 0.95, 0.85), intensity=5.0),
        sky=ATRIUM_SKY,
    )


def atrium() -> Scene:
    return _atrium_build(with_mover=True)


def atrium_static() -> Scene:
    return _atrium_build(with_mover=False)


# ------------------------------------------------------------------------------------------- test scenes
def plane() -> Scene:
    """One 10 x 10 m white quad at y = 0 under a sun from straight above (AO should be ~1 everywhere)."""
    b = _Builder()
    b.quad((-5, 0, -5), (5, 0, -5), (5, 0, 5), (-5, 0, 5), hint=Y)
    return Scene(
        name="plane", materials=[Material("white", (0.8, 0.8, 0.8), roughness=1.0)],
        parts=[b.part(0, "plane")],
        camera=Camera(eye=(0.0, 5.0, 5.0), target=(0.0, 0.0, 0.0), fov_y_deg=60.0, near=0.05, far=100.0),
        sun=SunLight((0.0, 1.0, 0.0), intensity=3.0), ambient=(0.1, 0.1, 0.1),
    )


def closed_box() -> Scene:
    """A closed 2 x 2 x 2 m room (walls face inward), camera and a small point light inside, no ambient
    (AO should be ~0 everywhere)."""
    b = _Builder()
    b.box((-1, -1, -1), (1, 1, 1), inward=True)
    return Scene(
        name="closed_box", materials=[Material("white", (0.8, 0.8, 0.8), roughness=1.0)],
        parts=[b.part(0, "box")],
        camera=Camera(eye=(0.0, 0.0, 0.8), target=(0.0, 0.0, -1.0), fov_y_deg=70.0, near=0.01, far=10.0),
        point_lights=[PointLight((0.0, 0.6, 0.0), intensity=1.0)], ambient=(0.0, 0.0, 0.0),
    )


BUILTIN_SCENES: dict[str, Callable[[], Scene]] = {
    "cornell": cornell,
    "atrium": atrium,
    "atrium_static": atrium_static,
    "plane": plane,
    "closed_box": closed_box,
}
DEFAULT_SCENE = "atrium"


def builtin_scene(name: str) -> Scene:
    try:
        factory = BUILTIN_SCENES[name]
    except KeyError:
        raise SceneError(f"unknown built-in scene {name!r}: choose one of {', '.join(BUILTIN_SCENES)}") from None
    return factory()
