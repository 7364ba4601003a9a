from __future__ import annotations

from pathlib import Path

import pytest
from skip_budget import ExpectedSkip, SkipBudget

from vbct.gl import Gpu
from vbct.paths import asset_root

ASSETS = r"asset root not found|missing|not found"  # the external scenes in ../shared/scenes
REFERENCE = r"mitsuba|Mitsuba|matplotlib|flip|skimage|scikit-image"  # the '[reference]' extras

# Every skip the suite may take (node-id pattern -> why, how many at most, allowed under CI=true?). A skip not
# named here, or one more than its count, fails the run (tests/skip_budget.py). CI installs xvfb, glslang-tools
# and the reference extras, so there the viewer, glslang, Mitsuba and FLIP/SSIM tests must run.
SKIP_BUDGET: dict[str, ExpectedSkip] = {
    # external assets missing (9 tests: Sponza, bunny and teapot loads; the scene-file schema tests need none)
    "tests/test_loading.py::*": ExpectedSkip(ASSETS, 5),
    "tests/test_scenefile.py::*": ExpectedSkip(ASSETS, 3),
    "tests/test_voxelize.py::test_bunny_conservative_and_msaa": ExpectedSkip(ASSETS, 1),
    # pip install 'vbct[reference]' not done: whole modules skip at import, plus single tests
    "tests/test_reference.py": ExpectedSkip(REFERENCE, 1, in_ci=False),
    "tests/test_report.py": ExpectedSkip(REFERENCE, 1, in_ci=False),
    "tests/test_report_absent.py": ExpectedSkip(REFERENCE, 1, in_ci=False),
    "tests/test_brdf_reference.py": ExpectedSkip(REFERENCE, 1, in_ci=False),
    "tests/test_materials_reference.py": ExpectedSkip(REFERENCE, 1, in_ci=False),
    "tests/test_materials_reference.py::test_report_with_diffuse_materials_and_ssaa": ExpectedSkip(REFERENCE, 1,
                                                                                                    in_ci=False),
    "tests/test_vct_vs_reference.py": ExpectedSkip(REFERENCE, 1, in_ci=False),
    "tests/test_sky_reference.py": ExpectedSkip(REFERENCE, 1, in_ci=False),
    "tests/test_area_light.py": ExpectedSkip(REFERENCE, 1, in_ci=False),
    "tests/test_convergence.py": ExpectedSkip(REFERENCE, 1, in_ci=False),
    "tests/test_cli.py::test_reference_command": ExpectedSkip(REFERENCE, 1, in_ci=False),
    "tests/test_metrics.py::*": ExpectedSkip(REFERENCE, 3, in_ci=False),
    # Khronos' GLSL front end not installed (Debian glslang-tools; .ci/run installs it)
    "tests/test_gl_limits.py::test_glslang_accepts_every_stage": ExpectedSkip(r"glslangValidator", 1, in_ci=False),
    # a source archive, or no git binary: nothing can say what git ignores
    "tests/test_first_run.py::test_outputs_in_the_checkout_are_git_ignored*": ExpectedSkip(r"git", 8, in_ci=False),
    # no X server for the windowed viewer (apt-get install xvfb)
    "tests/test_viewer.py::test_window_shows_the_rendered_image": ExpectedSkip(r"xvfb", 1, in_ci=False),
    # no X server or no XTest client for the viewer driven by real X events (apt-get install xvfb xdotool)
    "tests/test_viewer_x.py::*": ExpectedSkip(r"xvfb|xdotool", 5, in_ci=False),
}


def pytest_configure(config: pytest.Config) -> None:
    config.pluginmanager.register(SkipBudget(SKIP_BUDGET), "vbct_skip_budget")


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
