"""Ships the top-level shaders/ and scenes/ folders inside the package (vbct/shaders, vbct/scenes).

They live at the top of the repository so they are easy to find and edit; vbct.paths looks in the checkout
first and in the installed package second. Everything else is in pyproject.toml.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.command.sdist import sdist

ROOT = Path(__file__).resolve().parent
SHIPPED = ("shaders", "scenes")


def _copy_tree(src: Path, dst: Path) -> list[str]:
    out = []
    for f in sorted(src.rglob("*")):
        if f.is_file() and "__pycache__" not in f.parts:
            target = dst / f.relative_to(src)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, target)
            out.append(str(target))
    return out


class BuildPyWithData(build_py):
    """build_py that also copies shaders/ and scenes/ into <build_lib>/vbct/ (non-editable installs, wheels)."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return  # editable installs read them from the checkout (vbct.paths)
        self._shipped: list[str] = []
        for name in SHIPPED:
            src = ROOT / name
            if src.is_dir():
                self._shipped += _copy_tree(src, Path(self.build_lib) / "vbct" / name)

    def get_outputs(self, include_bytecode: bool = True) -> list[str]:
        return [*super().get_outputs(include_bytecode), *getattr(self, "_shipped", [])]


class SdistWithData(sdist):
    """sdist that carries shaders/ and scenes/ so a wheel built from it ships them too."""

    def make_release_tree(self, base_dir: str, files: list[str]) -> None:
        super().make_release_tree(base_dir, files)
        for name in SHIPPED:
            src = ROOT / name
            if src.is_dir():
                _copy_tree(src, Path(base_dir) / name)


setup(cmdclass={"build_py": BuildPyWithData, "sdist": SdistWithData})
