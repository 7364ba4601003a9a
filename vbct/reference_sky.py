"""The scene's sky (vbct/scene/sky.py) as a Mitsuba 3 emitter: ``constant`` for a constant sky, an
equirectangular ``envmap`` for the gradient.

Mitsuba's envmap maps a direction v to u = atan2(v.x, -v.z) / 2pi, v = acos(v.y) / pi (row 0 = +Y, the zenith),
so the gradient, a function of y alone, is one column repeated; each row holds L at its centre's y = cos(theta).
Bilinear lookup interpolates in theta while L is linear in cos(theta): with ENVMAP_ROWS rows the largest error
is (pi / rows)^2 / 8 of the zenith-horizon difference, 1.2e-6 at 1024 (tests/test_sky.py checks eval against
Sky.radiance).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vbct.scene.sky import Sky

ENVMAP_ROWS = 1024
ENVMAP_COLUMNS = 8  # the gradient does not vary with azimuth; a few columns keep the sampler's tables sane


def gradient_bitmap(sky: Sky, rows: int = ENVMAP_ROWS, columns: int = ENVMAP_COLUMNS) -> np.ndarray:
    """(rows, columns, 3) float32 latitude-longitude image of ``sky``, row 0 at the zenith."""
    theta = (np.arange(rows, dtype=np.float64) + 0.5) / rows * np.pi
    d = np.stack([np.sin(theta), np.cos(theta), np.zeros(rows)], axis=1)
    col = sky.radiance(d).astype(np.float32)
    return np.ascontiguousarray(np.repeat(col[:, None, :], columns, axis=1))


def sky_emitter_dict(mi: Any, sky: Sky) -> dict:
    """The emitter dict for ``mi.load_dict`` (the scene's "sky" entry)."""
    if sky.kind == "constant":
        return {"type": "constant", "radiance": {"type": "rgb", "value": [float(c) for c in sky.zenith]}}
    bitmap = mi.Bitmap(gradient_bitmap(sky), mi.Bitmap.PixelFormat.RGB)
    return {"type": "envmap", "bitmap": bitmap}
