"""``--ssaa K`` (vbct/passes/downsample.py): the pixel passes render at K x the image size and the linear HDR image
is box-filtered down. Real GL, small sizes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vbct.errors import VbctError
from vbct.gl import Gpu
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import _Builder, builtin_scene
from vbct.scene.model import Camera, Material, Scene


def box_down(img: np.ndarray, k: int) -> np.ndarray:
    h, w = img.shape[0] // k, img.shape[1] // k
    return img.astype(np.float64).reshape(h, k, w, k, -1).mean(axis=(1, 3))


def test_ssaa2_is_the_double_size_render_box_filtered(gpu: Gpu) -> None:
    """Cornell, dense 16^3 (every pass: shadow, G-buffer, direct, cone trace, composite): the K=2 image at 32x32
    equals the K=1 render at 64x64 box-downsampled. The supersampled frame is the 64x64 frame (same pixel
    centres, projection and voxels), so only the sum order of the 4 fp32 samples differs: bound 1e-6 of the
    image's peak (a few fp32 ulps; measured 2.9e-8)."""
    scene = builtin_scene("cornell")
    settings = dict(structure="dense", voxels=16, cones=4, shadow_size=256, point_shadow_size=128)
    with Renderer(scene, RenderSettings.create(width=32, height=32, ssaa=2, **settings), gpu=gpu) as r:
        assert [p.name for p in r.passes][-2:] == ["composite", "downsample"]
        k2 = r.render(0.0).hdr.astype(np.float64)
    with Renderer(scene, RenderSettings.create(width=64, height=64, **settings), gpu=gpu) as r:
        assert r.pass_named("downsample") is None  # K = 1: the graph of today, composite writes hdr
        big = r.render(0.0).hdr
    assert k2.shape == (32, 32, 3)
    err = np.abs(k2 - box_down(big, 2)).max() / big.max()
    assert err < 1e-6, f"max difference {err:.2e} of the peak"


# --- a straight edge against its exact box-filtered coverage ----------------------------------------------------
EDGE_SIZE = 48
FOV = 60.0
SLOPE = 0.37  # the edge x = SLOPE * y (world, on the plane z = -1): no rational pixel pattern


def edge_scene() -> Scene:
    """An emissive (radiance 1) quad filling the right of the view beyond a slanted edge, nothing else: the
    image is the quad's coverage, 1 inside, 0 (ambient 0) outside."""
    b = _Builder()
    y0, y1, x1 = -2.0, 2.0, 3.0
    b.quad((SLOPE * y0, y0, -1.0), (x1, y0, -1.0), (x1, y1, -1.0), (SLOPE * y1, y1, -1.0), hint=(0, 0, 1))
    return Scene(name="edge", materials=[Material("light", (0.0, 0.0, 0.0), emission=(1.0, 1.0, 1.0))],
                 parts=[b.part(0, "quad")], ambient=(0.0, 0.0, 0.0),
                 camera=Camera(eye=(0.0, 0.0, 0.0), target=(0.0, 0.0, -1.0), fov_y_deg=FOV, near=0.1, far=10.0))


def analytic_coverage(n: int, samples: int = 4096) -> np.ndarray:
    """(n, n) exact box-filtered coverage of the edge: per pixel, the area fraction right of the projected line,
    integrated along each pixel row band in ``samples`` slices (error < 1 / samples)."""
    t = math.tan(math.radians(FOV) / 2.0)
    out = np.zeros((n, n))
    frac = (np.arange(samples) + 0.5) / samples
    for row in range(n):
        ys = (1.0 - 2.0 * (row + frac) / n) * t  # world y on z = -1 at the slices of this pixel row (top first)
        edge_col = ((SLOPE * ys / t) + 1.0) * 0.5 * n  # column (continuous) of the edge at each slice
        cols = np.arange(n)[:, None]
        out[row] = np.clip(cols + 1.0 - edge_col[None, :], 0.0, 1.0).mean(axis=1)
    return out


