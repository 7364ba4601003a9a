from __future__ import annotations

from pathlib import Path

import pytest

from vbct.paths import asset_root


@pytest.fixture(scope="session")
def assets_root() -> Path:
    root = asset_root()
    if root is None:
        pytest.skip("asset root not found: set VBCT_ASSETS or place shared/scenes beside the checkout")
    return root
