"""The render graph: ordering by declared resources, build-time checks naming the pass and the resource, and a
graph that follows the settings (no cone trace for terms that are off)."""

from __future__ import annotations

import pytest

from vbct.graph import RenderGraph
from vbct.passes.base import Frame, GraphError, RenderPass
from vbct.renderer import Renderer, RenderSettings
from vbct.scene.builtin import closed_box


class _Pass(RenderPass):
    def __init__(self, name: str, reads: tuple[str, ...] = (), writes: tuple[str, ...] = ()) -> None:
        self.name, self.reads, self.writes = name, reads, writes

    def execute(self, frame: Frame) -> bool:
        for r in self.reads:
            frame.read(r)
        for w in self.writes:
            frame.write(w, self.name)
        return True


class _ReadsGbufferUndeclared(RenderPass):
    name = "sneaky"
    writes = ("hdr",)

    def __init__(self) -> None:
        pass

    def execute(self, frame: Frame) -> bool:
        frame.write("hdr", frame.read("gbuffer"))
        return True


def _frame() -> Frame:
    scene = closed_box()
    return Frame(time=0.0, camera=scene.camera, size=(8, 8))


def test_passes_run_after_the_writers_of_what_they_read() -> None:
    c = _Pass("c", reads=("b",), writes=("hdr",))
    b = _Pass("b", reads=("a",), writes=("b",))
    a = _Pass("a", writes=("a",))
    graph = RenderGraph([c, b, a])
    assert graph.names() == ["a", "b", "c"]
    frame = _frame()
    assert graph.run(frame) == {"a": True, "b": True, "c": True}
    assert frame.resources["hdr"] == "c"


def test_undeclared_read_fails_at_build_time_naming_pass_and_resource() -> None:
    with pytest.raises(GraphError, match="pass 'sneaky' reads 'gbuffer', which it does not declare"):
        RenderGraph([_ReadsGbufferUndeclared()])


def test_read_of_a_resource_nothing_writes_fails_at_build_time() -> None:
    with pytest.raises(GraphError, match="pass 'c' reads 'ghost', which no pass in the graph writes"):
        RenderGraph([_Pass("c", reads=("ghost",), writes=("hdr",))])


def test_unread_write_and_double_writer_fail() -> None:
    with pytest.raises(GraphError, match="pass 'a' writes 'orphan', which no pass reads"):
        RenderGraph([_Pass("a", writes=("orphan", "hdr"))])
    with pytest.raises(GraphError, match="passes 'a' and 'b' both write 'x'"):
        RenderGraph([_Pass("a", writes=("x",)), _Pass("b", writes=("x",)), _Pass("c", reads=("x",), writes=("hdr",))])
    with pytest.raises(GraphError, match="no pass writes the graph output 'hdr'"):
        RenderGraph([_Pass("a", writes=())])


def test_runtime_read_of_an_undeclared_name_fails() -> None:
    class Dynamic(_Pass):
        def execute(self, frame: Frame) -> bool:
            name = "".join(["a", "b"])  # not a literal: only the run-time check can see it
            frame.read(name)
            return True

    graph = RenderGraph([_Pass("ab", writes=("ab",)), _Pass("x", reads=("ab",), writes=("hdr",))])
    graph.passes.insert(1, Dynamic("dyn", writes=()))
    with pytest.raises(GraphError, match="pass 'dyn' reads 'ab', which it does not declare"):
        graph.run(_frame())


def test_no_cone_trace_and_no_structure_when_no_traced_term_is_on(gpu) -> None:
    settings = RenderSettings.create("dense", width=16, height=16, voxels=16, shadow_size=64, terms=("direct",))
    with Renderer(closed_box(), settings, gpu=gpu) as r:
        result = r.render()
        assert "conetrace" not in r.graph.names() and "conetrace" not in result.passes
        assert r.structure is None and "dense" not in result.memory_bytes  # nothing built that nothing reads
        r.configure(terms=("direct", "diffuse"))
        result = r.render()
        assert "conetrace" in result.passes and r.structure is not None and result.memory_bytes["dense"] > 0
        graph = r.graph
        r.configure(exposure=2.0, view="direct")  # retuned in place: same graph, no rebuild
        assert r.graph is graph and r.settings.view == "direct"
        r.configure(terms=("direct", "specular"))  # another traced set: rebuilt, structure kept
        assert r.graph is not graph and r.structure is not None
        cone = r.pass_named("conetrace")
        assert cone.trace_specular and not cone.trace_diffuse
