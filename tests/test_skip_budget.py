"""The skip budget (tests/skip_budget.py) on generated test directories, each run by a real pytest in a
subprocess: budgeted skips pass, anything else fails the run with a line saying why."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from conftest import SKIP_BUDGET
from skip_budget import ExpectedSkip, violations

HERE = Path(__file__).resolve().parent

CONFTEST = """
from skip_budget import ExpectedSkip, SkipBudget

BUDGET = {
    "test_a.py::test_asset*": ExpectedSkip(r"asset", 2),
    "test_viewer.py::test_window": ExpectedSkip(r"xvfb", 1, in_ci=False),
    "test_ref.py": ExpectedSkip(r"nonexistent_module", 1, in_ci=False),
}


def pytest_configure(config):
    config.pluginmanager.register(SkipBudget(BUDGET), "budget")
"""

FILES = {
    "test_a.py": """
        import pytest

        def test_asset_one():
            pytest.skip("asset root not found")

        def test_asset_two():
            pytest.skip("asset missing")

        def test_runs():
            assert True
    """,
    "test_viewer.py": """
        import pytest

        @pytest.mark.skipif(True, reason="xvfb-run not installed")
        def test_window():
            pass
    """,
    "test_ref.py": """
        import pytest
        pytest.importorskip("nonexistent_module")

        def test_never():
            pass
    """,
}


def run(tmp_path: Path, extra: dict[str, str] | None = None, ci: bool = False) -> subprocess.CompletedProcess:
    (tmp_path / "pytest.ini").write_text("[pytest]\naddopts = -rs -p no:cacheprovider\n")
    (tmp_path / "conftest.py").write_text(CONFTEST)
    for name, text in {**FILES, **(extra or {})}.items():
        (tmp_path / name).write_text(textwrap.dedent(text))
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), env.get("PYTHONPATH", "")])
    if ci:
        env["CI"] = "true"
    return subprocess.run([sys.executable, "-m", "pytest", "-q", str(tmp_path)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)


def test_budgeted_skips_pass_and_are_listed(tmp_path: Path) -> None:
    out = run(tmp_path)
    assert out.returncode == 0, out.stdout
    assert "4 skipped" in out.stdout and "SKIPPED" in out.stdout  # -rs lists them
    assert "skip budget" not in out.stdout


def test_a_skip_nobody_named_fails_the_run(tmp_path: Path) -> None:
    out = run(tmp_path, {"test_b.py": "import pytest\n\ndef test_b():\n    pytest.skip('flaky today')\n"})
    assert out.returncode == 1, out.stdout
    assert "test_b.py::test_b: skipped (flaky today) but no entry of the skip budget names it" in out.stdout


def test_a_named_test_skipping_for_another_reason_fails(tmp_path: Path) -> None:
    extra = {"test_a.py": FILES["test_a.py"].replace("asset missing", "GPU too slow")}
    out = run(tmp_path, extra)
    assert out.returncode == 1 and "test_a.py::test_asset_two: skipped (GPU too slow)" in out.stdout, out.stdout


def test_more_skips_than_budgeted_fail(tmp_path: Path) -> None:
    extra = {"test_a.py": FILES["test_a.py"] + "\n        def test_asset_three():\n"
                                               "            pytest.skip('asset gone')\n"}
    out = run(tmp_path, extra)
    assert out.returncode == 1 and "test_a.py::test_asset*: 3 skips, budget 2" in out.stdout, out.stdout


def test_under_ci_the_viewer_and_reference_may_not_skip(tmp_path: Path) -> None:
    out = run(tmp_path, ci=True)
    assert out.returncode == 1, out.stdout
    assert "test_viewer.py::test_window: skipped (xvfb-run not installed), which is not allowed under CI=true" \
        in out.stdout
    assert "test_ref.py: skipped" in out.stdout  # the module-level importorskip counts as well
    assert "test_asset_one" not in out.stdout.split("skip budget exceeded")[1]  # assets may skip in CI


def test_a_failing_run_keeps_its_failure(tmp_path: Path) -> None:
    out = run(tmp_path, {"test_c.py": "def test_c():\n    assert False\n"})
    assert out.returncode == 1 and "1 failed" in out.stdout


def test_violations_unit() -> None:
    budget = {"t.py::x*": ExpectedSkip("why", 1), "t.py::v": ExpectedSkip("xvfb", 1, in_ci=False)}
    assert violations([("t.py::x1", "why not")], budget, ci=False) == []
    assert violations([("t.py::x1", "why"), ("t.py::x2", "why")], budget, ci=False) == ["t.py::x*: 2 skips, budget 1"]
    assert violations([("t.py::v", "no xvfb")], budget, ci=False) == []
    assert len(violations([("t.py::v", "no xvfb")], budget, ci=True)) == 1
    assert len(violations([("t.py::y", "why")], budget, ci=False)) == 1


@pytest.mark.parametrize("pattern", sorted(SKIP_BUDGET))
def test_every_budget_entry_names_existing_tests(pattern: str) -> None:
    """A budget entry for a file that no longer exists would hide nothing but rot: each names a test file."""
    assert (HERE.parent / pattern.split("::")[0]).is_file(), pattern
