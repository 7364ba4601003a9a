"""The shadow design (vbct/passes/cascades.py, vbct/passes/sun_inject.py, vbct/shadow_regions.py) against the
analytic shadow of a slab over a floor: a floor point is shadowed exactly when the ray from it towards the sun
meets the slab's box (a slab test written here, not the renderer's matrices).

- the camera view's direct term is dark exactly there, and follows the sun when it moves;
- injected voxels outside the camera view are shadowed the same way (the map fits the lattice, not the view);
- the cascades' texel grid is fixed in light space whatever the camera does (no shimmer);
- a moved object publishes old and new boxes and shadow volumes that hold its old and new shadows only.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vbct.gl import Gpu
from vbct.renderer import Renderer, RenderSettings
from vbct.report import read_gbuffer
from vbct.scene.builtin import _Builder
from vbct.scene.model import Animation, Camera, DynamicObject, Keyframe, Material, Scene, SunLight
from vbct.shadow_fit import cascade_splits, fit_cascades, fit_lattice, inject_map_size
from vbct.shadow_regions import invalidation

UP = np.array([0.0, 1.0, 0.0])
SLAB = (np.array([-0.6, 1.4, -0.6]), np.array([0.6, 1.6, 0.6]))
SUN_A = np.array([0.6, 1.0, 0.3]) / np.linalg.norm([0.6, 1.0, 0.3])
SUN_B = np.array([-0.6, 1.0, -0.4]) / np.linalg.norm([-0.6, 1.0, -0.4])
# Pixels within EDGE of the analytic boundary are left out: 3x3 PCF over ~2 texels of the finest cascade
# (512^2 over a ~4 m slice: 8 mm texels) and the 1.5-texel normal offset move the edge by < 4 cm; a 128^2 image
# pixel covers ~8 cm of floor. 0.15 m is two pixels.
EDGE = 0.15


def shadowed(points: np.ndarray, sun: np.ndarray, lo: np.ndarray = SLAB[0], hi: np.ndarray = SLAB[1]) -> np.ndarray:
    """Whether the ray p + t * sun (t > 0) meets the box [lo, hi] (every sun component is non-zero)."""
    t0, t1 = (lo - points) / sun, (hi - points) / sun
    near, far = np.minimum(t0, t1).max(axis=1), np.maximum(t0, t1).min(axis=1)
    return (near <= far) & (far > 0)


def away_from_edge(points: np.ndarray, sun: np.ndarray, lo: np.ndarray = SLAB[0],
                   hi: np.ndarray = SLAB[1], edge: float = EDGE) -> np.ndarray:
    """Points whose analytic shadow state is the same ``edge`` away in all 8 floor directions."""
    ref = shadowed(points, sun, lo, hi)
    same = np.ones(len(points), bool)
    for a in np.linspace(0, 2 * np.pi, 8, endpoint=False):
        same &= shadowed(points + edge * np.array([np.cos(a), 0.0, np.sin(a)]), sun, lo, hi) == ref
    return same


def slab_scene(camera: Camera, moving: bool = False) -> Scene:
    floor, slab = _Builder(), _Builder()
    floor.quad((-4, 0, -4), (4, 0, -4), (4, 0, 4), (-4, 0, 4), hint=UP, max_edge=1.0)
    slab.box(SLAB[0], SLAB[1])
    mats = [Material("white", (0.8, 0.8, 0.8), roughness=1.0, specular=0.0)]
    parts, dynamic = [floor.part(0, "floor")], []
    if moving:  # the slab moves 1.5 m along x between t = 0 and t = 1
        keys = [Keyframe(0.0), Keyframe(1.0, translation=(1.5, 0.0, 0.0))]
        dynamic = [DynamicObject("slab", [slab.part(0, "slab")], Animation(keys, loop=False))]
    else:
        parts.append(slab.part(0, "slab"))
    return Scene(name="slab", materials=mats, parts=parts, dynamic_objects=dynamic, camera=camera,
                 sun=SunLight(tuple(SUN_A), intensity=3.0))


TOP = Camera(eye=(0.0, 9.0, 3.0), target=(0.0, 0.0, 0.0), fov_y_deg=50.0, near=0.05, far=50.0)


def floor_direct(r: Renderer, time: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Direct term and world position of the floor pixels (y ~ 0)."""
    img = r.render(time).hdr.astype(np.float64).mean(axis=-1)
    raw = read_gbuffer(r, "g_position").reshape(-1, 4).astype(np.float64)
    pos = raw[:, :3]
    floor = (raw[:, 3] > 0) & (np.abs(pos[:, 1]) < 1e-3) & (np.abs(pos[:, 0]) < 3.9) & (np.abs(pos[:, 2]) < 3.9)
    return img.reshape(-1)[floor], pos[floor]


