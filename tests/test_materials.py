"""``--materials diffuse`` in the rasterizer (vbct/scene/materials.py): specular and normal maps dropped, textures
and cut-outs kept. The strips scene (tests/material_scenes.py) under a sun, direct light only, 64x64; pixels are
picked by the pinhole camera of tests/test_shading.py (not the renderer's matrices)."""

from __future__ import annotations

import numpy as np
import pytest
from material_scenes import lambert_floor, strip_masks, strips_scene
from test_shading import SIZE, floor_points

from vbct.errors import VbctError
from vbct.gl import Gpu
from vbct.renderer import Renderer, RenderSettings
from vbct.report import read_gbuffer
from vbct.scene.materials import with_materials


def _render(gpu: Gpu, materials: str) -> dict[str, np.ndarray]:
    s = RenderSettings.create(width=SIZE, height=SIZE, shadow_size=512, terms=("direct",), materials=materials)
    with Renderer(strips_scene(), s, gpu=gpu) as r:
        hdr = r.render(0.0).hdr.astype(np.float64)
        return {"hdr": hdr, **{n: read_gbuffer(r, n) for n in ("g_albedo", "g_normal", "g_position")}}


@pytest.fixture(scope="module")
def renders(gpu: Gpu) -> dict[str, dict[str, np.ndarray]]:
    return {m: _render(gpu, m) for m in ("full", "diffuse")}


@pytest.fixture(scope="module")
def regions() -> dict[str, np.ndarray]:
    masks = strip_masks(floor_points(strips_scene().camera))
    assert all(m.sum() >= 40 for m in masks.values()), {k: int(v.sum()) for k, v in masks.items()}
    return masks


def test_diffuse_floor_is_albedo_times_light(renders, regions) -> None:
    """Every drawn pixel of the glossy, normal-mapped and (opaque) masked strips is the Lambert model
    0.8 / pi * E * cos(theta). The albedo is exact in RGBA8 (204/255), the normal (0, 1, 0) exact in fp16, the
    floor unoccluded (PCF visibility 1), so only fp32 shading remains: bound 1e-5 relative (measured 5e-8).
    In ``full`` the same pixels are far from it (the highlight, the tilted normals): the test can fail."""
    expected = lambert_floor()
    hdr = renders["diffuse"]["hdr"]
    for name in ("glossy", "normal", "opaque"):
        err = np.abs(hdr[regions[name]] - expected).max() / expected
        assert err < 1e-5, f"{name}: max error {err:.2e} of the Lambert value"
    full = renders["full"]["hdr"]
    assert full[regions["glossy"]].max() > 2.0 * expected  # the highlight that diffuse drops
    assert np.abs(full[regions["normal"]] - expected).max() > 0.1 * expected  # the normal map that it ignores


def test_diffuse_drops_specular_and_normal_map_in_the_gbuffer(renders, regions) -> None:
    """The G-buffer itself: specular weight 0 everywhere (full: 230/255 on the glossy strip), shading normal
    the geometric +y on the normal-mapped strip (full: tilted 30 degrees; fp16 storage, bound 1e-3)."""
    d, f = renders["diffuse"], renders["full"]
    drawn = d["g_position"][..., 3] > 0
    assert drawn.sum() > 1000 and d["g_albedo"][..., 3][drawn].max() == 0.0
    assert f["g_albedo"][..., 3][regions["glossy"]].min() > 0.85
    n = d["g_normal"][..., :3][regions["normal"]]
    assert np.abs(n - [0.0, 1.0, 0.0]).max() < 1e-3
    tilt = np.degrees(np.arccos(np.clip(f["g_normal"][..., 1][regions["normal"]], -1, 1)))
    assert np.abs(tilt - 30.0).max() < 1.5  # 8-bit map, fp16 target


def test_diffuse_keeps_the_cut_out(renders, regions) -> None:
    """The masked strip's alpha-0 half is a hole in both modes (nothing drawn, black: no ambient, nothing
    behind), its opaque half is drawn; the coverage is the same pixel for pixel in both modes."""
    for mode in ("full", "diffuse"):
        r = renders[mode]
        assert r["g_position"][..., 3][regions["hole"]].max() == 0.0, mode
        assert r["hdr"][regions["hole"]].max() == 0.0, mode
        assert r["g_position"][..., 3][regions["opaque"]].min() == 1.0, mode
    np.testing.assert_array_equal(renders["full"]["g_position"][..., 3], renders["diffuse"]["g_position"][..., 3])


def test_materials_modes_and_errors(gpu: Gpu) -> None:
    """``full`` is the loaded scene object itself (the default path is untouched); ``diffuse`` keeps textures,
    masks, emission and two-sidedness; an unknown mode is one clear error; it cannot change on a live renderer."""
    scene = strips_scene()
    assert with_materials(scene, "full") is scene
    diffuse = with_materials(scene, "diffuse")
    for a, b in zip(scene.materials, diffuse.materials, strict=True):
        assert b.specular == 0.0 and b.specular_texture is None and b.normal_texture is None
        assert (b.base_color, b.base_color_texture, b.has_alpha_mask, b.emission, b.two_sided) == \
            (a.base_color, a.base_color_texture, a.has_alpha_mask, a.emission, a.two_sided)
    assert scene.materials[0].specular == 1.0  # the loaded scene is not modified
    with pytest.raises(VbctError, match="--materials shiny: choose from full, diffuse"):
        RenderSettings.create(materials="shiny")
    with Renderer(scene, RenderSettings.create(width=16, height=16, terms=("direct",)), gpu=gpu) as r:
        with pytest.raises(VbctError, match="materials cannot change on a live renderer"):
            r.configure(materials="diffuse")
        assert r.settings.materials == "full"
