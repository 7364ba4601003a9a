"""Layout rules of the project brief, checked on the source with ``ast`` (no import of the package needed):

- no module in vbct/ over MAX_MODULE_LINES lines;
- no function or method over MAX_FUNCTION_LINES lines (``def`` line to last line, docstring included; a nested
  function counts for itself and inside its parent);
- no import cycle among vbct modules.

Cycles are taken over *every* import, wherever it sits (module level, class body, function body): a
module that imports another inside a function still depends on it, and moving an import into a function
hides a cycle from the interpreter without removing it (cli <-> viewer and gl <-> shaders were such cycles).
An import inside a function stays the way to defer a heavy or optional dependency, as long as it closes no
cycle. Imports under ``if TYPE_CHECKING:`` never run and are left out. ``from pkg import name`` is an edge to
``pkg.name`` when that is a module of ours, else to ``pkg``; the implicit import of a parent package is not
an edge (Python initialises the parent first, so ``pkg/__init__`` importing its own submodule is no cycle).
"""

from __future__ import annotations

import ast
import itertools
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = "vbct"
MAX_MODULE_LINES = 450
MAX_FUNCTION_LINES = 60


def _modules() -> dict[str, Path]:
    """Dotted module name -> file, for every .py file of the package."""
    out = {}
    for path in sorted((ROOT / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _rel(path: Path) -> str:
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _all_imports(tree: ast.Module) -> list[ast.Import | ast.ImportFrom]:
    """Every import statement, wherever it sits, except under ``if TYPE_CHECKING:`` (never executed)."""
    skipped = {id(n) for st in ast.walk(tree) if isinstance(st, ast.If) and _is_type_checking(st.test)
               for b in st.body for n in ast.walk(b)}
    return [n for n in ast.walk(tree) if isinstance(n, ast.Import | ast.ImportFrom) and id(n) not in skipped]


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    """Absolute module named by a ``from ... import`` (relative imports resolved against ``module``)."""
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, *([node.module] if node.module else [])])


def import_edges(modules: dict[str, Path]) -> dict[tuple[str, str], str]:
    """(importer, imported) -> "file:line" of the first import statement making that edge."""
    edges: dict[tuple[str, str], str] = {}
    for mod, path in modules.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in sorted(_all_imports(tree), key=lambda n: n.lineno):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                base = _resolve(mod, path.name == "__init__.py", node)
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
            for t in targets:
                if t in modules and t != mod:
                    edges.setdefault((mod, t), f"{_rel(path)}:{node.lineno}")
    return edges


def import_graph(modules: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the package modules it imports anywhere (see the module docstring)."""
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for a, b in import_edges(modules):
        graph[a].add(b)
    return graph


def shortest_cycle(graph: dict[str, set[str]], start: str) -> list[str]:
    """The shortest import path from ``start`` back to itself (breadth first), as [start, ..., start]."""
    parent: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v]):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(parent[path[-1]])
                    return [start, *reversed(path[:-1]), start] if len(path) > 1 else [start, start]
                if w not in parent:
                    parent[w] = v
                    nxt.append(w)
        frontier = nxt
    return []


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected component with more than one module (Tarjan), each as a sorted list."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def strongconnect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strongconnect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strongconnect(v)
    return sorted(out)


def long_modules(modules: dict[str, Path], limit: int = MAX_MODULE_LINES) -> list[str]:
    out = []
    for path in modules.values():
        n = len(path.read_text().splitlines())
        if n > limit:
            out.append(f"{_rel(path)}: {n} lines")
    return out


def long_functions(modules: dict[str, Path], limit: int = MAX_FUNCTION_LINES) -> list[str]:
    out = []
    for path in modules.values():
        tree = ast.parse(path.read_text(), filename=str(path))
        owners: dict[ast.AST, str] = {}
        for parent in ast.walk(tree):
            for child in ast.iter_child_nodes(parent):
                if isinstance(parent, ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
                    owners[child] = f"{owners.get(parent, '')}{parent.name}."
                else:
                    owners[child] = owners.get(parent, "")
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1
                if n > limit:
                    out.append(f"{_rel(path)}:{node.lineno}:{owners.get(node, '')}{node.name}: {n} lines")
    return out


# --- the checks ---------------------------------------------------------------------------------------------
def test_no_module_over_the_line_limit() -> None:
    bad = long_modules(MODULES)
    assert not bad, f"modules over {MAX_MODULE_LINES} lines (split them by job):\n" + "\n".join(bad)


def test_no_function_over_the_line_limit() -> None:
    bad = long_functions(MODULES)
    assert not bad, f"functions over {MAX_FUNCTION_LINES} lines (break them up):\n" + "\n".join(bad)


def test_no_import_cycles() -> None:
    edges = import_edges(MODULES)
    graph = import_graph(MODULES)
    lines = []
    for component in find_cycles(graph):
        cycle = shortest_cycle(graph, component[0])
        steps = ", ".join(f"{a} -> {b} ({edges[a, b]})" for a, b in itertools.pairwise(cycle))
        lines.append(f"{' <-> '.join(component)}\n    e.g. {steps}")
    assert not lines, "import cycles (imports inside functions count):\n" + "\n".join(lines)


# --- the checkers themselves must be able to fail ----------------------------------------------------------
def _write(root: Path, files: dict[str, str]) -> dict[str, Path]:
    mods = {}
    for name, text in files.items():
        path = root / (name.replace(".", "/") + ".py")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        mods[name.removesuffix(".__init__")] = path
    return mods


def test_cycle_checker_finds_cycles_through_deferred_imports(tmp_path: Path) -> None:
    mods = _write(tmp_path, {
        "pkg.__init__": "from pkg import a\n",  # a package importing its own submodule: no cycle
        "pkg.a": "from pkg.b import f\n",
        "pkg.b": "from . import c\n",  # relative: pkg.c
        "pkg.c": "import pkg.a\n",  # closes a -> b -> c -> a
        "pkg.d": "def f():\n    from pkg import e\n",  # inside a function: still a dependency
        "pkg.e": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg import g\nfrom pkg.d import f\n",
        "pkg.g": "try:\n    from pkg import h\nexcept ImportError:\n    h = None\n",
        "pkg.h": "class K:\n    from pkg import g\n",
    })
    graph = import_graph(mods)
    assert graph["pkg"] == {"pkg.a"} and graph["pkg.b"] == {"pkg.c"} and graph["pkg.e"] == {"pkg.d"}
    assert find_cycles(graph) == [["pkg.a", "pkg.b", "pkg.c"], ["pkg.d", "pkg.e"], ["pkg.g", "pkg.h"]]
    assert shortest_cycle(graph, "pkg.a") == ["pkg.a", "pkg.b", "pkg.c", "pkg.a"]
    assert import_edges(mods)["pkg.d", "pkg.e"].endswith("d.py:2")


def test_size_checkers_flag_what_is_over_the_limit(tmp_path: Path) -> None:
    body = "\n".join(f"    x{i} = {i}" for i in range(60))
    mods = _write(tmp_path, {
        "big": "\n" * 451,
        "fine": "def ok():\n" + "\n".join(f"    x{i} = {i}" for i in range(59)) + "\n",  # exactly 60 lines
        "long": f"class C:\n    def method(self):\n    {body.replace(chr(10), chr(10) + '    ')}\n",
    })
    assert long_modules(mods) == [f"{mods['big']}: 451 lines"]
    bad = long_functions(mods)
    assert len(bad) == 1 and bad[0].endswith("C.method: 61 lines"), bad
