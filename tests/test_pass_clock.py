"""The GPU pass clock (vbct.pass_clock): 64-bit GL_TIME_ELAPSED queries in a ring of per-frame slots, read a
frame later and only when available. It runs here on llvmpipe, whose timer values are wrong (compute reports
1 ns), so the tests check the bookkeeping -- which queries are issued, when they resolve, that the ring reuses
its query objects and grows instead of waiting -- and never the values beyond "finite and >= 0"."""

from __future__ import annotations

import math

import moderngl
import pytest

from vbct.gl import Gpu, create_headless_context
from vbct.harness import Plan, measure
from vbct.pass_clock import RING_DEPTH, TimerRing
from vbct.renderer import Renderer
from vbct.scene.builtin import cornell
from vbct.settings import RenderSettings


def test_frames_resolve_one_frame_later_and_reuse_the_ring() -> None:
    gpu = Gpu.create(clock="gl_timer")
    try:
        with Renderer(cornell(), RenderSettings.create("dense", width=32, height=32, voxels=16), gpu=gpu) as r:
            results = []
            for _ in range(6):
                results.append(r.render(time=0.0))  # read back: this frame's GPU work is finished ...
                # ... but its queries are read only when the next frame starts (double-buffered)
                assert [x.pending for x in results] == [False] * (len(results) - 1) + [True]
            ring = gpu.clock.ring
            assert ring is not None and ring.waits == 0 and ring.slots == RING_DEPTH
            most = max(len(r.passes) + len(r.skipped) for r in results)
            assert ring.queries <= RING_DEPTH * most  # query objects are reused, not made per frame
            gpu.clock.flush()
            assert not results[-1].pending
            for res in results:
                ran = {p.name for p in r.passes} - set(res.skipped)
                assert set(res.passes) == ran  # every pass that ran has a time; skipped ones have none
                assert all(math.isfinite(v) and v >= 0.0 for v in res.passes.values())
                assert res.frame_ms == pytest.approx(sum(res.passes.values()))
            assert "voxelize" in results[0].passes and "voxelize" in results[1].skipped  # built once
            m = measure(r, Plan("still", frames=2, warmup=0)).as_dict()  # the harness flushes after its frames
            assert m["clock"] == "gl_timer" and m["clock_stats"]["waits"] == 0
            assert all(p["ran"] == 2 for p in m["passes"].values())
    finally:
        gpu.release()
        gpu.ctx.release()


_VS = ("#version 450\nvoid main() { "
       "gl_Position = vec4(vec2((gl_VertexID & 1) * 4 - 1, (gl_VertexID & 2) * 2 - 1), 0, 1); }")
_FS = ("#version 450\nout vec4 c;\nvoid main() { float s = 0.0; for (int i = 0; i < 64; i++) "
       "s += sin(float(i) + gl_FragCoord.x); c = vec4(s); }")


def test_the_ring_grows_instead_of_waiting_for_the_gpu() -> None:
    """Frames issued faster than the GPU finishes them: llvmpipe queues each 512^2 draw (~50 ms) and returns
    at once, so when the next frame starts the previous queries are still unavailable. A clock that waited
    there would never have more than one frame in flight; the ring takes a new slot instead."""
    ctx = create_headless_context()
    try:
        fbo = ctx.simple_framebuffer((512, 512), components=4, dtype="f4")
        fbo.use()
        prog = ctx.program(vertex_shader=_VS, fragment_shader=_FS)
        vao = ctx.vertex_array(prog, [])
        ring = TimerRing()
        frames = []
        for _ in range(5):
            ring.begin_frame()
            with ring.section("draw"):
                vao.render(moderngl.TRIANGLES, vertices=3)
            with ring.section("skipped"):
                pass
            frames.append(ring.end_frame(["skipped"]))
        assert ring.max_in_flight >= 2 and ring.slots == max(RING_DEPTH, ring.max_in_flight)
        assert ring.queries == 2 * ring.slots  # two queries per slot, made once
        ring.flush()  # the one place that waits
        assert not ring.in_flight and all(not f.pending for f in frames)
        assert all(set(f.passes) == {"draw"} and f.passes["draw"] >= 0.0 for f in frames)
        ring.release()
        for v in (vao, prog, fbo):
            v.release()
    finally:
        ctx.release()
