"""The pass clock: per-pass milliseconds of each frame.

Two clocks, picked from the driver (``PassClock.name``, recorded in every measurement file):

- ``finish+perf_counter`` (llvmpipe, softpipe): ``glFinish`` around each pass and the CPU's clock. llvmpipe's
  timer queries are wrong (compute reports 1 ns, draws ~30x low), and on a CPU rasterizer the finish costs
  nothing the frame would not wait for anyway.
- ``gl_timer`` (GPUs): one 64-bit ``GL_TIME_ELAPSED`` query per pass through raw GL (moderngl's query is
  32-bit and saturates at 4.29 s), kept in a ring of per-frame slots. A frame's results are read when a later
  frame starts, and only once ``GL_QUERY_RESULT_AVAILABLE`` says so: timing never waits for the GPU. When every
  slot is still in flight the ring grows by one slot instead of waiting. ``flush()`` (the harness, after its
  last frame) is the one place that waits.

``end_frame`` returns a :class:`FrameTimes` whose ``passes`` dict is filled in place when its results arrive
(at once for the finish clock), so a ``FrameResult`` holding that dict shows its times once they are known.
"""

from __future__ import annotations

import ctypes
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from vbct.gl_raw import raw_gl

GL_TIME_ELAPSED = 0x88BF
GL_QUERY_RESULT = 0x8866
GL_QUERY_RESULT_AVAILABLE = 0x8867
FINISH_CLOCK, TIMER_CLOCK = "finish+perf_counter", "gl_timer"
RING_DEPTH = 2  # double-buffered: frame i's queries are read while frame i+1 is recorded


@dataclass
class FrameTimes:
    """One frame's pass times: ``passes`` (name -> ms, skipped passes left out) is filled when they arrive."""

    passes: dict[str, float] = field(default_factory=dict)
    pending: bool = False
    on_resolve: list[Callable[[FrameTimes], None]] = field(default_factory=list)

    @property
    def total_ms(self) -> float:
        return sum(self.passes.values())

    def resolve(self, times: dict[str, float]) -> None:
        self.passes.clear()
        self.passes.update(times)
        self.pending = False
        for fn in self.on_resolve:
            fn(self)


@dataclass
class _Slot:
    """One frame's queries: a pool of GL query names reused frame after frame, and which pass each timed."""

    ids: list[int] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    skipped: frozenset[str] = frozenset()
    target: FrameTimes | None = None


