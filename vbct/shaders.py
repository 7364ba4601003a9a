"""GLSL loading from shaders/ with ``#include "file"`` and compile errors mapped back to file:line.

Every included file gets its own block of line numbers through ``#line <file-id * LINE_STRIDE + line>``, so
the driver's "0:<line>(<col>)" (Mesa) or "0(<line>)" (NVIDIA) positions translate back to file and line.
(The ``#line <line> <source-string>`` form is not enough: Mesa drops the source-string number from some
semantic errors and reports them as string 0.)
"""

from __future__ import annotations

import re
from pathlib import Path

import moderngl

from vbct.errors import ShaderError
from vbct.paths import shader_dir

LINE_STRIDE = 100_000
_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*$')
_MESA_POS = re.compile(r"\b(\d+):(\d+)\((\d+)\)")
_NV_POS = re.compile(r"\b(\d+)\((\d+)\)\s*:")


def glsl_version(ctx: moderngl.Context) -> int:
    """The GLSL version shaders are compiled as: 460 where the context is 4.6, else 450."""
    return 460 if ctx.version_code >= 460 else 450


class ShaderSource:
    """A stage's source with #includes expanded; ``files[i]`` is the file behind source-string number i."""

    def __init__(self, root: Path, name: str, defines: dict[str, object], version: int,
                 aliases: dict[str, str] | None = None) -> None:
        self.root = root
        self.aliases = aliases or {}  # virtual include names, e.g. "structure.glsl" -> "structures/dense.glsl"
        self.files: list[str] = []
        header = [f"#version {version} core"]
        header += [f"#define {k} {_glsl_literal(v)}" for k, v in sorted(defines.items())]
        body = self._expand(name, [])
        self.text = "\n".join(header) + "\n" + body

    def _file_id(self, name: str) -> int:
        if name not in self.files:
            self.files.append(name)
        return self.files.index(name)

    def _expand(self, name: str, stack: list[str]) -> str:
        name = self.aliases.get(name, name)
        if name in stack:
            raise ShaderError(f"shaders/{name}: circular #include ({' -> '.join([*stack, name])})")
        path = self.root / name
        if not path.is_file():
            where = f" (included from shaders/{stack[-1]})" if stack else ""
            raise ShaderError(f"shaders/{name}: file not found{where}")
        fid = self._file_id(name)
        out = [f"#line {fid * LINE_STRIDE + 1}"]
        for number, line in enumerate(path.read_text().splitlines(), start=1):
            m = _INCLUDE.match(line)
            if m:
                out.append(self._expand(m.group(1), [*stack, name]))
                out.append(f"#line {fid * LINE_STRIDE + number + 1}")
            elif line.lstrip().startswith("#version"):
                out.append("")  # the loader writes the one #version line; keep line numbers stable
            else:
                out.append(line)
        return "\n".join(out)

    def map_message(self, message: str) -> str:
        def where(encoded: str) -> str:
            fid, line = divmod(int(encoded), LINE_STRIDE)
            return f"shaders/{self._name(fid)}:{line}"

        def mesa(m: re.Match[str]) -> str:
            return f"{where(m.group(2))}({m.group(3)})"

        def nvidia(m: re.Match[str]) -> str:
            return f"{where(m.group(2))} :"

        if _MESA_POS.search(message):
            return _MESA_POS.sub(mesa, message)
        return _NV_POS.sub(nvidia, message)

    def _name(self, fid: int) -> str:
        return self.files[fid] if 0 <= fid < len(self.files) else f"<source {fid}>"


def _glsl_literal(value: object) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    return str(value)


# Every (stage files, defines, aliases) compiled from the project's shaders/ in this process, in the form of
# vbct.gl_limits.Variant's fields: tests/test_gl_limits.py checks that VARIANTS lists each of them.
COMPILED_VARIANTS: set[tuple[tuple[str, ...], tuple, tuple]] = set()


class ShaderLibrary:
    """Compiles and caches programs by (stage files, defines)."""

    def __init__(self, ctx: moderngl.Context, root: Path | None = None) -> None:
        self.ctx = ctx
        self.root = root or shader_dir()
        self.version = glsl_version(ctx)
        self._cache: dict[tuple, moderngl.Program | moderngl.ComputeShader] = {}

    def source(self, name: str, defines: dict[str, object] | None = None,
               aliases: dict[str, str] | None = None) -> ShaderSource:
        return ShaderSource(self.root, name, defines or {}, self.version, aliases)

    def program(self, vertex: str, fragment: str | None = None, geometry: str | None = None,
                defines: dict[str, object] | None = None, aliases: dict[str, str] | None = None
                ) -> moderngl.Program:
        defines = defines or {}
        aliases = aliases or {}
        key = ("program", vertex, fragment, geometry, tuple(sorted(defines.items())), tuple(sorted(aliases.items())))
        if key not in self._cache:
            self._record(tuple(f for f in (vertex, fragment, geometry) if f), defines, aliases)
            stages = {"vertex_shader": vertex, "fragment_shader": fragment, "geometry_shader": geometry}
            sources = {k: self.source(v, defines, aliases) for k, v in stages.items() if v}
            try:
                self._cache[key] = self.ctx.program(**{k: s.text for k, s in sources.items()})
            except Exception as exc:  # moderngl reports compile and link errors as plain Exception
                raise ShaderError(_explain(exc, sources)) from None
        return self._cache[key]  # type: ignore[return-value]

    def compute(self, name: str, defines: dict[str, object] | None = None,
                aliases: dict[str, str] | None = None) -> moderngl.ComputeShader:
        defines = defines or {}
        aliases = aliases or {}
        key = ("compute", name, tuple(sorted(defines.items())), tuple(sorted(aliases.items())))
        if key not in self._cache:
            self._record((name,), defines, aliases)
            src = self.source(name, defines, aliases)
            try:
                self._cache[key] = self.ctx.compute_shader(src.text)
            except Exception as exc:
                raise ShaderError(_explain(exc, {"compute_shader": src})) from None
        return self._cache[key]  # type: ignore[return-value]

    def _record(self, stages: tuple[str, ...], defines: dict[str, object], aliases: dict[str, str]) -> None:
        # Only the project's own variants: an alias to a file outside shaders/ (a plug-in registered from elsewhere,
        # as tests/test_plugin.py does) is that plug-in's business, not the limits table's.
        root = shader_dir().resolve()
        if self.root == shader_dir() and all((root / target).resolve().is_relative_to(root)
                                              for target in aliases.values()):
            COMPILED_VARIANTS.add((stages, tuple(sorted(defines.items())), tuple(sorted(aliases.items()))))

    def release(self) -> None:
        for prog in self._cache.values():
            prog.release()
        self._cache.clear()


def _explain(exc: Exception, sources: dict[str, ShaderSource]) -> str:
    message = str(exc)
    # moderngl names the failing stage ("GLSL Compiler failed\n\nfragment_shader\n====..."); source-string
    # numbers are per stage, so map with that stage's file table.
    for stage, src in sources.items():
        if stage in message:
            return "GLSL compile error: " + src.map_message(message).strip()
    names = ", ".join(f"shaders/{s.files[0]}" for s in sources.values())
    return f"GLSL link error ({names}): " + message.strip()
