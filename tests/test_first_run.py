"""A first run that works: the README install line, git-ignored outputs, a closed pipe, the memory budget."""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from vbct.argtypes import memory_size
from vbct.errors import MemoryBudgetError
from vbct.gl import Gpu
from vbct.gl_memory import FALLBACK_BUDGET, default_budget, mem_available

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(REPO)}


def test_readme_install_line_works_with_and_without_sudo() -> None:
    first = re.search(r"```sh\n(.*?)\n```", (REPO / "README.md").read_text(), re.S).group(1)
    assert first.startswith('SUDO=$([ "$(id -u)" = 0 ] || echo sudo); $SUDO apt-get update && $SUDO apt-get ')
    assert "sudo apt-get" not in first  # only through $SUDO: root containers have no sudo
    packages = set(first.split("apt-get install -y ", 1)[1].split(" && ", 1)[0].split())
    # Everything the tests need from the system: EGL/Mesa, the viewer's Xvfb, Mitsuba's LLVM.
    # (libatomic1: Dr.Jit's wheel loads it, and a minimal Debian 12 such as debootstrap's or docker's lacks it)
    assert {"libegl1", "libegl-mesa0", "libgl1-mesa-dri", "libopengl0", "xvfb", "xauth", "libllvm19",
            "libatomic1", "glslang-tools", "git"} <= packages
    ci = re.search(r"^PACKAGES=\((.*)\)$", (REPO / ".ci" / "run").read_text(), re.M).group(1).split()
    assert set(ci) <= packages  # CI installs nothing the README leaves out
    # The SUDO prefix itself: empty for root, sudo otherwise (run with a faked id).
    prefix = first.split(";", 1)[0]
    for uid, expect in (("0", ""), ("1000", "sudo")):
        out = subprocess.run(["bash", "-c", f'id() {{ echo {uid}; }}; {prefix}; printf %s "$SUDO"'],
                             capture_output=True, text=True, check=True).stdout
        assert out == expect


# What Dr.Jit 1.5 does when a shared library its extension needs is missing: its ImportError handler itself
# fails with a NameError (seen on a fresh debootstrap Debian 12 without libatomic1).
BROKEN_DRJIT = """
try:
    raise ImportError("libatomic.so.1: cannot open shared object file: No such file or directory")
except ImportError:
    filename = _drjit_ext.__file__
"""