class TimerRing:
    """Double-buffered 64-bit ``GL_TIME_ELAPSED`` queries (module docstring). Counters for the tests and the
    JSON: ``queries`` (GL query objects made), ``slots`` (frames the ring holds), ``max_in_flight`` and
    ``waits`` (blocking reads; only ``flush`` makes them)."""

    def __init__(self, depth: int = RING_DEPTH) -> None:
        self._gl = raw_gl()
        self._free: deque[_Slot] = deque(_Slot() for _ in range(depth))
        self._pending: deque[_Slot] = deque()
        self._current: _Slot | None = None
        self.queries = self.waits = self.max_in_flight = 0
        self.slots = depth

    def begin_frame(self) -> None:
        self.collect()
        if not self._free:  # every slot still in flight: grow rather than wait for the GPU
            self._free.append(_Slot())
            self.slots += 1
        self._current = self._free.popleft()
        self._current.names = []

    @contextmanager
    def section(self, name: str) -> Iterator[None]:
        slot = self._current
        if slot is None:
            raise RuntimeError("PassClock.section outside begin_frame/end_frame")
        i = len(slot.names)
        if i == len(slot.ids):
            q = ctypes.c_uint(0)
            self._gl.glGenQueries(1, ctypes.byref(q))
            slot.ids.append(q.value)
            self.queries += 1
        slot.names.append(name)
        self._gl.glBeginQuery(GL_TIME_ELAPSED, ctypes.c_uint(slot.ids[i]))
        try:
            yield
        finally:
            self._gl.glEndQuery(GL_TIME_ELAPSED)

    def end_frame(self, skipped: list[str]) -> FrameTimes:
        slot, self._current = self._current, None
        assert slot is not None, "end_frame without begin_frame"
        slot.skipped, slot.target = frozenset(skipped), FrameTimes(pending=True)
        self._pending.append(slot)
        self.max_in_flight = max(self.max_in_flight, len(self._pending))
        return slot.target

    def _available(self, qid: int) -> bool:
        v = ctypes.c_uint(0)
        self._gl.glGetQueryObjectuiv(ctypes.c_uint(qid), GL_QUERY_RESULT_AVAILABLE, ctypes.byref(v))
        return bool(v.value)

    def _read(self, slot: _Slot) -> None:
        times: dict[str, float] = {}
        ns = ctypes.c_uint64(0)
        for qid, name in zip(slot.ids, slot.names, strict=False):
            self._gl.glGetQueryObjectui64v(ctypes.c_uint(qid), GL_QUERY_RESULT, ctypes.byref(ns))
            if name not in slot.skipped:
                times[name] = times.get(name, 0.0) + ns.value / 1e6
        assert slot.target is not None
        slot.target.resolve(times)
        slot.target = None
        self._free.append(slot)

    def collect(self) -> int:
        """Read every finished frame, oldest first, without waiting; returns how many were read."""
        done = 0
        while self._pending:
            slot = self._pending[0]
            if not all(self._available(q) for q in slot.ids[:len(slot.names)]):
                break
            self._read(self._pending.popleft())
            done += 1
        return done

    def flush(self) -> None:
        """Wait for every frame in flight (after the measured frames; never inside a frame)."""
        while self._pending:
            slot = self._pending.popleft()
            if not all(self._available(q) for q in slot.ids[:len(slot.names)]):
                self.waits += 1
            self._read(slot)

    @property
    def in_flight(self) -> int:
        return len(self._pending)

    def release(self) -> None:
        self.flush()
        for slot in self._free:
            if slot.ids:
                arr = (ctypes.c_uint * len(slot.ids))(*slot.ids)
                self._gl.glDeleteQueries(len(slot.ids), arr)
            slot.ids = []


class PassClock:
    """Times the passes of a frame: ``begin_frame``, ``section(name)`` per pass, ``end_frame(skipped)``."""

    def __init__(self, ctx: Any, caps: Any, force: str | None = None) -> None:
        self.ctx = ctx
        self.name = force or (FINISH_CLOCK if caps.is_llvmpipe else TIMER_CLOCK)
        if self.name not in (FINISH_CLOCK, TIMER_CLOCK):
            raise ValueError(f"unknown clock '{self.name}' (use {FINISH_CLOCK} or {TIMER_CLOCK})")
        self.ring = TimerRing() if self.name == TIMER_CLOCK else None
        self.times: dict[str, float] = {}  # the finish clock's current frame

    def begin_frame(self) -> None:
        self.times = {}
        if self.ring is not None:
            self.ring.begin_frame()

    @contextmanager
    def section(self, name: str) -> Iterator[None]:
        if self.ring is not None:
            with self.ring.section(name):
                yield
            return
        self.ctx.finish()
        t0 = time.perf_counter()
        yield
        self.ctx.finish()
        self.times[name] = self.times.get(name, 0.0) + (time.perf_counter() - t0) * 1000.0

    def end_frame(self, skipped: list[str]) -> FrameTimes:
        if self.ring is not None:
            return self.ring.end_frame(skipped)
        return FrameTimes({k: v for k, v in self.times.items() if k not in skipped})

    def flush(self) -> None:
        """Every frame's times known (waits for the GPU on the timer clock; nothing to do on the finish one)."""
        if self.ring is not None:
            self.ring.flush()

    def stats(self) -> dict[str, Any]:
        """What the JSON records about the clock itself."""
        if self.ring is None:
            return {"name": self.name}
        r = self.ring
        return {"name": self.name, "ring_slots": r.slots, "queries": r.queries, "max_in_flight": r.max_in_flight,
                "waits": r.waits}

    def release(self) -> None:
        if self.ring is not None:
            self.ring.release()
