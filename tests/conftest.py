from __future__ import annotations

from pathlib import Path

import pytest

from vbct.gl import Gpu
from vbct.paths import asset_root


@pytest.fixture(scope="session")
def assets_root() -> Path:
    root = asset_root()
    if root is None:
        pytest.skip("asset root not found: set VBCT_ASSETS or place shared/scenes beside the checkout")
    return root


@pytest.fixture(scope="module")
def gpu() -> Gpu:
    """One real GL context (EGL, llvmpipe here) per test module."""
    g = Gpu.create()
    yield g
    g.release()
    g.ctx.release()
