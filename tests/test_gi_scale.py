"""Reduced-resolution diffuse GI (vbct/passes/gi_lowres.py, shaders/gi/): nearest-depth downsampling and joint
bilateral upsampling on the real GL passes.

- A structured G-buffer with a slanted depth edge (a near plane at depth 1 over a far one at depth 10, the
  edge cutting through blocks): a low-res term that is red on the near surface and green on the far one must
  come back exactly red / green on every full-res pixel (bleeding across the edge would mix them; a fallback
  to black would zero them), at scales 2 and 4.
- Cornell, the whole frame: the upsampled indirect term on smooth regions is within the full-rate image's own
  variation over one block; the specular cone stays full-rate (bit-identical to gi-scale 1).
- The specular cone's own test (``--specular-rate gi``: traced with the diffuse cones at 1/S, upsampled the same
  way): the same edge G-buffer through ``gi_specular_upsample``, and on the atrium (specular floor, columns and
  mover) the same bound against the full-rate specular term, with and without temporal accumulation (whose
  jittered low-res samples it upsamples as they are).
"""

from __future__ import annotations

import numpy as np
import pytest

from vbct.gl import Gpu
from vbct.passes.base import Frame, PassContext
from vbct.passes.gbuffer import GBuffer
from vbct.passes.gi_lowres import GiDownsamplePass, GiUpsamplePass, SpecularUpsamplePass, read_rgba
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import cornell
from vbct.scene.model import Camera

W, H = 61, 47  # not multiples of 2 or 4: partial blocks on the right and top edges
NEAR, FAR = 1.0, 10.0


def _edge_gbuffer(gpu: Gpu) -> tuple[GBuffer, np.ndarray, Camera]:
    """A pinhole camera at the origin looking down -z; pixels left of a slanted line see a plane facing the
    camera at depth NEAR, the rest one at depth FAR; the top-right corner is background (no geometry)."""
    cam = Camera(eye=(0.0, 0.0, 0.0), target=(0.0, 0.0, -1.0), fov_y_deg=60.0)
    gb = GBuffer(gpu, (W, H))
    y, x = np.mgrid[0:H, 0:W].astype(np.float64)
    near = x < 0.4 * W + 0.3 * y  # GL order: row 0 at the bottom
    background = (x > 0.8 * W) & (y > 0.8 * H)
    tan = np.tan(np.radians(30.0))
    ndc = np.stack([((x + 0.5) / W * 2 - 1) * tan * W / H, ((y + 0.5) / H * 2 - 1) * tan, -np.ones_like(x)], -1)
    depth = np.where(near, NEAR, FAR)[..., None]
    pos = np.concatenate([ndc * depth, np.ones((H, W, 1))], -1)
    pos[background] = 0.0
    normal = np.zeros((H, W, 4))
    normal[..., 2] = 1.0
    normal[background] = 0.0
    gb.textures["g_position"].write(pos.astype("f4").tobytes())
    gb.textures["g_normal"].write(normal.astype("f2").tobytes())
    gb.textures["g_geometric"].write(normal.astype("f2").tobytes())
    return gb, np.where(background, -1, near.astype(int)), cam


SPECULAR_WEIGHT = 128  # of 255: the edge G-buffer's specular weight, which gi_specular_upsample multiplies in


