"""Directional voxels (dense --voxel-model directional, VXGI / Panteleev 2014) on the real GL: the face
convention, the per-face mip rule against NumPy, and light staying on its side of thin geometry.

Leak measure (tests/leak_scenes.py): the cone tracer's indirect diffuse term (mean diffuse-cone radiance) read
back per pixel with the G-buffer's world positions. Thin wall: the mean over floor pixels at least 2 voxels
from the wall on its far side, over the same on the lit side (both away from the floor's ends, |z| <= 3 m).
The reference is 0 on the far side: it is in the wall's shadow and sees only the wall's dark face and the open
sky (no ambient). Sealed room: the mean over every pixel of a camera inside (all interior surfaces), over the
sunlit ground's direct term E cos(45) / pi (the same quantity: what a white surface receives, / pi); the
reference is 0. Bounds from issue 11: 2 % axis-aligned, 5 % turned 45 degrees for the wall (a 45-degree wall
is a staircase of voxels whose faces the trilinear filter of a cone leaving the wall still reaches), 2 % for
the room at both angles. Measured at 64^3 (the default --face-model blend): wall slab 0.04 % / 3.8 %, quad
0.10 % / 4.5 %, room 1.0 % / 1.6 % (--face-model mean: 0.03 % / 3.4 %, 0.73 % / 4.0 %, 1.7 % / 1.4 %; isotropic
voxels: 21 % / 14 %, 77 % / 66 %, 8.2 % / 5.5 %).
"""

from __future__ import annotations

import numpy as np
import pytest
from leak_scenes import SUNLIT_GROUND, sealed_room, thin_wall, yaw_matrix

from vbct.gl import Gpu
from vbct.passes.base import Frame
from vbct.renderer import Renderer, RenderSettings
from vbct.report_studies import traced_indirect
from vbct.scene.builtin import _Builder, plane
from vbct.scene.model import Camera, Material, Scene, SunLight
from vbct.structures.base import LatticeUpdate
from vbct.structures.probe import probe_samples

N = 64
SIZE = 48
FACES = ("+x", "-x", "+y", "-y", "+z", "-z")


def _raw(tex) -> np.ndarray:
    w, h = tex.size
    return np.frombuffer(tex.read(), np.float32).reshape(h, w, 4).copy()


def _indirect(gpu: Gpu, scene: Scene, model: str, structure: str = "dense",
              **options: object) -> tuple[np.ndarray, np.ndarray, float]:
    """(indirect diffuse rgb mean per pixel, world positions (xyz, drawn), voxel size), GL row order: the report's
    leak measure (vbct/report_studies.py) at this file's N and SIZE."""
    return traced_indirect(gpu, scene, structure, model, N, SIZE, **options)


def wall_leak(gpu: Gpu, kind: str, yaw: float, model: str = "directional", structure: str = "dense",
              **options: object) -> float:
    e, pos, voxel = _indirect(gpu, thin_wall(N, kind, yaw), model, structure, **options)
    local = pos[..., :3] @ yaw_matrix(yaw)  # back to the unturned frame
    floor = (pos[..., 3] > 0) & (np.abs(local[..., 1]) < 1e-3) & (np.abs(local[..., 2]) <= 3.0)
    x = local[..., 0]
    lit, far = floor & (x < -2 * voxel) & (x > -3.8), floor & (x > 2 * voxel) & (x < 3.8)
    assert lit.sum() > 300 and far.sum() > 300  # the camera sees both sides' floors
    assert e[lit].mean() > 0.02  # and the lit side does receive indirect light (from the wall and the side wall)
    return float(e[far].mean() / e[lit].mean())


def room_leak(gpu: Gpu, yaw: float, model: str = "directional", structure: str = "dense",
              **options: object) -> float:
    e, pos, _ = _indirect(gpu, sealed_room(yaw), model, structure, **options)
    drawn = pos[..., 3] > 0
    assert drawn.all()  # every pixel sees an interior surface
    return float(e[drawn].mean() / SUNLIT_GROUND)


