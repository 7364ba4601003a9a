"""Cached static shadow layers (vbct/shadow_cache.py) and the cascades' fit keeping (vbct/cascade_keeper.py), on
real GL with the moving slab of tests/test_shadows.py:

- after objects move, the cached map (static layer copied, movers drawn over it) equals a full redraw of the
  same fits bit for bit, for the cascade atlas and the injection map;
- a mover's shadow follows it (the analytic shadow of the moved slab), in both shadow modes;
- the draw counters: only the dynamic objects are drawn when only they move, nothing on a still frame, every
  static layer on a sun change;
- cached cascades keep their fits while the camera stays inside their margin, refit one a frame after a jump,
  and the image stays the analytic shadow throughout.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_shadows import SLAB, SUN_A, SUN_B, TOP, away_from_edge, floor_direct, shadowed, slab_scene

from vbct.cascade_keeper import CascadeKeeper
from vbct.gl import Gpu
from vbct.passes.shadow_draw import region_crop
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.model import PointLight
from vbct.scene_chunks import ClipVolume
from vbct.shadow_cache import CachedDepth, DepthTile, footprint
from vbct.shadow_fit import cascade_spheres, cascade_splits, covers
from vbct.structures.lattice import box_corners
from vbct.transforms import translation

SHIFT = np.array([1.5, 0.0, 0.0])  # where the slab of slab_scene(moving=True) is at t = 1


def _depth(texture: object) -> np.ndarray:
    w, h = texture.size  # type: ignore[attr-defined]
    return np.frombuffer(texture.read(), np.float32).reshape(h, w)  # type: ignore[attr-defined]


def _full_redraw(gpu: Gpu, drawer: object, cache: CachedDepth, tiles: list[DepthTile], time: float) -> np.ndarray:
    """The map drawn the uncached way: cleared, then static and dynamic geometry per tile into one texture."""
    with gpu.memory.subscope("test_full_redraw"):
        tex = gpu.memory.depth_texture("test", "full", cache.size)
        fbo = gpu.memory.framebuffer("test", depth=tex)
        fbo.clear(depth=1.0)
        drawer.begin()  # type: ignore[attr-defined]
        for t in tiles:
            drawer.draw(fbo, t.view_proj, t.origin, time, viewport=t.viewport, clear=False)  # type: ignore[attr-defined]
        drawer.end()  # type: ignore[attr-defined]
        out = _depth(tex).copy()
        gpu.memory.release_namespace()
    return out


def _cascade_tiles(r: Renderer) -> list[DepthTile]:
    p = r.pass_named("cascades")
    return [DepthTile(f.view_proj, p.origins[i], (i % p.cols * p.size, i // p.cols * p.size, p.size, p.size))
            for i, f in enumerate(p.fits)]


@pytest.mark.parametrize("mode", ["exact", "cached"])
def test_cached_maps_equal_a_full_redraw_after_objects_move(gpu: Gpu, mode: str) -> None:
    s = RenderSettings.create("dense", width=32, height=32, voxels=16, shadow_size=128, terms=("direct", "diffuse"),
                              shadow_mode=mode)
    with Renderer(slab_scene(TOP, moving=True), s, gpu=gpu) as r:
        for t in (0.0, 0.5, 1.0):  # the slab leaves its first footprint entirely by t = 1
            r.render(t)
        cascades = r.pass_named("cascades")
        got = _depth(cascades.cache.texture)
        assert np.array_equal(got, _full_redraw(gpu, cascades.drawer, cascades.cache, _cascade_tiles(r), 1.0))
        static = _depth(cascades.cache.static)
        assert (got < static).sum() > 100  # the slab is in the working layer, not in the static one
        inj = r.resource("shadow_maps").injection
        (m,) = inj.maps.values()
        tile = DepthTile(m.fit.view_proj, (m.box[0] + m.box[1]) / 2, (0, 0, m.fit.size, m.fit.size))
        got = _depth(m.cache.texture)
        assert np.array_equal(got, _full_redraw(gpu, inj.drawer, m.cache, [tile], 1.0))
        assert (got < _depth(m.cache.static)).sum() > 100


def test_point_light_atlas_equals_a_full_redraw_after_objects_move(gpu: Gpu) -> None:
    """The point light's 6-face atlas caches the same way (perspective faces: a box reaching behind a face's eye
    restores that whole face)."""
    scene = dataclasses.replace(slab_scene(TOP, moving=True), point_lights=[PointLight((0.3, 3.0, 0.2),
                                                                                      intensity=5.0)])
    s = RenderSettings.create(width=32, height=32, shadow_size=64, point_shadow_size=64, terms=("direct",))
    with Renderer(scene, s, gpu=gpu) as r:
        for t in (0.0, 0.5, 1.0):
            r.render(t)
        p = r.pass_named("shadow")
        cache, light = p.point_caches[0], np.asarray(scene.point_lights[0].position, np.float64)
        n = p.point_size
        tiles = [DepthTile(vp @ translation(-light), light, ((f % 3) * n, (f // 3) * n, n, n))
                 for f, vp in enumerate(p.point_face_rotations[0]) if vp is not None]
        got = _depth(cache.texture)
        assert np.array_equal(got, _full_redraw(gpu, p.drawer, cache, tiles, 1.0))
        assert (got < _depth(cache.static)).sum() > 100


AREA_QUAD = ((0.8, 3.0, -0.4), (0.8, 3.0, 0.6), (-0.2, 3.0, 0.6), (-0.2, 3.0, -0.4))  # faces down


def test_area_light_atlas_equals_a_full_redraw_after_objects_move(gpu: Gpu) -> None:
    """The area light's 16 sample cubes (one atlas, vbct/passes/area_shadow.py) cache the same way: after the slab
    moved twice the working layer is what clearing it and drawing every sample's faces gives, and only the
    slab was drawn again (static geometry once, on the first frame)."""
    light = PointLight((0.3, 3.0, 0.1), intensity=5.0, profile="area", axis=(0.0, -1.0, 0.0), area_quad=AREA_QUAD,
                       area_radiance=(5.0, 5.0, 5.0))
    scene = dataclasses.replace(slab_scene(TOP, moving=True), sun=None, point_lights=[light])
    s = RenderSettings.create(width=32, height=32, shadow_size=64, area_shadow_size=32, terms=("direct",))
    with Renderer(scene, s, gpu=gpu) as r:
        p = r.pass_named("shadow")
        r.render(0.0)
        static_draws = p.drawer.counts["static_draws"]
        assert static_draws == p.area.face_count == 16 * 5  # each sample's cube but the face behind the light
        for t in (0.5, 1.0):
            r.render(t)
        assert p.drawer.counts["static_draws"] == static_draws  # the movers only
        got = _depth(p.area.cache.texture)
        assert np.array_equal(got, _full_redraw(gpu, p.drawer, p.area.cache, p.area.tiles(), 1.0))
        assert (got < _depth(p.area.cache.static)).sum() > 100


def test_counters_static_geometry_is_drawn_only_when_its_fit_or_the_sun_changes(gpu: Gpu) -> None:
    s = RenderSettings.create("dense", width=32, height=32, voxels=16, shadow_size=128, terms=("direct", "diffuse"))
    scene = slab_scene(TOP, moving=True)
    with Renderer(scene, s, gpu=gpu) as r:
        cascades, shadows = r.pass_named("cascades").drawer, r.pass_named("shadow").drawer

        def frame(t: float) -> tuple[dict[str, int], dict[str, int]]:
            a, b = dict(cascades.counts), dict(shadows.counts)
            r.render(t)
            return ({k: v - a[k] for k, v in cascades.counts.items()},
                    {k: v - b[k] for k, v in shadows.counts.items()})

        first_c, first_s = frame(0.0)
        assert first_c["static_draws"] == 4 and first_s["static_draws"] == 1  # every cascade, the injection map
        moved_c, moved_s = frame(0.5)  # only the slab moved
        assert moved_c["static_draws"] == 0 and moved_s["static_draws"] == 0
        assert moved_c["dynamic_draws"] >= 1 and moved_s["dynamic_draws"] == 1
        assert moved_c["dynamic_triangles"] == 12 * moved_c["dynamic_draws"]  # the slab's box, nothing else
        still_c, still_s = frame(0.5)  # nothing moved: nothing drawn
        assert not any(still_c.values()) and not any(still_s.values())
        fits = [f.view_proj for f in r.pass_named("cascades").fits]
        scene.sun = dataclasses.replace(scene.sun, direction=tuple(SUN_B))
        sun_c, sun_s = frame(0.5)  # the sun turned: every static layer, refitted
        assert sun_c["static_draws"] == 4 and sun_s["static_draws"] == 1
        assert not any(np.array_equal(a, f.view_proj) for a, f in zip(fits, r.pass_named("cascades").fits,
                                                                         strict=True))


def _check_floor(value: np.ndarray, pos: np.ndarray, sun: np.ndarray, shift: np.ndarray) -> None:
    """Dark floor pixels are the analytic shadow of the slab moved by ``shift``, away from its edge."""
    lo, hi = SLAB[0] + shift, SLAB[1] + shift
    lit = float(np.median(value[~shadowed(pos, sun, lo, hi)]))
    dark = value < 0.5 * lit
    keep = away_from_edge(pos, sun, lo, hi)
    assert shadowed(pos[keep], sun, lo, hi).sum() > 50  # the shadow is in view
    assert np.mean(dark[keep] != shadowed(pos[keep], sun, lo, hi)) == 0.0


@pytest.mark.parametrize("mode", ["exact", "cached"])
def test_a_movers_shadow_follows_it(gpu: Gpu, mode: str) -> None:
    s = RenderSettings.create(width=128, height=128, shadow_size=512, terms=("direct",), view="direct",
                              shadow_mode=mode)
    with Renderer(slab_scene(TOP, moving=True), s, gpu=gpu) as r:
        for t in (0.0, 0.5, 1.0):
            value, pos = floor_direct(r, t)
            _check_floor(value, pos, SUN_A, SHIFT * t)


def test_cached_cascades_follow_a_moving_camera(gpu: Gpu) -> None:
    """Small camera steps keep every cascade; a jump refits one cascade a frame (besides the last) until all hold
    their slices again; the shadow is right in every frame (pixels fall through to a cascade that holds them)."""
    s = RenderSettings.create(width=128, height=128, shadow_size=512, terms=("direct",), view="direct",
                              shadow_mode="cached")
    scene = slab_scene(TOP)
    with Renderer(scene, s, gpu=gpu) as r:
        p = r.pass_named("cascades")
        r.render(0.0)
        for dx in (0.01, 0.02, 0.03):  # 1-3 cm: inside every cascade's margin
            scene.camera = dataclasses.replace(TOP, eye=(dx, 9.0, 3.0), target=(dx, 0.0, 0.0))
            before = p.drawer.counts["static_draws"]
            r.render(0.0)
            assert p.drawer.counts["static_draws"] == before
        redrawn = []
        scene.camera = dataclasses.replace(TOP, eye=(1.2, 9.0, 3.0), target=(1.2, 0.0, 0.0))
        for _ in range(5):  # a 1.2 m jump, then still frames
            value, pos = floor_direct(r)
            redrawn.append(p.redrawn)
            keep = np.abs(pos[:, 0] - 1.2) < 3.0
            _check_floor(value[keep], pos[keep], SUN_A, np.zeros(3))
        assert all(len(set(x) - {p.count - 1}) <= 1 for x in redrawn), redrawn
        assert sum(map(len, redrawn)) >= 2 and not redrawn[-1]  # the jump refitted several, one a frame, then none
        eye = np.array([1.2, 9.0, 3.0])
        spheres = cascade_spheres(eye, np.array([0.0, -9.0, -3.0]) / np.linalg.norm([0, 9, 3]), TOP.fov_y_deg, 1.0,
                                  cascade_splits(TOP.near, p.splits[-1], p.count), p.size)
        assert all(p.keeper.on_scene[i] or covers(f, c, rad) for i, (f, (c, rad)) in
                   enumerate(zip(p.fits, spheres, strict=True)))  # converged


def test_a_scrolled_static_layer_equals_a_fresh_draw(gpu: Gpu) -> None:
    """A cached refit that moves a cascade by whole texels keeps the overlap of its static layer and draws the
    exposed strips only. It equals drawing that tile afresh up to float32 rounding: the copied texels were
    rasterized with a matrix that differs only in a whole-texel translation, so depths move by a few ulps (the
    24-bit depth's step is 6e-8) and a texel whose centre lies on a triangle's edge may flip; we allow 1e-5
    everywhere but 0.1 % of the texels."""
    s = RenderSettings.create(width=32, height=32, shadow_size=256, terms=("direct",), shadow_mode="cached")
    scene = slab_scene(TOP)
    with Renderer(scene, s, gpu=gpu) as r:
        p, scrolled = r.pass_named("cascades"), []
        for x in np.arange(0.0, 3.0, 0.15):
            scene.camera = dataclasses.replace(TOP, eye=(x, 9.0, 3.0), target=(x, 0.0, 0.0))
            scrolled = r.render(0.0).stats.get("sun_cascades", {}).get("scrolled", [])
            if scrolled:
                break
        assert scrolled, "no refit scrolled: the test moved the camera too far or too little"
        tiles = _cascade_tiles(r)
        i = scrolled[0]
        x0, y0, n, _ = tiles[i].viewport
        with gpu.memory.subscope("test_fresh"):
            tex = gpu.memory.depth_texture("test", "fresh", p.cache.size)
            fbo = gpu.memory.framebuffer("test", depth=tex)
            fbo.clear(depth=1.0)
            p.drawer.begin()
            p.drawer.draw(fbo, tiles[i].view_proj, tiles[i].origin, 0.0, viewport=tiles[i].viewport, clear=False,
                          dynamic=False)
            p.drawer.end()
            fresh = _depth(tex)[y0:y0 + n, x0:x0 + n].copy()
            gpu.memory.release_namespace()
        got = _depth(p.cache.static)[y0:y0 + n, x0:x0 + n]
        covered = (fresh < 1.0) | (got < 1.0)
        assert covered.sum() > 2000  # the tile holds geometry (the near slices are mostly above the floor)
        assert np.mean(np.abs(got - fresh)[covered] > 1e-5) <= 1e-3


def test_keeper_refits_at_most_one_cascade_a_frame() -> None:
    lo, hi = np.array([-50.0, 0.0, -50.0]), np.array([50.0, 10.0, 50.0])
    k = CascadeKeeper("cached", 4, 512, lo, hi)
    fwd = np.array([0.0, -0.3, -1.0]) / np.linalg.norm([0.0, -0.3, -1.0])
    splits = cascade_splits(0.1, 120.0, 4)

    def step(x: float, first: bool = False) -> list[bool]:
        return k.choose(SUN_A, cascade_spheres(np.array([x, 2.0, 0.0]), fwd, 60.0, 1.5, splits, 512), first)[1]

    assert step(0.0, True) == [True] * 4
    assert k.on_scene[3] and not k.on_scene[0]  # the last slice is larger than the scene: the scene's square
    assert step(0.0) == [False] * 4  # still
    stale = [step(x) for x in np.linspace(1.0, 30.0, 12)]  # a fast pan
    assert all(sum(s[:3]) <= 1 for s in stale) and not any(s[3] for s in stale)
    assert any(any(s) for s in stale)


def test_footprint_bounds_what_a_box_covers() -> None:
    vp = np.eye(4)  # clip = world: the box [-0.5, 0.5]^2 covers the middle half of a 100^2 viewport
    box = (np.array([-0.5, -0.5, 0.0]), np.array([0.5, 0.5, 0.0]))
    assert footprint(vp, [box], (0, 0, 100, 100)) == (24, 24, 52, 52)
    assert footprint(vp, [box], (100, 0, 100, 100)) == (124, 24, 52, 52)  # a tile of an atlas
    assert footprint(vp, [(box[0] + 5.0, box[1] + 5.0)], (0, 0, 100, 100)) is None  # off the map
    assert footprint(vp, [(np.full(3, np.inf), np.full(3, -np.inf))], (0, 0, 100, 100)) is None  # an empty object


def test_region_crop_keeps_exactly_the_strip_a_scrolled_tile_draws() -> None:
    """A scrolled cascade's strips cull chunks through region_crop: the strip grown by a texel maps onto the clip
    square, so a box over the strip is kept and one clear of it (beyond the texel of margin) is not."""
    viewport, strip = (100, 0, 100, 50), (190, 0, 10, 50)  # the tile's last 10 columns, full height
    crop = region_crop(viewport, strip)
    edges = np.array([[-1.0 + 2.0 * 89 / 100, -1.0 - 2.0 / 50, 0.0, 1.0], [1.0 + 2.0 / 100, 1.0 + 2.0 / 50, 0.0, 1.0]])
    assert np.allclose(edges @ crop.T, [[-1.0, -1.0, 0.0, 1.0], [1.0, 1.0, 0.0, 1.0]])  # texel 89 .. 101 of the tile
    cull = ClipVolume(crop @ np.eye(4))  # clip = world
    boxes = [(np.array([0.85, -0.1, 0.0]), np.array([0.9, 0.1, 0.0])),  # over the strip (tile texels 92-95)
             (np.array([0.5, -0.1, 0.0]), np.array([0.7, 0.1, 0.0]))]  # texels 75-85: left of it
    corners = np.stack([box_corners(lo, hi) for lo, hi in boxes])
    assert cull.overlaps(corners).tolist() == [True, False]


def test_presets_pick_the_shadow_mode() -> None:
    assert RenderSettings.create(preset="reference").shadow_mode == "exact"  # the golden images' cascades
    interactive = RenderSettings.create(preset="interactive")
    assert (interactive.shadow_mode, interactive.shadow_size) == ("cached", 1024)
    assert RenderSettings.create(preset="interactive", shadow_size=2048).shadow_size == 2048  # a flag wins
    assert RenderSettings.create(preset="quality").shadow_mode == "cached"


def test_static_layers_are_accounted_and_released_with_the_passes(gpu: Gpu) -> None:
    s = RenderSettings.create("dense", width=16, height=16, voxels=16, shadow_size=64, terms=("direct", "diffuse"))

    def layers() -> dict[str, int]:
        return {k[2]: e.bytes for k, e in gpu.memory.entries.items() if k[1] == "shadow" and "_static" in k[2]}

    with Renderer(slab_scene(TOP, moving=True), s, gpu=gpu) as r:
        r.render(0.0)
        size = r.resource("shadow_maps").injection.stats()[0]["size"]
        assert layers() == {"sun_cascades_static": 128 * 128 * 4, "inject_sun_0_static": size * size * 4}
    assert not layers()


@pytest.mark.parametrize("structure", ["none", "dense"])
def test_a_moved_point_light_is_looked_up_where_it_now_is(gpu: Gpu, structure: str) -> None:
    """A point light moved between frames refits its cube faces for the draws and the lookups alike: the frame
    after the move equals a fresh renderer's frame with the light there from the start, bit for bit (the
    lookups used the first position's faces, so the slab's shadow stayed where the old light had cast it). With
    a dense grid the voxels' injection follows too (its diffuse term)."""
    base = dataclasses.replace(slab_scene(TOP, moving=False), sun=None)
    a, b = PointLight((0.3, 3.0, 0.2), intensity=5.0), PointLight((-1.2, 2.6, 0.9), intensity=5.0)
    terms = ("direct",) if structure == "none" else ("direct", "diffuse")
    grid = {} if structure == "none" else {"voxels": 16}
    s = RenderSettings.create(width=48, height=48, shadow_size=64, point_shadow_size=64, terms=terms,
                              structure=structure, **grid)
    moved = dataclasses.replace(base, point_lights=[a])
    with Renderer(moved, s, gpu=gpu) as r:
        before = r.render(0.0).hdr.copy()
        moved.point_lights[0] = b
        after = r.render(0.0).hdr
    with Renderer(dataclasses.replace(base, point_lights=[b]), s, gpu=gpu) as fresh:
        want = fresh.render(0.0).hdr
    assert not np.array_equal(before, want)  # the move changes the image
    assert np.array_equal(after, want)


def test_dirty_rectangle_owners_are_the_first_tile_holding_each() -> None:
    # CachedDepth._restore's owner of each dirty rectangle: the first tile (in order) that holds it whole, -1 for
    # none; tiles may overlap (the first wins) and a rectangle on a tile's edge is inside it.
    from vbct.shadow_cache import _owners

    rng = np.random.default_rng(5)
    tiles = [(0, 0, 64, 64), (64, 0, 64, 64), (0, 64, 64, 64), (32, 32, 64, 64)]
    rects = [(int(x), int(y), int(w), int(h)) for x, y, w, h in rng.integers(0, 100, size=(300, 4))]
    rects += [(0, 0, 64, 64), (64, 0, 64, 64), (63, 0, 2, 2)]
    want = [next((k for k, t in enumerate(tiles) if t[0] <= r[0] and t[1] <= r[1] and r[0] + r[2] <= t[0] + t[2]
                  and r[1] + r[3] <= t[1] + t[3]), -1) for r in rects]
    got = _owners(rects, tiles)
    assert got == want and {-1, 0, 1, 3} <= set(got)
    assert _owners([], tiles) == [] and _owners(rects[:2], []) == [-1, -1]
