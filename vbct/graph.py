"""The render graph: passes ordered by what they read and write, checked before the first frame.

Built from the shared passes (vbct.passes.registry: each pass class says when a frame needs it) and the
structure's own passes. ``RenderGraph`` orders them so that every pass runs after the writers of what it reads
(ties keep the given order), and refuses a graph in which a pass reads a resource nothing writes, two passes
write one resource, a written resource goes unread (except the graph's declared outputs and resources a pass
merely ``provides``), or a pass's code reads or writes a name it does not declare (found in its source before
the first frame; ``Frame.read``/``write`` check again while it runs). Errors name the pass and the resource.
"""

from __future__ import annotations

import ast
import inspect
import textwrap
from collections.abc import Callable, Iterator, Sequence
from contextlib import AbstractContextManager, nullcontext
from typing import Any

from vbct.passes.base import Frame, GraphError, RenderPass


class RenderGraph:
    def __init__(self, passes: Sequence[RenderPass], outputs: tuple[str, ...] = ("hdr",)) -> None:
        self.outputs = outputs
        self.passes = _ordered(list(passes))
        _check(self.passes, outputs)

    def __iter__(self) -> Iterator[RenderPass]:
        return iter(self.passes)

    def __len__(self) -> int:
        return len(self.passes)

    def names(self) -> list[str]:
        return [p.name for p in self.passes]

    def find(self, name: str) -> RenderPass | None:
        return next((p for p in self.passes if p.name == name), None)

    def run(self, frame: Frame, section: Callable[[RenderPass], AbstractContextManager[Any]] | None = None
            ) -> dict[str, bool]:
        """Execute every pass in order on ``frame`` (each inside ``section(pass)``, e.g. a timer); returns
        pass name -> whether it had work to do."""
        ran: dict[str, bool] = {}
        try:
            for p in self.passes:
                frame.running = p
                with section(p) if section is not None else nullcontext():
                    ran[p.name] = bool(p.execute(frame))
        finally:
            frame.running = None
        return ran


def _writers(passes: list[RenderPass]) -> dict[str, RenderPass]:
    out: dict[str, RenderPass] = {}
    for p in passes:
        for r in (*p.writes, *p.provides):
            if r in out:
                raise GraphError(f"passes '{out[r].name}' and '{p.name}' both write '{r}'")
            out[r] = p
    return out


def _ordered(passes: list[RenderPass]) -> list[RenderPass]:
    writers = _writers(passes)
    for p in passes:
        for r in p.reads:
            if r not in writers:
                raise GraphError(f"pass '{p.name}' reads '{r}', which no pass in the graph writes")
    order: list[RenderPass] = []
    state: dict[int, str] = {}

    def visit(p: RenderPass, chain: list[str]) -> None:
        key = id(p)
        if state.get(key) == "done":
            return
        if state.get(key) == "open":
            raise GraphError(f"passes form a cycle: {' -> '.join([*chain, p.name])}")
        state[key] = "open"
        for r in p.reads:
            visit(writers[r], [*chain, p.name])
        state[key] = "done"
        order.append(p)

    for p in passes:
        visit(p, [])
    return order


def _frame_accesses(fn: Any, depth: int = 0, seen: set[int] | None = None) -> set[tuple[str, str]]:
    """("read"|"write", name) for every ``frame.read("name")`` / ``frame.write("name", ...)`` with a literal
    name in ``fn``, following ``self.method(frame, ...)`` calls two levels deep: what a pass touches, known
    before it runs."""
    seen = seen if seen is not None else set()
    target = getattr(fn, "__func__", fn)
    if id(target) in seen or depth > 2:
        return set()
    seen.add(id(target))
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(target)))
    except (OSError, TypeError, SyntaxError):
        return set()
    found: set[tuple[str, str]] = set()
    owner = getattr(fn, "__self__", None)
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)):
            continue
        f = node.func
        if (f.attr in ("read", "write") and isinstance(f.value, ast.Name) and f.value.id == "frame" and node.args
                and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            found.add((f.attr, node.args[0].value))
        elif (owner is not None and isinstance(f.value, ast.Name) and f.value.id == "self"
              and any(isinstance(a, ast.Name) and a.id == "frame" for a in node.args)):
            method = getattr(owner, f.attr, None)
            if callable(method):
                found |= _frame_accesses(method, depth + 1, seen)
    return found


def _check_accesses(p: RenderPass) -> None:
    """A pass whose code reads or writes a resource it does not declare fails here, before any frame."""
    code = [p.execute, *([p._run] if hasattr(p, "_run") else [])]  # StructurePass runs a structure method
    for fn in code:
        for kind, name in sorted(_frame_accesses(fn)):
            declared = p.reads if kind == "read" else (*p.writes, *p.provides)
            if name not in declared:
                raise GraphError(f"pass '{p.name}' {kind}s '{name}', which it does not declare in its "
                                 f"{'reads' if kind == 'read' else 'writes'}")


def _check(passes: list[RenderPass], outputs: tuple[str, ...]) -> None:
    for p in passes:
        _check_accesses(p)
    read = {r for p in passes for r in p.reads}
    written = {r for p in passes for r in p.writes}
    for name in outputs:
        if name not in written:
            raise GraphError(f"no pass writes the graph output '{name}'")
    for p in passes:
        unread = [r for r in p.writes if r not in read and r not in outputs]
        if unread:
            raise GraphError(f"pass '{p.name}' writes {', '.join(repr(r) for r in unread)}, which no pass reads")