@pytest.mark.parametrize("yaw", [0.0, 45.0])
@pytest.mark.parametrize("kind", ["slab", "quad"])
def test_thin_wall_keeps_the_far_side_dark(gpu: Gpu, kind: str, yaw: float) -> None:
    leak = wall_leak(gpu, kind, yaw)
    assert leak <= (0.02 if yaw == 0.0 else 0.05), (kind, yaw, leak)


@pytest.mark.parametrize("yaw", [0.0, 45.0])
def test_sealed_room_stays_dark_inside(gpu: Gpu, yaw: float) -> None:
    leak = room_leak(gpu, yaw)
    assert leak <= 0.02, (yaw, leak)


@pytest.mark.parametrize("kind", ["slab", "quad"])
def test_extinction_reading_keeps_the_45_degree_wall_dark(gpu: Gpu, kind: str) -> None:
    """``--face-model extinction`` (common/voxel_faces.glsl face_extinction, each face read ahead of the cone's
    origin along its axis, structures/dense.glsl): measured 2.3 % (slab) / 2.6 % (quad) at 45 degrees; bound the
    issue's 5 %. Axis-aligned it measures 0.02 % / 0.47 % (bound 2 %)."""
    assert wall_leak(gpu, kind, 45.0, face_model="extinction") <= 0.05
    assert wall_leak(gpu, kind, 0.0, face_model="extinction") <= 0.02


@pytest.mark.parametrize("kind", ["slab", "quad"])
def test_projected_faces_keep_the_45_degree_wall_dark(gpu: Gpu, kind: str) -> None:
    """``--face-model projected``: measured 3.1 % (slab) / 3.6 % (quad) at 45 degrees, bound 5 %; 0.16 % / 0.91 %
    axis-aligned, bound 2 %. (Its sealed room, 3.4 % / 3.1 %, misses the 2 % bound: not tested here.)"""
    assert wall_leak(gpu, kind, 45.0, face_model="projected") <= 0.05
    assert wall_leak(gpu, kind, 0.0, face_model="projected") <= 0.02


def test_extinction_reading_keeps_the_sealed_room_dark(gpu: Gpu) -> None:
    """The sealed room with ``--face-model extinction``: measured 1.1 % / 1.5 % (yaw 0 / 45); bound 2 %."""
    assert max(room_leak(gpu, yaw, face_model="extinction") for yaw in (0.0, 45.0)) <= 0.02


def test_isotropic_voxels_leak_through_the_same_quad(gpu: Gpu) -> None:
    """The measure can fail: the thesis's isotropic voxels show the lit side's light on the far side (77 %)."""
    assert wall_leak(gpu, "quad", 0.0, model="isotropic") > 0.3


def _lit_quad() -> Scene:
    """One one-sided quad facing +x (x = 0.05), lit by a sun straight along +x."""
    b = _Builder()
    x0 = 0.05
    b.quad((x0, -1, -1), (x0, 1, -1), (x0, 1, 1), (x0, -1, 1), hint=np.array([1.0, 0.0, 0.0]))
    return Scene(name="lit_quad", materials=[Material("white", (0.8, 0.8, 0.8), roughness=1.0, two_sided=False)],
                 parts=[b.part(0, "quad")], camera=Camera(eye=(3.0, 0.0, 0.0), target=(0.0, 0.0, 0.0)),
                 sun=SunLight((1.0, 0.0, 0.0), intensity=2.0), ambient=(0.0, 0.0, 0.0))