def check_shadow(value: np.ndarray, pos: np.ndarray, sun: np.ndarray) -> np.ndarray:
    """Dark (< 0.5 of the lit level) pixels match the analytic shadow away from its edge; returns the dark mask."""
    lit_level = float(np.median(value[~shadowed(pos, sun)]))
    # the lit floor is Lambert under the sun: albedo / pi * E * cos; 1 % covers the fp16 G-buffer albedo (8 bit)
    want = 0.8 / np.pi * 3.0 * float(sun[1])
    assert abs(lit_level / want - 1.0) < 0.01, (lit_level, want)
    dark = value < 0.5 * lit_level
    keep = away_from_edge(pos, sun)
    wrong = np.mean(dark[keep] != shadowed(pos[keep], sun))
    assert wrong == 0.0, f"{wrong:.2%} of the floor pixels away from the edge disagree with the analytic shadow"
    assert shadowed(pos[keep], sun).sum() > 50  # the shadow is in view, not a vacuous pass
    return dark


def test_direct_shadow_follows_the_sun(gpu: Gpu) -> None:
    scene = slab_scene(TOP)
    s = RenderSettings.create(width=128, height=128, shadow_size=512, terms=("direct",), view="direct")
    with Renderer(scene, s, gpu=gpu) as r:
        value, pos = floor_direct(r)
        dark_a = check_shadow(value, pos, SUN_A)
        scene.sun = dataclasses.replace(scene.sun, direction=tuple(SUN_B))  # the motion pass sees the change
        value_b, pos_b = floor_direct(r)
        dark_b = check_shadow(value_b, pos_b, SUN_B)
        # the shadow's centroid moved where the analytic one did, within a pixel (8 cm)
        moved = pos_b[dark_b].mean(axis=0) - pos[dark_a].mean(axis=0)
        want = pos_b[shadowed(pos_b, SUN_B)].mean(axis=0) - pos[shadowed(pos, SUN_A)].mean(axis=0)
        assert np.linalg.norm(moved - want) < 0.08, (moved, want)
        assert np.linalg.norm(want) > 1.0


