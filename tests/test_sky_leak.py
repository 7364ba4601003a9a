"""The directional-voxels sealed room (tests/leak_scenes.py: 2 cm walls and roof, 4 x 3 x 4 m, on a 20 m ground)
with the sky on (issue 13 item 1: "Re-run the directional-voxels issue's leak tests with the sky on; any
opacity a wall loses now shows inside as sky light"). Sky only (constant L = 1, no sun, no ambient), so the
measure needs no sun-to-sky ratio: the mean traced diffuse output (E / pi: the sky through the cones plus the
voxels' light) over every pixel of the camera inside, over the open ground's (exactly L: an unoccluded white
floor traces 1.000 L, tests/test_sky_reference.py). The reference is 0; the bound is issue 11's 2 %.

Where the light comes in (dense 64^3, yaw 0, L = 1; bench/results/sky_leak.md has every row and the probe):
the voxels hold almost none of it (0.018 L: the sky injection is shadowed, tests/test_sky.py); the cones' own
sky visibility is 0.108 L. The voxels are closed at level 0 (test_room_is_closed_at_level_0: no empty voxel
path, not even a diagonal one, joins the inside to the outside), so the opacity is lost in how a cone reads
them: coarse levels (cones limited to level 0: 0.061), the trilinear filter of opacity (a sheet one texel
thick, read between texel centres, sums to an optical depth of ~2, not infinity; level 0 read at texel
centres: 0.014) and the cone's first sample one voxel past its offset origin, which skips a wall when the
pixel lies in the wall's voxel (first sample at the origin: 0.000). At 128^3 the same rows read 0.154, 0.064,
0.0005, 0.000. None of the three is a tolerance to tune; each is a change to the one tracer or the face model
(and reading level 0 at texel centres or starting at the origin break other measures: the open floor's sky
drops to 0.58 L at a half-voxel lattice phase with the first sample at the origin), so the room misses 2 % on
every structure today: strict xfails with the measured values.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from leak_scenes import clipmap_extent_holding, room_bounds, sealed_room
from scipy import ndimage
from sky_scenes import open_floor

from vbct.passes.sky_inject import sky_directions, sky_volumes
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import _Builder
from vbct.scene.model import Animation, DynamicObject, Keyframe, Scene
from vbct.scene.sky import Sky
from vbct.shadow_regions import sun_volume
from vbct.structures.probe import probe_samples

SKY = Sky.constant((1.0, 1.0, 1.0))
BOUND = 0.02  # issue 11 item 5: <= 2 % of the sunlit (here: sky-lit) open ground

# Measured (L = 1, 48 x 48, preset reference), (structure, N, yaw) -> (cones' sky, all: sky + voxels' light)
MEASURED = {
    ("dense", 64, 0.0): (0.108, 0.126), ("dense", 64, 45.0): (0.051, 0.110),
    ("dense", 128, 0.0): (0.154, 0.177), ("dense", 128, 45.0): (0.096, 0.121),
    ("svo", 64, 0.0): (0.143, 0.163), ("svo", 64, 45.0): (0.073, 0.134),
    ("svo", 128, 0.0): (0.216, 0.238), ("svo", 128, 45.0): (0.142, 0.167),
    ("clipmap", 64, 0.0): (0.125, 0.142), ("clipmap", 64, 45.0): (0.120, 0.146),
}  # clipmap 128^3 (not run here: ~40 s a frame): 0.210 / 0.230 (yaw 0), 0.174 / 0.207 (45): sky_leak.md


def sky_room(yaw: float) -> Scene:
    return dataclasses.replace(sealed_room(yaw), sun=None, sky=SKY)


def _settings(structure: str, n: int, yaw: float, terms: tuple[str, ...]) -> RenderSettings:
    extra: dict[str, object] = {}
    if structure == "clipmap":  # its finest level holds the room (tests/test_clipmap_directional.py)
        extra["clipmap_extent"] = clipmap_extent_holding(sealed_room(yaw), *room_bounds(yaw), n)
    return RenderSettings.create(width=48, height=48, structure=structure, voxels=n, terms=terms,
                                 preset="reference", **extra)


def interior_light(structure: str, n: int, yaw: float, terms: tuple[str, ...]) -> float:
    """Mean traced diffuse output over the camera's pixels, all on interior surfaces. ``terms`` ("ao",): the
    sky through the cones alone; ("diffuse",): that plus the voxels' light."""
    with Renderer(sky_room(yaw), _settings(structure, n, yaw, terms)) as r:
        r.render()
        tex = r.pass_named("conetrace").indirect
        w, h = tex.size
        e = np.frombuffer(tex.read(), np.float32).reshape(h, w, 4)[..., :3].mean(axis=-1)
        drawn = r.pass_named("gbuffer").gbuffer.world_positions()[..., 3] > 0
    assert drawn.all()  # every pixel sees an interior surface
    return float(e.mean()) / SKY.zenith[0]


