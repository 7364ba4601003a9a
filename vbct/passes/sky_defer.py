"""How the movers' sky volumes reach ``shadow_invalidation`` (RenderSettings ``sky_update``).

``every``: each moved box's sky volumes (vbct/passes/sky_inject.py ``with_sky_volumes``) in the frame it
moved, exactly. The 24 directions' volumes reach the scene's bounds, so that region is most of each lattice
(the atrium's dense 64^3 moving frames 124-240 -> 463-677 ms with it).

``K`` (a whole number): the sun's and point lights' volumes and the moved boxes themselves are re-injected every
frame; the sky volumes one slab at a time, and the sky maps redraw the movers in a round-robin 1/K of their tiles a
frame (vbct/passes/sky_inject.py ``SkyInjectionMaps._due``: the movers' 24 redraws were ~130 of Sponza dense 64^3's
~220-ms inject pass), so a tile read at frame t shows the movers as at frame t - K + 1 or later and any voxel
injected meanwhile (moved boxes included) may read a tile up to K - 1 frames old. Each moved box's volumes stay
pending for 2K - 1 frames: K - 1 frames waiting (a box seen at frame s is drawn in tiles redrawn by frame s + K -
1, so no later slab reads it), then K in which frame f re-injects their voxels in slab f mod K (``Deferred``: slabs
of ceil(dims / K) rows along the scene's longest axis, in each lattice's own voxel rows: vbct/shadow_regions.py
``ShadowInvalidation.on``), so a box seen again (it is still moving, or its old box is a later frame's new one)
restarts its 2K - 1 frames. After the objects stop, every tile is at their final pose within K - 1 frames and every
pending voxel is re-injected once after that, within 2K - 2 frames: the maps and the voxels are then exactly
``every``'s (the same shader on the same maps; a voxel that read a stale tile lies in that tile's box's sky volume,
whose slabs come later), and the sky's share of each frame's work is 1/K of the region (+ one dilated row each side
of a slab). Why deferring is acceptable: a sky-volume voxel's injected light changes by the quadrature weight of
the directions the box newly hides or uncovers (shaders/common/sky_inject.glsl: E = pi sum_k L_k max(0, n.d_k)
vis_k / sum_k max(0, n.d_k)): a voxel farther than ~4.5 half-diagonals rho from the box sees it along one of the 24
directions at most (a direction's prism reaches it within asin(sqrt 2 rho / D) of its line to the box, under half
the 37-40 degrees between neighbouring directions), so its error is at most one direction's weight of its sky light
(1/24 of an open sky's), for at most 2K - 1 frames. Voxels nearer the box can lose several directions and wait as
long: the box's own voxels (dilated by one) are re-injected every frame (with tiles up to K - 1 frames old), its
near surroundings are not. The sun's and point lights'
shadows, the hard ones, are never deferred.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from vbct.passes.sky_inject import SkyVolumes, sky_volumes, with_sky_volumes
from vbct.shadow_regions import Box, Deferred, ShadowInvalidation


class SkyUpdate:
    """The sky volumes' schedule for one ShadowPass: ``every`` or a number of slabs (see the module docstring)."""

    def __init__(self, mode: str | int, scene: Box) -> None:
        self.parts = None if mode == "every" else int(mode)
        self.scene = scene
        self.axis = int(np.argmax(np.asarray(scene[1]) - np.asarray(scene[0])))  # the most rows to spread over
        self.frame = 0
        # box key -> volumes, bounds, slabs left, frames still to wait before the first
        self.pending: dict[bytes, tuple[SkyVolumes, Box, set[int], int]] = {}

    @property
    def busy(self) -> bool:
        """Slabs still owed: the consumers must run next frame even if nothing moves."""
        return bool(self.pending)

    def apply(self, inv: ShadowInvalidation, moved: list[Box]) -> ShadowInvalidation:
        """``inv`` (the sun's and point lights' volumes of the ``moved`` boxes) with this frame's sky share."""
        if self.parts is None:
            return with_sky_volumes(inv, moved, self.scene)
        part = self.frame % self.parts
        self.frame += 1
        if inv.everything:  # every voxel is re-injected (the maps draw all their tiles): owed slabs stay owed
            return inv
        for lo, hi in moved:
            key = np.asarray(lo, np.float64).tobytes() + np.asarray(hi, np.float64).tobytes()
            vol, bounds = self.pending[key][:2] if key in self.pending else sky_volumes(lo, hi, self.scene)
            self.pending[key] = (vol, bounds, set(range(self.parts)), self.parts - 1)
        due = []
        for key, (vol, bounds, left, wait) in list(self.pending.items()):
            if wait > 0:  # a map tile may still show the box: its slabs would read it
                self.pending[key] = (vol, bounds, left, wait - 1)
                continue
            if part in left:
                due.append(Deferred(vol, bounds, self.axis, part, self.parts))
                left.discard(part)
            if not left:
                del self.pending[key]
        return dataclasses.replace(inv, deferred=tuple(due)) if due else inv