def test_mitsuba_that_does_not_import_gives_one_line(tmp_path: Path) -> None:
    """A Mitsuba whose import raises something other than ImportError: `vbct reference` says what to install in
    one line and exits 2 (no traceback), and the tests' guard skips with the same reason."""
    for name in ("mitsuba", "drjit"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text("import drjit\n" if name == "mitsuba" else BROKEN_DRJIT)
    env = {**ENV, "PYTHONPATH": f"{tmp_path}{os.pathsep}{REPO}"}
    probe = subprocess.run([sys.executable, "-c", "from vbct.mitsuba_probe import import_failure as f; print(f())"],
                           env=env, capture_output=True, text=True, check=True).stdout.strip()
    assert probe.startswith("Mitsuba 3 is installed but does not import (libatomic.so.1: cannot open")
    assert probe.endswith("apt-get install libatomic1")
    out = tmp_path / "ref.npy"
    done = subprocess.run([sys.executable, "-m", "vbct.cli", "reference", "--scene", "cornell", "--size", "8x8",
                           "--spp", "1", "--out", str(out)], env=env, capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "libatomic1" in lines[0] and "Traceback" not in done.stderr
    assert not out.exists()


@pytest.mark.parametrize(("path", "ignored"), [
    ("render.png", True), ("atrium.png", True), ("cornell.json", True), ("ref.exr", True),
    ("out/cornell/report.md", True),
    ("bench/results/report_cornell/pareto.png", False), ("bench/results/bench.json", False), ("README.md", False),
])
def test_outputs_in_the_checkout_are_git_ignored(path: str, ignored: bool) -> None:
    if not (REPO / ".git").exists():
        pytest.skip("not a git checkout (a source archive): nothing to ignore")
    if shutil.which("git") is None:
        pytest.skip("git not installed (the README install line installs it)")
    done = subprocess.run(["git", "-C", str(REPO), "check-ignore", "-q", "--no-index", path], check=False)
    assert (done.returncode == 0) == ignored


def test_closed_pipe_prints_no_traceback() -> None:
    """`vbct info --json | head -1`: the reader is gone before vbct writes."""
    p = subprocess.Popen([sys.executable, "-m", "vbct.cli", "info", "--json"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, env=ENV)
    assert p.stdout is not None and p.stderr is not None
    p.stdout.close()  # before the child has started: its first write meets a closed pipe
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) in (0, 141)
    assert "Traceback" not in err and "BrokenPipe" not in err and err == ""


# ------------------------------------------------------------------------------------------ memory budget
@pytest.mark.parametrize(("text", "value"), [("4G", 4 << 30), ("512M", 512 << 20), ("1.5K", 1536), ("65536", 65536),
                                             ("2GiB", 2 << 30), ("100MB", 100 << 20), ("unlimited", None)])
def test_memory_size_values(text: str, value: int | None) -> None:
    assert memory_size(text) == value


@pytest.mark.parametrize("text", ["", "G", "-1G", "lots", "nanM", "0"])
def test_memory_size_rejects(text: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError, match="bad memory size"):
        memory_size(text)


def _used(mem: object) -> int:
    return sum(e.bytes for e in mem.entries.values())  # type: ignore[attr-defined]


def test_budget_is_checked_before_the_gl_object_is_made(gpu: Gpu) -> None:
    mem = gpu.memory
    saved, mem.budget = mem.budget, 3 * 64 * 64 * 4  # room for exactly three 64x64 RGBA8 textures
    try:
        with mem.scope("budget_test"):
            a = mem.texture("test", "a", (64, 64), 4)
            mem.texture("test", "b", (64, 64), 4)
            mem.texture("test", "b", (64, 64), 4, replace=True)  # replacing frees its bytes first: still fits
            used = _used(mem)
            with pytest.raises(MemoryBudgetError) as info:
                mem.texture3d("test", "c", (16, 16, 17), 4)  # 1 KiB more than the room left
            assert str(info.value).startswith("test/c needs ") and "--memory-budget" in str(info.value)
            assert "c" not in mem.by_name() and _used(mem) == used  # nothing was made
            mem.texture("test", "c2", (64, 64), 4)  # the third one fits exactly
            assert a.glo > 0
            mem.release_group("test")
    finally:
        mem.budget = saved


def test_default_budget_sources(tmp_path: Path) -> None:
    (tmp_path / "meminfo").write_text("MemTotal:  16000000 kB\nMemFree: 1000 kB\nMemAvailable:   8388608 kB\n")
    assert mem_available(tmp_path / "meminfo") == 8388608 * 1024
    assert mem_available(tmp_path / "absent") is None
    software = default_budget("llvmpipe (LLVM 15.0.6, 256 bits)", set())
    available = mem_available()
    assert available is not None and "MemAvailable" in software.source
    assert abs(software.nbytes - available / 2) < 0.1 * available  # MemAvailable moves between the two reads
    assert default_budget("Some GPU", set()).nbytes == FALLBACK_BUDGET  # no extension, not software


def test_renderer_applies_the_default_budget(gpu: Gpu) -> None:
    """--memory-budget not given (AUTO_BUDGET): the Renderer asks its own context for the driver's default."""
    from vbct.argtypes import AUTO_BUDGET
    from vbct.renderer import Renderer, RenderSettings
    from vbct.scene.builtin import builtin_scene

    expected = default_budget(gpu.caps.renderer, set(gpu.ctx.extensions)).nbytes
    saved = gpu.memory.budget
    try:
        with Renderer(builtin_scene("plane"), RenderSettings.create(width=16, height=16, memory_budget=AUTO_BUDGET),
                      gpu=gpu):
            assert gpu.memory.budget is not None and abs(gpu.memory.budget - expected) < 0.1 * expected
        gpu.memory.budget = None  # a fresh Gpu: unlimited; memory_budget=None (`--memory-budget unlimited`) keeps it
        with Renderer(builtin_scene("plane"), RenderSettings.create(width=16, height=16, memory_budget=None), gpu=gpu):
            assert gpu.memory.budget is None
    finally:
        gpu.memory.budget = saved