def _cases() -> list[object]:
    cases = []
    for (structure, n, yaw), (cones, total) in MEASURED.items():
        miss = pytest.mark.xfail(strict=True, reason=f"measured {total:.3f} L inside ({cones:.3f} L of it the "
                                 f"cones' own sky), bound {BOUND}: module docstring")
        cases.append(pytest.param(structure, n, yaw, marks=[miss] if total > BOUND else [],
                                  id=f"{structure}-{n}-{yaw:g}"))
    return cases


@pytest.mark.parametrize(("structure", "n", "yaw"), _cases())
def test_sealed_room_stays_dark_with_the_sky_on(structure: str, n: int, yaw: float) -> None:
    assert interior_light(structure, n, yaw, ("diffuse",)) <= BOUND


def _level0_opacity(n: int, yaw: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The dense directional grid's level-0 opacity per voxel ([z, y, x], the largest of its six faces'), its
    lattice origin and voxel size."""
    with Renderer(sky_room(yaw), _settings("dense", n, yaw, ("diffuse",))) as r:
        r.render()
        st = r.structure
        tex = st.radiance  # the face atlas, 3N x 2N x N (shaders/common/voxel_faces.glsl)
        atlas = np.frombuffer(tex.read(), np.float16).reshape(n, 2 * n, 3 * n, 4)[..., 3].astype(np.float32)
        origin, voxel = np.asarray(st.lattice.origin, np.float64), float(st.voxel_size())
    faces = [atlas[:, (f // 3) * n:(f // 3 + 1) * n, (f % 3) * n:(f % 3 + 1) * n] for f in range(6)]
    return np.max(faces, axis=0), origin, voxel


@pytest.mark.parametrize("n", [64, 128])
@pytest.mark.parametrize("yaw", [0.0, 45.0])
def test_room_is_closed_at_level_0(n: int, yaw: float) -> None:
    """Conservative coverage closes the room: the voxels not fully opaque (opacity < 1) that are joined to the
    room's centre voxel, through faces, edges or corners (26-connected: a trilinear sample can pass a diagonal
    gap), stay inside the room's box and are at least 8 across (issue 11: >= 8 voxels inside at 64^3). So
    the sky the cones see inside is lost in how they read the voxels, not in the voxels."""
    opacity, origin, voxel = _level0_opacity(n, yaw)
    labels, _ = ndimage.label(opacity < 1.0, structure=np.ones((3, 3, 3), bool))
    x, y, z = np.floor((np.array([0.0, 1.5, 0.0]) - origin) / voxel).astype(int)  # the centre (yaw-free)
    assert opacity[z, y, x] < 1.0
    inside = labels == labels[z, y, x]
    zs, ys, xs = np.nonzero(inside)
    lo, hi = room_bounds(yaw)
    world_lo = origin + voxel * np.array([xs.min(), ys.min(), zs.min()])
    world_hi = origin + voxel * (np.array([xs.max(), ys.max(), zs.max()]) + 1.0)
    assert np.all(world_lo >= lo - voxel) and np.all(world_hi <= hi + voxel), (world_lo, world_hi)
    assert min(xs.max() - xs.min(), zs.max() - zs.min()) + 1 >= 8


def _roofed_floor(dynamic: bool) -> Scene:
    """The open floor (tests/sky_scenes.py) under a 3 x 3 m slab 0.2 m thick, 1 m up: a static part, or a moving
    object that has arrived there at t = 1 (from 3.5 m aside at t = 0)."""
    base = open_floor(SKY)
    b = _Builder()
    if not dynamic:
        b.box((-1.5, 0.9, -1.5), (1.5, 1.1, 1.5))
        return dataclasses.replace(base, parts=[*base.parts, b.part(0, "roof")])
    b.box((-1.5, -0.1, -1.5), (1.5, 0.1, 1.5))
    keys = [Keyframe(0.0, (-3.5, 1.0, 0.0)), Keyframe(1.0, (0.0, 1.0, 0.0))]
    return dataclasses.replace(base, dynamic_objects=[DynamicObject("roof", [b.part(0, "roof")],
                                                                    Animation(keys, loop=False))])


def _floor_radiance_under_the_roof(dynamic: bool) -> float:
    """The voxels' radiance of the floor under the roof's middle (x = -1, 0, 1 m), read looking down (its +y
    faces), after the frames at t = 0 and t = 1."""
    s = RenderSettings.create(width=32, height=32, structure="dense", voxels=64, terms=("diffuse",),
                              preset="reference")
    with Renderer(_roofed_floor(dynamic), s) as r:
        r.render(0.0)
        r.render(1.0)
        st = r.structure
        voxel = st.voxel_size()
        points = np.array([[x, 0.5 * voxel, 0.0] for x in (-1.0, 0.0, 1.0)])
        got = probe_samples(r.gpu, st, points, np.full(len(points), voxel), direction=(0.0, -1.0, 0.0))
        return float((got[:, :3].mean(axis=1) / got[:, 3]).mean() / st.radiance_scale)


def test_a_mover_shadows_the_sky_injection() -> None:
    """A moved object must shadow the sky it hides from the voxels in its region: the floor under a roof that
    moved there holds the radiance it holds under the same roof built static. Measured 0.1775 both (equal to
    fp32); the open floor holds 0.800 (albedo 0.8 x L), and so did the floor under the moved roof while the sky
    maps held the static geometry only. Bound 0.04, 5 % of the open floor's: the same geometry in the same
    place, drawn by the same maps, may differ only by the mover's own voxels' rasterization."""
    assert abs(_floor_radiance_under_the_roof(True) - _floor_radiance_under_the_roof(False)) <= 0.04


@pytest.mark.parametrize("offset", [(1.0, 0.0, 0.0), (3.0, 2.0, -4.0), (-9.0, 7.0, 9.0)])
def test_sky_volumes_are_the_union_of_the_directions_sun_volumes(offset: tuple[float, float, float]) -> None:
    """vbct.passes.sky_inject.SkyVolumes (its direction table skips most points) contains exactly the points the
    K SunVolumes of the same box contain (the region re-injected when the box moves): over the scene and near
    the box, where every point is a candidate."""
    scene = (np.array([-10.0, 0.0, -10.0]), np.array([10.0, 8.0, 10.0]))
    lo, hi = np.array([-0.35, 0.0, -0.35]) + offset, np.array([0.35, 0.7, 0.35]) + offset
    rng = np.random.default_rng(1)
    points = np.concatenate([rng.uniform(*scene, size=(60_000, 3)), rng.uniform(lo - 1.0, hi + 1.0, size=(20_000, 3))])
    want = np.zeros(len(points), bool)
    for d in sky_directions():
        want |= sun_volume(d, lo, hi, scene)[0].contains(points)
    got = sky_volumes(lo, hi, scene)[0].contains(points)
    assert want.sum() > 1000 and (~want).sum() > 1000  # both sides are tested
    assert np.array_equal(got, want), int((got != want).sum())