def test_ssaa_edge_error_against_the_analytic_coverage_drops(gpu: Gpu) -> None:
    """RMSE over the edge pixels (exact coverage strictly between 0 and 1) against the exact box-filtered
    coverage. One point sample per pixel errs by up to 1 (measured RMS 0.25 on these 64 pixels). With K x K
    ordered samples each of the K sample rows estimates its 1/K band of the pixel with K point samples, an error
    of at most 1/K of the band, so the pixel's error is at most about 1/K: bounds 0.5x (K = 2) and 0.25x (K = 4)
    of the K = 1 error; measured 0.29x and 0.094x (RMSE 0.074, 0.024). Away from the edge every pixel is exactly
    0 or 1 at every K (the resolve adds no error). A half-pixel offset in the resolve (or in this analytic model)
    fails: the K = 4 image against the coverage shifted by half a pixel has RMSE 0.35."""
    exact = analytic_coverage(EDGE_SIZE)
    edge = (exact > 1e-3) & (exact < 1.0 - 1e-3)
    assert edge.sum() >= EDGE_SIZE  # at least one per row
    errors = {}
    for k in (1, 2, 4):
        s = RenderSettings.create(width=EDGE_SIZE, height=EDGE_SIZE, ssaa=k, terms=("direct",))
        with Renderer(edge_scene(), s, gpu=gpu) as r:
            img = r.render(0.0).hdr[..., 0].astype(np.float64)
        errors[k] = float(np.sqrt(np.mean((img[edge] - exact[edge]) ** 2)))
        assert np.array_equal(img[~edge], np.round(exact[~edge])), k
    assert errors[1] > 0.15, errors  # the problem is real
    assert errors[2] < 0.5 * errors[1], errors
    assert errors[4] < 0.25 * errors[1], errors


def test_ssaa_is_validated(gpu: Gpu) -> None:
    """K: a whole number 1..4 (K^2 cost per pixel pass), and K x the size within 8192 per side; one line each."""
    for bad, message in ((0, "--ssaa 0: use 1 to 4"), (5, "--ssaa 5: use 1 to 4"),
                         (2.5, "--ssaa 2.5: must be a whole number from 1 to 4")):
        with pytest.raises(VbctError, match=message):
            RenderSettings.create(ssaa=bad)
    with pytest.raises(VbctError, match="--ssaa 4 at 4096x64 renders 16384x256, over 8192 per side"):
        RenderSettings.create(ssaa=4, width=4096, height=64)
    assert RenderSettings.create(ssaa=3, width=40, height=20).render_size == (120, 60)


def test_ssaa_and_materials_on_the_command_line(tmp_path, capsys) -> None:
    """`vbct render --ssaa 2 --materials diffuse` writes the image at the requested size and records both
    settings; a bad K (0 included) is one line and exit 2 in render, bench and report (before any work), as is a
    bad material mode."""
    import importlib.util
    import json

    from vbct.cli import main

    out = tmp_path / "r.json"
    rc = main(["render", "--scene", "plane", "--size", "24x16", "--out", "", "--hdr", str(tmp_path / "r.npy"),
               "--json", str(out), "--ssaa", "2", "--materials", "diffuse", "--structure", "none"])
    assert rc == 0
    assert np.load(tmp_path / "r.npy").shape == (16, 24, 3)
    settings = json.loads(out.read_text())["settings"]
    assert (settings["ssaa"], settings["materials"]) == (2, "diffuse")
    capsys.readouterr()
    commands = [["render", "--scene", "plane", "--size", "16x16", "--out", "", "--ssaa", "5"],
                ["bench", "--scene", "plane", "--quick", "--out", str(tmp_path / "b"), "--ssaa", "0"]]
    if all(importlib.util.find_spec(m) for m in ("mitsuba", "flip_evaluator", "skimage", "matplotlib")):
        commands.append(["report", "--scene", "plane", "--quick", "--out", str(tmp_path / "q"), "--ssaa", "0"])
    for argv in commands:
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--ssaa" in err[0] and "use 1 to 4" in err[0], err
    assert main(["render", "--scene", "plane", "--materials", "shiny"]) == 2
    assert "invalid choice: 'shiny'" in capsys.readouterr().err