def test_injected_voxels_outside_the_view_are_shadowed(gpu: Gpu) -> None:
    """The camera looks away from the slab; the voxels of its shadow are still dark, the lit floor bright."""
    cam = Camera(eye=(3.0, 1.0, 3.0), target=(4.0, 0.5, 4.0), fov_y_deg=40.0, near=0.05, far=50.0)
    scene = slab_scene(cam)
    s = RenderSettings.create("dense", width=32, height=32, voxels=64, shadow_size=256, terms=("direct", "diffuse"))
    with Renderer(scene, s, gpu=gpu) as r:
        r.render(0.0)
        stats = r.resource("shadow_maps").injection.stats()
        assert stats and all(m["texels_per_voxel"] >= 2.0 for m in stats), stats
        lat = r.structure.lattice
        level = r.structure.read_level(0).astype(np.float64)
    n = level.shape[0]
    idx = np.stack(np.meshgrid(*(np.arange(n),) * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    centres = lat.origin + (idx + 0.5) * lat.voxel_size  # read_level is [x, y, z]
    rad = level.reshape(-1, 4)
    floor = (rad[:, 3] > 0.5) & (np.abs(centres[:, 1]) < lat.voxel_size) & (np.abs(centres[:, 0]) < 3.5) & \
        (np.abs(centres[:, 2]) < 3.5)
    p = centres[floor]
    # A voxel spans a voxel and is looked up a voxel along its normal: 2 voxels of edge.
    keep = away_from_edge(p, SUN_A, edge=2.0 * lat.voxel_size)
    shade = shadowed(p, SUN_A) & keep
    lit = ~shadowed(p, SUN_A) & keep
    forward = np.array(cam.target) - np.array(cam.eye)
    assert np.all((p[shade] - np.array(cam.eye)) @ forward < 0)  # behind the camera: outside the view
    y = rad[floor][:, :3].mean(axis=1)
    assert shade.sum() > 20 and lit.sum() > 20
    # a shadowed floor voxel is lit by nothing but the sun's leak: < 2 % of the lit voxels' radiance
    assert y[shade].max() < 0.02 * np.median(y[lit]), (y[shade].max(), np.median(y[lit]))


def test_cascade_texel_grid_is_fixed_in_light_space() -> None:
    """Whatever the pose, each cascade has the same texel size and its texel corners at the same light-space
    positions (mod one texel): a moving or turning camera moves the map by whole texels."""
    rng = np.random.default_rng(3)
    lo, hi = np.array([-10.0, 0.0, -10.0]), np.array([10.0, 5.0, 10.0])
    splits = cascade_splits(0.1, 30.0, 4)
    assert splits[0] == 0.1 and splits[-1] == 30.0 and bool(np.all(np.diff(splits) > 0))
    phases, texels = [], []
    for _ in range(20):
        eye = rng.uniform(-5, 5, 3)
        fwd = rng.normal(size=3)
        fits = fit_cascades(SUN_A, eye, fwd / np.linalg.norm(fwd), 60.0, 16 / 9, splits, 1024, lo, hi)
        texels.append([f.texel_world for f in fits])
        # texture x of the world origin, in texels: its fractional part is the grid's phase
        phases.append([((f.view_proj @ [0, 0, 0, 1.0])[:2] * 0.5 + 0.5) * f.size % 1.0 for f in fits])
    assert np.ptp(np.array(texels), axis=0).max() == 0.0
    ph = np.array(phases)
    d = np.abs(ph - ph[0])
    assert np.minimum(d, 1 - d).max() < 1e-6


def test_injection_map_size_follows_the_lattice() -> None:
    """>= 2 texels per voxel over the lattice diagonal (any sun direction), rounded to 16, capped."""
    d = 128 * np.sqrt(3)  # the diagonal of 128^3 voxels, in voxels
    size = inject_map_size(0.1, (128, 128, 128), 2.0, 16384)
    assert size >= 2 * d + 2 and size % 16 == 0 and size - 2 * d < 18
    assert inject_map_size(0.1, (128, 128, 128), 4.0, 16384) >= 4 * d + 2
    # past the soft cap of 2048^2 only the floor of 2 texels per voxel is kept
    assert inject_map_size(0.1, (512, 512, 512), 4.0, 16384) == 2048 >= 2 * 512 * np.sqrt(3) + 2
    assert inject_map_size(0.1, (1024, 1024, 1024), 4.0, 16384) >= 2 * 1024 * np.sqrt(3) + 2
    assert inject_map_size(0.1, (8192, 8192, 8192), 2.0, 16384) == 16384  # capped (warned by the caller)


def test_a_moved_object_invalidates_its_old_and_new_shadows(gpu: Gpu) -> None:
    scene = slab_scene(TOP, moving=True)
    s = RenderSettings.create(width=32, height=32, shadow_size=256, terms=("direct",))
    with Renderer(scene, s, gpu=gpu) as r:
        r.render(0.0)
        assert r.resource("shadow_invalidation").everything  # the first frame: all of it
        r.render(1.0)
        inv = r.resource("shadow_invalidation")
        r.render(1.0)
        assert not r.resource("shadow_invalidation")  # nothing moved
    assert not inv.everything and len(inv.boxes) == 2
    g = np.stack(np.meshgrid(np.linspace(-3.9, 3.9, 80), [0.0], np.linspace(-3.9, 3.9, 80)), -1).reshape(-1, 3)
    shift = np.array([1.5, 0.0, 0.0])
    old, new = shadowed(g, SUN_A), shadowed(g, SUN_A, SLAB[0] + shift, SLAB[1] + shift)
    got = inv.contains(g)
    assert got[old | new].all()  # every floor point either shadow touches
    # and little else: the sun volume is the light-space box of the slab, so it may overhang the exact shadow
    assert got.sum() < 1.6 * (old | new).sum(), (got.sum(), (old | new).sum())
    for lo, hi in inv.bounds:
        assert np.all(lo >= scene.bounds()[0] - 1e-9) and np.all(hi <= scene.bounds()[1] + 1e-9)


def test_point_light_volume_is_the_frustum_through_the_box() -> None:
    scene = (np.array([-5.0, 0.0, -5.0]), np.array([5.0, 5.0, 5.0]))
    light = np.array([0.0, 4.0, 0.0])
    inv = invalidation([(np.array([-0.5, 2.0, -0.5]), np.array([0.5, 2.5, 0.5]))], None, [light], scene)
    # floor point below the box along the light's rays: scale 4 / 2 from the light -> |x| <= 0.5 * 4/1.5...
    inside = np.array([[0.0, 0.0, 0.0], [0.9, 0.0, 0.0]])
    outside = np.array([[2.0, 0.0, 0.0], [0.0, 4.5, 0.0]])
    assert inv.contains(inside).all() and not inv.contains(outside).any()


@pytest.mark.parametrize("cascades", [1, 4])
def test_cascade_memory_is_accounted(gpu: Gpu, cascades: int) -> None:
    s = RenderSettings.create(width=32, height=32, shadow_size=128, shadow_cascades=cascades, terms=("direct",))
    with Renderer(slab_scene(TOP), s, gpu=gpu) as r:
        r.render(0.0)
        atlas = [e.bytes for k, e in gpu.memory.entries.items() if k[1:] == ("shadow", "sun_cascades")]
    cols = min(cascades, 2)
    assert atlas == [cols * 128 * (-(-cascades // cols)) * 128 * 4]
    assert not [k for k in gpu.memory.entries if k[1:] == ("shadow", "sun_cascades")]  # released with the renderer


def test_injection_maps_live_with_the_passes(gpu: Gpu) -> None:
    """A map made while the structure injects belongs to the ShadowPass: rebuilding the passes (a setting that
    needs new resources) frees it and makes it again, and rebuilding the structure does not free it under us."""
    s = RenderSettings.create("dense", width=16, height=16, voxels=16, shadow_size=64, terms=("direct", "diffuse"))

    def maps() -> list[tuple[str, str, str]]:
        return [k for k in gpu.memory.entries if k[1] == "shadow" and k[2].startswith("inject_sun")]

    with Renderer(slab_scene(TOP), s, gpu=gpu) as r:
        r.render(0.0)
        assert len(maps()) == 2 and all(k[0].endswith("/passes") for k in maps())  # texture + framebuffer
        r.configure(shadow_cascades=2)  # new passes, same structure
        r.render(0.0)
        assert len(maps()) == 2
        r.configure(voxels=32)  # new structure, new passes
        r.render(0.0)
        assert len(maps()) == 2
    assert not maps()


def test_injection_map_capped_by_the_memory_budget(gpu: Gpu, caplog: pytest.LogCaptureFixture) -> None:
    """With room for only a 256^2 map left in the budget, the map is 256^2, says so in one warning, and reports
    the texels per voxel it has (fewer than asked for)."""
    kw = dict(width=16, height=16, voxels=32, shadow_size=64, terms=("direct", "diffuse"))
    with Renderer(slab_scene(TOP), RenderSettings.create("dense", **kw), gpu=gpu) as r:
        r.render(0.0)
        total = gpu.memory.total_bytes()
        full = r.resource("shadow_maps").injection.stats()[0]
    assert full["size"] == 448  # 8 texels per voxel over 32^3's diagonal, + the PCF margin, rounded to 16
    budget = total - full["size"] ** 2 * 8 + 256 ** 2 * 8  # two layers (static, working) of 4-byte texels
    with caplog.at_level("WARNING", logger="vbct"), \
            Renderer(slab_scene(TOP), RenderSettings.create("dense", memory_budget=budget, **kw), gpu=gpu) as r:
        r.render(0.0)
        capped = r.resource("shadow_maps").injection.stats()[0]
    assert capped["size"] == 256 and capped["texels_per_voxel"] < full["texels_per_voxel"] * 0.6
    assert any("capped at 256^2" in m for m in caplog.messages)


def test_flat_scene_facing_the_sun_gets_a_depth_range() -> None:
    """A ground plane under a zenith sun has no extent along the sun: the fit still has near < far (padded by a
    fraction of the scene's size), and the plane maps inside the depth range, not onto a clip plane."""
    lo, hi = np.array([-5.0, 0.0, -5.0]), np.array([5.0, 0.0, 5.0])
    fit = fit_lattice(np.array([0.0, 1.0, 0.0]), lo, hi, 256, lo, hi)
    m = fit.texture_matrix
    assert np.isfinite(m).all()
    depth = (m @ np.array([1.0, 0.0, -2.0, 1.0]))[2]
    assert 0.0 < depth < 1.0, depth
