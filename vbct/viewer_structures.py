"""Structures kept alive between switches (the viewer's dense <-> clipmap <-> svo <-> none): a Renderer given a
StructureCache hands the structure it stops using to ``keep`` instead of releasing it, and asks ``obtain``
before building one. Least recently used structures are evicted when a build would exceed the GPU memory
budget (GpuMemory refuses the allocation before the GL object exists; the cache then frees the oldest and
retries), so switching back is instant while the budget holds.

One structure per name is kept: structures of one kind allocate while running under the renderer's namespace
and their name as group (SVO list buffers), so two of one kind must not be alive at once.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from vbct.errors import MemoryBudgetError


@dataclass
class Kept:
    structure: Any
    voxel: Any  # the structure's settings it was built with
    build_ms: float  # constructor wall time


class StructureCache:
    """Called by the Renderer inside its ``structure`` memory subscope."""

    def __init__(self) -> None:
        self.kept: OrderedDict[str, Kept] = OrderedDict()  # least recently used first
        self.build_ms: dict[str, float] = {}  # name -> constructor wall ms of its last build
        self.last_built: str | None = None  # name built by the last obtain (None: taken from the cache)
        self.evicted: list[str] = []

    def keep(self, structure: Any, voxel: Any) -> None:
        self._drop(structure.name)
        self.kept[structure.name] = Kept(structure, voxel, self.build_ms.get(structure.name, 0.0))

    def obtain(self, name: str, voxel: Any, build: Callable[[], Any]) -> Any:
        """The kept structure of ``name`` when its settings equal ``voxel``, else a new one (evicting least
        recently used structures while the budget refuses it)."""
        kept = self.kept.pop(name, None)
        if kept is not None and kept.voxel == voxel:
            self.last_built = None
            return kept.structure
        if kept is not None:
            kept.structure.release()
        while True:
            t0 = time.perf_counter()
            try:
                structure = build()
            except MemoryBudgetError:  # the failed constructor has freed what it made (VoxelStructure)
                if not self.evict_oldest():
                    raise
                continue
            self.build_ms[name] = (time.perf_counter() - t0) * 1000.0
            self.last_built = name
            return structure

    def evict_oldest(self) -> bool:
        if not self.kept:
            return False
        name, kept = self.kept.popitem(last=False)
        kept.structure.release()
        self.evicted.append(name)
        return True

    def _drop(self, name: str) -> None:
        kept = self.kept.pop(name, None)
        if kept is not None:
            kept.structure.release()

    def bytes(self) -> dict[str, int]:
        return {name: k.structure.memory_bytes() for name, k in self.kept.items()}

    def release_all(self) -> None:
        while self.evict_oldest():
            pass
        self.evicted.clear()