@pytest.mark.parametrize("face_model", ["blend", "mean"])  # extinction stores the blend's faces
def test_face_convention(gpu: Gpu, face_model: str) -> None:
    """Face +x holds the radiance leaving towards +x: a voxel lit on its +x face only is seen by a cone
    travelling -x (at the Lambert value albedo E / pi = 0.509, within 1 %: 8-bit albedo and fp16) and not by one
    travelling +x, nor along z. Opacity, with ``--face-model blend`` (the default): the coverage on all six
    faces, so the lit voxel is opaque to every cone. With ``mean`` it is per face (common/voxel_faces.glsl): the
    lit voxel is opaque (1) to the cone that looks at its light, and, the quad being edge-on to z, transparent
    (0) along z; a cone from behind (+x) is stopped black -- a one-sided quad is not transparent from behind --
    by the lit voxel or by the one behind it, whichever the quad covers (its faces lie in a voxel whose centre
    is in front of it, voxelize.frag face_sums)."""
    s = RenderSettings.create(width=16, height=16, structure="dense", voxels=16, voxel_model="directional",
                              face_model=face_model, terms=("diffuse",))
    with Renderer(_lit_quad(), s, gpu=gpu) as r:
        r.render(0.0)
        st = r.structure
        faces = st.read_faces(0)
        lit = faces[..., :3].mean(axis=-1) > 0
        assert lit[0].sum() >= 64 and not lit[1:].any(), [int(lit[f].sum()) for f in range(6)]  # +x face only
        voxel = np.argwhere(lit[0])[len(np.argwhere(lit[0])) // 2]

        def probe(dx: int, direction: tuple[int, int, int]) -> tuple[np.ndarray, float]:
            centre = st.lattice.origin + (voxel + (dx, 0, 0) + 0.5) * st.voxel_size()
            got = probe_samples(gpu, st, centre[None], np.array([st.voxel_size()]), direction=direction)[0]
            return got[:3] / st.radiance_scale, float(got[3])

        want = 0.8 * 2.0 / np.pi
        if face_model == "blend":
            for direction, expected in (((-1, 0, 0), want), ((1, 0, 0), 0.0), ((0, 0, 1), 0.0), ((0, 0, -1), 0.0)):
                radiance, opacity = probe(0, direction)
                assert abs(opacity - 1.0) < 1e-3, (direction, opacity)
                assert np.allclose(radiance, expected, rtol=0.01, atol=1e-6), (direction, radiance, expected)
            return
        radiance, opacity = probe(0, (-1, 0, 0))
        assert np.allclose(radiance, want, rtol=0.01) and abs(opacity - 1.0) < 1e-3, (radiance, opacity)
        for direction in ((0, 0, 1), (0, 0, -1)):
            radiance, opacity = probe(0, direction)
            assert np.all(radiance == 0.0) and opacity < 1e-3, (direction, radiance, opacity)
        behind = [probe(dx, (1, 0, 0)) for dx in (0, -1)]
        assert all(np.all(rad == 0.0) for rad, _ in behind), behind
        assert max(op for _, op in behind) > 1.0 - 1e-3, behind


def _mip_faces(level0: np.ndarray) -> np.ndarray:
    """NumPy face mips one level up: per face, front to back along its axis (face +x: larger x in front),
    then the mean of the four pairs across. ``level0``: (6, n, n, n, 4) premultiplied."""
    out = []
    for f in range(6):
        axis, positive = f // 2, f % 2 == 0
        lo = np.take(level0[f], np.arange(0, level0.shape[1], 2), axis=axis)
        hi = np.take(level0[f], np.arange(1, level0.shape[1], 2), axis=axis)
        front, back = (hi, lo) if positive else (lo, hi)
        comp = front + (1.0 - front[..., 3:]) * back
        pairs = comp
        for a in range(3):
            if a != axis:
                pairs = 0.5 * (np.take(pairs, np.arange(0, pairs.shape[a], 2), axis=a)
                               + np.take(pairs, np.arange(1, pairs.shape[a], 2), axis=a))
        out.append(pairs)
    return np.stack(out)


def test_face_mips_compose_front_to_back(gpu: Gpu) -> None:
    """Random premultiplied faces (opacity in [0, 1], rgb <= opacity) at level 0: every face's levels 1..3 equal
    the NumPy rule within fp16 rounding (2^-10 relative per stored level, 3 levels: 0.5 % plus 1e-4)."""
    s = RenderSettings.create(width=8, height=8, structure="dense", voxels=16, voxel_model="directional")
    with Renderer(plane(), s, gpu=gpu) as r:
        st = r.structure
        rng = np.random.default_rng(3)
        n = st.n
        a = rng.random((6, n, n, n, 1)) * (rng.random((6, n, n, n, 1)) < 0.4)
        level0 = np.concatenate([rng.random((6, n, n, n, 3)) * a, a], axis=-1).astype(np.float16)
        atlas = np.zeros((3 * n, 2 * n, n, 4), np.float16)
        for f in range(6):
            bx, by = f % 3, f // 3
            atlas[bx * n:(bx + 1) * n, by * n:(by + 1) * n] = level0[f]
        st.radiance.write(np.ascontiguousarray(atlas.transpose(2, 1, 0, 3)).tobytes())
        frame = Frame(time=0.0, camera=st.scene.scene.camera, size=(8, 8))
        frame.resources["voxel_radiance"] = LatticeUpdate((((0, 0, 0), (n,) * 3),))
        assert st.mipmap(frame)
        want = level0.astype(np.float64)
        scale = np.array([st.radiance_scale] * 3 + [1.0])
        for level in range(1, 4):
            want = _mip_faces(want)
            got = st.read_faces(level).astype(np.float64) * scale
            assert np.allclose(got, want, rtol=5e-3, atol=1e-4), (level, float(np.abs(got - want).max()))


def _ao(gpu: Gpu, scene: Scene) -> np.ndarray:
    s = RenderSettings.create(width=SIZE, height=SIZE, structure="dense", voxels=32, voxel_model="directional",
                              shadow_size=256, ao_falloff=0.01, terms=("ao",))
    with Renderer(scene, s, gpu=gpu) as r:
        r.render(0.0)
        ao = _raw(next(p for p in r.passes if p.name == "conetrace").indirect)[..., 3]
    q = SIZE // 4
    return ao[q:-q, q:-q]


def test_directional_ao_open_plane_and_closed_box(gpu: Gpu) -> None:
    """The AO bounds of tests/test_conetrace.py for directional voxels: an open plane is not occluded by itself
    (AO >= 0.95; the first sample, one voxel out, still reads it: < 0.98), and the closed box is opaque from
    inside: a cone that turns opaque leaves at most 0.020 (falloff 0.01), cones reaching the box's edges see
    two walls in one coarse texel and leak more: measured mean 0.043, max 0.126 (Crassin's mips: 0.039, 0.064).
    Bound 0.05 mean, 0.15 max."""
    plane_ao = _ao(gpu, plane())
    assert 0.95 <= plane_ao.min() and plane_ao.max() <= 0.98, (float(plane_ao.min()), float(plane_ao.max()))
    from vbct.scene.builtin import closed_box

    box_ao = _ao(gpu, closed_box())
    assert box_ao.mean() <= 0.05 and box_ao.max() <= 0.15, (float(box_ao.mean()), float(box_ao.max()))


def test_lattice_offset_shifts_the_lattice_against_the_geometry(gpu: Gpu) -> None:
    """``lattice_offset`` (the grid-phase measurement's option, bench/convergence.py) moves the dense lattice by
    -offset voxels (float64: within 1e-12 of the product) and the clipmap's world anchor by -offset finest
    voxels; the geometry then lands elsewhere on the lattice (other voxels are covered)."""
    offset = (0.25, 0.5, -0.75)
    origins, sums = [], []
    for off in ((0.0, 0.0, 0.0), offset):
        s = RenderSettings.create(width=8, height=8, structure="dense", voxels=16, lattice_offset=off)
        with Renderer(plane(), s, gpu=gpu) as r:
            r.render(0.0)
            origins.append(r.structure.lattice.origin.copy())
            voxel = r.structure.voxel_size()
            sums.append(r.structure.read_accumulator(3))  # ACC_WEIGHT: the covered voxels
    assert np.allclose(origins[1] - origins[0], -voxel * np.asarray(offset), rtol=0, atol=1e-12)
    assert not np.array_equal(sums[0], sums[1])
    anchors = []
    for off in ((0.0, 0.0, 0.0), offset):
        s = RenderSettings.create(width=8, height=8, structure="clipmap", voxels=16, levels=2, lattice_offset=off)
        with Renderer(plane(), s, gpu=gpu) as r:
            anchors.append((r.structure.anchor.copy(), r.structure.geometry.voxel0))
    assert np.allclose(anchors[1][0] - anchors[0][0], -anchors[0][1] * np.asarray(offset), rtol=0, atol=1e-12)