@pytest.mark.parametrize("term", ["indirect", "specular"])
@pytest.mark.parametrize("scale", [2, 4])
def test_upsample_never_bleeds_across_a_depth_edge_and_is_never_black(gpu: Gpu, scale: int, term: str) -> None:
    """Both upsampling passes: the diffuse term's, and the low-res specular cone's (times the pixel's weight)."""
    with gpu.memory.scope(f"test_gi_edge{scale}{term}"):
        gb, surface, cam = _edge_gbuffer(gpu)
        albedo = np.zeros((H, W, 4), np.uint8)
        albedo[..., 3] = SPECULAR_WEIGHT
        gb.textures["g_albedo"].write(albedo.tobytes())
        ctx = PassContext(gpu, None, RenderSettings.create("dense", width=W, height=H, gi_scale=scale,
                                                           specular_rate="gi"))
        down, up = GiDownsamplePass(ctx), (GiUpsamplePass if term == "indirect" else SpecularUpsamplePass)(ctx)
        frame = Frame(time=0.0, camera=cam, size=(W, H), resources={"gbuffer": gb})
        down.execute(frame)
        lr = frame.resources["gbuffer_lowres"]
        lr_pos = read_rgba(lr.textures["lr_position"])
        # Nearest-depth downsampling copies pixels: every low-res position is one of its block's positions.
        full_pos = read_rgba(gb.textures["g_position"])
        for (j, i) in [(0, 0), (lr_pos.shape[0] // 2, lr_pos.shape[1] // 2), (lr_pos.shape[0] - 1, 0)]:
            block = full_pos[j * scale:(j + 1) * scale, i * scale:(i + 1) * scale].reshape(-1, 4)
            assert (block == lr_pos[j, i]).all(axis=1).any()
        lr_near = (lr_pos[..., 3] != 0) & (-lr_pos[..., 2] < 0.5 * (NEAR + FAR))
        values = np.zeros(lr_pos.shape, "f4")
        values[lr_near] = (1.0, 0.0, 0.0, 0.25)
        values[~lr_near] = (0.0, 1.0, 0.0, 0.75)
        lowres_term = gpu.memory.texture("lighting", "test_term", lr.size, 4, "f4", data=values.tobytes())
        frame.resources[f"{term}_lowres"] = lowres_term
        up.execute(frame)
        out = read_rgba(frame.resources[term])
        k = 1.0 if term == "indirect" else SPECULAR_WEIGHT / 255.0
        want = np.zeros((H, W, 4), "f4")
        want[surface == 1] = (k, 0.0, 0.0, 0.25)
        want[surface == 0] = (0.0, k, 0.0, 0.75)
        want[surface == -1] = (0.0, 0.0, 0.0, 1.0)  # background: what the full-rate tracer writes
        # Both sides constant: any mix across the edge or fallback to black is off by >= 0.25; rounding of a
        # normalised weighted mean of equal values is a few float32 ulps.
        bad = np.abs(out - want).max(axis=2) > 1e-5
        assert not bad.any(), f"{int(bad.sum())} pixels bled or went black, first {np.argwhere(bad)[:3].tolist()}"
        gpu.memory.release_namespace()


def _cornell(gpu: Gpu, scale: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    s = RenderSettings.create("dense", width=96, height=96, voxels=32, shadow_size=512, gi_scale=scale)
    with Renderer(cornell(), s, gpu=gpu) as r:
        r.render(0.0)
        gb = r.resource("gbuffer")
        return (read_rgba(r.resource("indirect")), read_rgba(r.resource("specular")),
                read_rgba(gb.textures["g_geometric"]), read_rgba(gb.textures["g_position"]))


def _smooth(geometric: np.ndarray, position: np.ndarray, radius: int) -> np.ndarray:
    """Pixels whose (2r+1)^2 neighbourhood is one flat surface: the same geometric normal everywhere."""
    ok = position[..., 3] != 0
    n = geometric[..., :3]
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            shifted = np.roll(np.roll(n, dy, 0), dx, 1)
            ok &= np.abs(shifted - n).max(axis=2) < 1e-3
    ok[:radius], ok[-radius:], ok[:, :radius], ok[:, -radius:] = False, False, False, False
    return ok


@pytest.mark.parametrize("scale", [2, 4])
def test_upsampled_cornell_is_within_the_full_rate_images_own_block_variation(gpu: Gpu, scale: int) -> None:
    """On smooth regions, interpolating between samples S pixels apart cannot be expected to be closer than
    the full-rate image itself changes over S pixels: the RMSE against the full-rate term must be below the
    RMSE between the full-rate term and itself shifted by S (measured on llvmpipe: 0.37x of it at S=2, 0.53x at S=4).
    The specular cone is still traced at full rate: bit-identical to gi-scale 1."""
    full, spec_full, geometric, position = _cornell(gpu, 1)
    low, spec_low, _, _ = _cornell(gpu, scale)
    assert np.array_equal(spec_full, spec_low)
    smooth = _smooth(geometric, position, scale + 1)
    assert smooth.sum() > 0.2 * smooth.size  # walls, floor and ceiling away from edges
    err = float(np.sqrt(np.mean((low - full)[smooth][:, :3] ** 2)))
    own = np.sqrt(np.mean([(np.roll(full, scale, a) - full)[smooth][:, :3] ** 2 for a in (0, 1)]))
    print(f"gi-scale {scale}: smooth RMSE {err:.4g}, own block variation {own:.4g}")
    assert err < 0.75 * own, (err, own)
    assert (low[position[..., 3] != 0][:, :3].sum(axis=1) > 0).all()  # no black pixel anywhere


def _atrium_specular(gpu: Gpu, **settings: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from vbct.scenes import load_scene

    s = RenderSettings.create("dense", width=96, height=96, voxels=32, shadow_size=512, **settings)
    with Renderer(load_scene("atrium"), s, gpu=gpu) as r:
        r.render(0.0)
        gb = r.resource("gbuffer")
        return (read_rgba(r.resource("specular")), read_rgba(gb.textures["g_geometric"]),
                read_rgba(gb.textures["g_position"]))


@pytest.mark.parametrize("temporal", ["off", "on"])
@pytest.mark.parametrize("scale", [2, 4])
def test_lowres_specular_is_within_the_full_rate_images_own_block_variation(gpu: Gpu, scale: int,
                                                                            temporal: str) -> None:
    """The bound of the diffuse test above, for the specular term (measured on llvmpipe: 0.36x / 0.46x of the
    block variation at S=2 without / with temporal, 0.54x / 0.68x at S=4)."""
    full, geometric, position = _atrium_specular(gpu)
    low, _, _ = _atrium_specular(gpu, gi_scale=scale, temporal=temporal, specular_rate="gi")
    smooth = _smooth(geometric, position, scale + 1)
    assert smooth.sum() > 0.1 * smooth.size  # floor, walls and columns away from edges (16 % of it at S=4)
    assert full[smooth][:, :3].mean() > 0  # there is a specular term to get wrong
    err = float(np.sqrt(np.mean((low - full)[smooth][:, :3] ** 2)))
    own = np.sqrt(np.mean([(np.roll(full, scale, a) - full)[smooth][:, :3] ** 2 for a in (0, 1)]))
    print(f"gi-scale {scale}, temporal {temporal}: specular smooth RMSE {err:.4g}, own block variation {own:.4g}")
    assert err < 0.75 * own, (err, own)


@pytest.mark.parametrize("terms", [("direct", "specular"), ("direct", "diffuse", "specular", "ao")])
@pytest.mark.parametrize("temporal", ["off", "on"])
def test_lowres_specular_is_upsampled_whichever_diffuse_terms_are_on(gpu: Gpu, terms: tuple[str, ...],
                                                                     temporal: str) -> None:
    """Someone writes ``specular`` in every graph with ``--specular-rate gi``: gi_temporal when it runs (the
    diffuse cones temporally accumulated), else gi_specular_upsample (also under --temporal on when no diffuse
    term is traced, so gi_temporal is not in the graph); and it is the low-res cone's, near the full-rate one."""
    full, _, position = _atrium_specular(gpu, terms=terms)
    low, _, _ = _atrium_specular(gpu, terms=terms, gi_scale=2, temporal=temporal, specular_rate="gi")
    lit = position[..., 3] != 0
    assert not np.array_equal(low, full)  # traced at low res, not by the full-rate pass
    mean_full, mean_low = full[lit][:, :3].mean(), low[lit][:, :3].mean()
    print(f"{terms} temporal {temporal}: specular mean {mean_low:.5g} against {mean_full:.5g} at full rate")
    # Measured on llvmpipe: within 0.5 %; 5 % leaves room for another rasterizer's rounding, and a term missing
    # or traced with the weight twice (or none) is off by far more.
    assert mean_full > 0 and abs(mean_low - mean_full) < 0.05 * mean_full
