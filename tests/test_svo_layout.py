"""The SVO's sampling does not depend on where a brick sits in the brick pool texture (shaders/structures/svo.glsl
SVO_EDGE): the same octree built into pools of two widths (the brick index -> texel map of
vbct/structures/svo/nodes.py brick_columns, widened by one brick per row and per slice) holds the same brick
values by index, and must trace the same image and give the same ``sampleVoxels`` readings.

What may differ: within a brick the filter weights come from (texel / pool size) * pool size in fp32, one ulp of
the pool coordinate off (2^-16 texels at the coordinates of these pools, x < 256), so a reading moves by at most
2^-16 of the difference between two texels of ONE brick (measured: image max |d| 1.2e-6, directional). The bound
below, one fp16 step (2^-10) of the image's largest value, is 64x that and 43x under what the old clamp onto the
outer texel centres gave (max |d| 0.049 of a 1.15 peak, atrium 64^3 directional, 64x64: the next brick's texel
got the ulp's weight, and the tracer kept the radiance of a face of opacity ~1e-5 that it dropped at opacity 0).
What must not differ at all: whether a reading has opacity exactly 0, which is what a neighbour brick's weight
changes (the old clamp: 19 of 18000 directional readings)."""

from __future__ import annotations

import numpy as np
import pytest
import svo_tools as tools

import vbct.structures.svo.nodes as nodes
from vbct.gl import Gpu
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import atrium
from vbct.structures.probe import probe_samples

FP16_STEP = 2.0**-10
DIRECTIONS = ((1.0, 0.3, 0.2), (-0.2, -1.0, 0.4), (0.1, 0.2, -1.0))


def _points(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Leaf-unit points: random ones, and ones on cell corners and faces at every level (where the sampler
    clamps to a brick's outer texels), with diameters of one to eight leaves."""
    random = rng.uniform(0.0, n, (3000, 3))
    corners = rng.integers(0, n // 8, (3000, 3)) * 8.0 + rng.choice([0.0, 1.0, 2.0, 4.0], (3000, 3))
    p = np.concatenate([random, np.minimum(corners, n - 1e-3)])
    return p, 2.0 ** rng.integers(0, 4, len(p)).astype(np.float64)


def _build(gpu: Gpu, monkeypatch: pytest.MonkeyPatch, model: str, widen: int) -> dict[str, np.ndarray]:
    layout = nodes.brick_columns

    def wider(bricks: int, *args: object, **kwargs: object) -> tuple[int, int, int]:
        cx, cy, _ = layout(bricks, *args, **kwargs)  # type: ignore[arg-type]
        cx, cy = cx + widen, cy + widen
        return cx, cy, -(-bricks // (cx * cy))

    monkeypatch.setattr(nodes, "brick_columns", wider)
    settings = RenderSettings.create(width=64, height=64, structure="svo", voxels=64, voxel_model=model)
    with Renderer(atrium(), settings, gpu=gpu) as r:
        image = r.render(0.0).hdr
        st, pool = r.structure, r.structure.pool
        bricks = tools.read_face_bricks(pool) if pool.faces else tools.read_bricks(pool)
        p, dia = _points(st.n, np.random.default_rng(7))
        world = st.lattice.origin + p * st.voxel_size()
        probes = np.stack([probe_samples(gpu, st, world, dia * st.voxel_size(), direction=d) for d in DIRECTIONS])
        return {"image": image, "bricks": bricks, "cols": np.array(pool.brick_cols), "probes": probes}


@pytest.mark.parametrize("model", ["directional", "isotropic"])
def test_pool_layout_does_not_move_the_image(gpu: Gpu, monkeypatch: pytest.MonkeyPatch, model: str) -> None:
    a = _build(gpu, monkeypatch, model, 0)
    b = _build(gpu, monkeypatch, model, 1)
    assert not np.array_equal(a["cols"], b["cols"]), (a["cols"], b["cols"])
    assert np.array_equal(a["bricks"], b["bricks"])  # same values by brick index: only the layout differs
    pa, pb = a["probes"], b["probes"]
    np.testing.assert_array_equal(pa[..., 3] == 0.0, pb[..., 3] == 0.0)  # no neighbour brick weight
    assert np.abs(pa - pb).max() <= FP16_STEP * np.abs(pa).max(), np.abs(pa - pb).max()
    d = np.abs(a["image"] - b["image"]).max()
    assert d <= FP16_STEP * a["image"].max(), (d, a["image"].max())
