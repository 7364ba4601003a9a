"""Which sun cascades keep their fit this frame and which are refitted (their static layer redrawn): the
``shadow_mode`` setting.

- ``exact`` (the reference preset): every cascade is fitted to this frame's view slice (vbct/shadow_fit.py) and
  redrawn when its snapped fit changed, i.e. whenever the camera moves by a texel or turns.
- ``cached`` (the interactive and quality presets): a moving camera keeps its cascades' static layers.
  - **Margin.** A cascade is fitted to its slice's sphere grown by ``MARGIN`` (its centre still snapped to
    whole texels of the fixed light-space grid), and kept while it holds the current slice's sphere with the
    lookup's 2 texels to spare (``covers``): the camera can move or turn by about MARGIN x the radius before
    it is refitted. The cost: texels ``1 + MARGIN`` times as large.
  - **Scene clamp.** A cascade whose grown square would be larger than the whole scene's (seen from the sun)
    is the scene's square instead: finer, and it never moves with the camera (only the sun refits it).
  - **Stagger.** At most one cascade is refitted per frame (the one waiting longest, the finest on a tie);
    the others keep their fits even if the slice left them. The image stays correct: a pixel uses the first
    cascade that holds it (shaders/common/sun_cascades.glsl), so it falls through to a coarser one, and the
    last cascade is refitted at once whenever it no longer holds its slice (nothing falls past it).
  - **Scroll.** A refit keeps the cascade's texel size while it is near what the slice asks for, so the new
    map is the old one moved by whole texels and its static layer scrolls (vbct/shadow_cache.py).
  A sun change, a camera cut (vbct.camera_cut) and the first frame refit every cascade.

Measured on Sponza's camera path (bench/cascade_refits.py, 4 cascades of 1024^2): ``exact`` redraws 4 static
cascades a frame; ``cached`` (MARGIN 0.25) 1.00 a frame when the 10 s path is 6 frames (``vbct bench
--frames 4``: every frame a jump), 0.59 at 60 frames, 0.14 at 300 (30 fps); MARGIN 0.1 / 0.5 give 0.39 / 0.05
at 300. At 60 frames most refits scroll (0.4-0.5x the cost of a full tile redraw); the bench's jumps do not.
Accuracy of a still frame (bench/shadow_accuracy.py, 640x360, 2048^2): the direct term's image mean
is 0.9937 of the path-traced one in ``cached`` mode, 0.9932 in ``exact`` (the near cascades' texels are 25 %
larger, the last one is the scene's square, finer than its slice's).
"""

from __future__ import annotations

import numpy as np

from vbct.shadow_fit import SunFit, covers, fit_square, scene_square

MARGIN = 0.25  # cached mode: a cascade covers its slice's sphere grown by this fraction of its radius
REFITS_PER_FRAME = 1  # cached mode: static cascade redraws per frame, besides the last cascade's


class CascadeKeeper:
    def __init__(self, mode: str, count: int, size: int, scene_lo: np.ndarray, scene_hi: np.ndarray) -> None:
        self.mode, self.count, self.size = mode, count, size
        self.lo, self.hi = np.asarray(scene_lo, np.float64), np.asarray(scene_hi, np.float64)
        self.kept: list[SunFit | None] = [None] * count
        self.waiting = [0] * count  # frames each cascade has waited for a refit (cached mode)
        self.on_scene = [False] * count  # the kept fit is the scene's square (cached mode)

    def choose(self, sun: np.ndarray, spheres: list[tuple[np.ndarray, float]],
               refit_all: bool) -> tuple[list[SunFit], list[bool]]:
        """This frame's fits and which cascades were refitted (their static layer must be redrawn);
        ``refit_all``: the sun changed or the camera cut, nothing kept is of use."""
        if refit_all:
            self.kept = [None] * self.count
        if self.mode == "exact":
            fits = [fit_square(sun, c, r, self.size, self.lo, self.hi) for c, r in spheres]
            stale = [k is None or not np.array_equal(k.view_proj, f.view_proj) for k, f in zip(self.kept, fits,
                                                                                                strict=True)]
        else:
            fits, stale = self._cached(sun, spheres)
        self.kept = list(fits)
        return fits, stale

    def _wanted(self, sun: np.ndarray, centre: np.ndarray, radius: float) -> tuple[np.ndarray, float, bool]:
        """Centre and half-extent a refit of this slice gets (its sphere with the margin, or the scene's square)
        and whether it is the scene's."""
        scene = scene_square(sun, self.lo, self.hi) * (1.0 + 4.0 / self.size)  # the lookup margin, outside
        if radius * (1.0 + MARGIN) >= scene:
            return (self.lo + self.hi) / 2, scene, True
        return np.asarray(centre, np.float64), radius * (1.0 + MARGIN), False

    def _cached(self, sun: np.ndarray, spheres: list[tuple[np.ndarray, float]]) -> tuple[list[SunFit], list[bool]]:
        wanted = [self._wanted(sun, c, r) for c, r in spheres]
        need = []
        for i, ((c, r), (_, half, scene)) in enumerate(zip(spheres, wanted, strict=True)):
            k = self.kept[i]
            if k is None or scene or self.on_scene[i]:
                need.append(k is None or scene != self.on_scene[i])
                continue
            # Keep a fit that holds the slice and is not much coarser than a refit would be (the slice shrank).
            need.append(not (covers(k, c, r) and 0.5 * k.texel_world * k.size <= half * (1.0 + MARGIN)))
        first = any(k is None for k in self.kept)
        order = sorted((i for i in range(self.count) if need[i]), key=lambda i: (-self.waiting[i], i))
        refit = set(order if first else order[:REFITS_PER_FRAME])
        if need[-1]:
            refit.add(self.count - 1)  # the last cascade holds whatever the others do not
        fits, stale = [], []
        for i, (c, half, scene) in enumerate(wanted):
            if i in refit:
                k = self.kept[i]
                if k is not None and not scene and not self.on_scene[i]:
                    # Keep the texel size when it is near what the slice asks for: the refit is then the old map
                    # moved by whole texels, and its static layer scrolls (vbct/shadow_cache.py).
                    kept_half = 0.5 * k.texel_world * k.size
                    half = kept_half if half / (1.0 + 0.5 * MARGIN) <= kept_half <= half * (1.0 + MARGIN) else half
                fits.append(fit_square(sun, c, half, self.size, self.lo, self.hi))
                self.waiting[i], self.on_scene[i] = 0, scene
            else:
                fits.append(self.kept[i])  # type: ignore[arg-type]
                self.waiting[i] += int(need[i])
            stale.append(i in refit)
        return fits, stale
