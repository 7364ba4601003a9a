"""Skip accounting: every test that may skip is named in a budget, with why and how many; a run fails (exit
status 1) when a test skips that no entry names, when more skip under an entry than it allows, or, with
CI=true, when an entry not allowed in CI skips at all (CI installs xvfb and the reference extras, so there a
viewer or Mitsuba skip means the check silently did not run).

Registered by tests/conftest.py with the project's budget; tests/test_skip_budget.py runs it on generated
test directories.
"""

from __future__ import annotations

import fnmatch
import os
import re
from dataclasses import dataclass

import pytest


@dataclass(frozen=True)
class ExpectedSkip:
    reason: str  # regular expression the skip message must contain (re.search)
    count: int  # at most this many skips under this entry
    in_ci: bool = True  # may it skip when CI=true?


def _reason(report: pytest.CollectReport | pytest.TestReport) -> str:
    longrepr = report.longrepr
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2]).removeprefix("Skipped: ")
    return str(longrepr)


def violations(skips: list[tuple[str, str]], budget: dict[str, ExpectedSkip], ci: bool) -> list[str]:
    """What is wrong with these (node id, reason) skips under ``budget`` (node-id fnmatch pattern -> entry)."""
    used = dict.fromkeys(budget, 0)
    out = []
    for nodeid, reason in skips:
        entry = next((p for p, e in budget.items() if fnmatch.fnmatchcase(nodeid, p) and re.search(e.reason, reason)),
                     None)
        if entry is None:
            out.append(f"{nodeid}: skipped ({reason}) but no entry of the skip budget names it")
        elif ci and not budget[entry].in_ci:
            out.append(f"{nodeid}: skipped ({reason}), which is not allowed under CI=true")
        else:
            used[entry] += 1
    out += [f"{p}: {n} skips, budget {budget[p].count}" for p, n in used.items() if n > budget[p].count]
    return out


class SkipBudget:
    """The pytest plugin: collects skips from collection (module-level importorskip) and from test reports."""

    def __init__(self, budget: dict[str, ExpectedSkip], ci: bool | None = None) -> None:
        self.budget = budget
        self.ci = os.environ.get("CI", "").lower() == "true" if ci is None else ci
        self.skips: list[tuple[str, str]] = []

    def _record(self, report: pytest.CollectReport | pytest.TestReport) -> None:
        if report.skipped and not hasattr(report, "wasxfail"):
            self.skips.append((report.nodeid, _reason(report)))

    def pytest_collectreport(self, report: pytest.CollectReport) -> None:
        self._record(report)

    def pytest_runtest_logreport(self, report: pytest.TestReport) -> None:
        self._record(report)

    def pytest_sessionfinish(self, session: pytest.Session) -> None:
        if violations(self.skips, self.budget, self.ci) and session.exitstatus == pytest.ExitCode.OK:
            session.exitstatus = pytest.ExitCode.TESTS_FAILED

    def pytest_terminal_summary(self, terminalreporter) -> None:
        bad = violations(self.skips, self.budget, self.ci)
        if bad:
            terminalreporter.section("skip budget exceeded", sep="=", red=True, bold=True)
            for line in bad:
                terminalreporter.line(line, red=True)
            terminalreporter.line("(tests/conftest.py SKIP_BUDGET names every skip allowed; CI=true allows fewer)")
