"""Camera-cut detection: when the camera jumps between two frames, the temporal history (vbct/passes/temporal.py)
is forgotten instead of being reprojected onto geometry it was never computed for.

The history's own validity tests (3 % view depth, 25.8 degree normal, object ID) are per pixel: after a cut to a
pose that sees similar surfaces (Sponza's arcades from another bay), many taps land on a different wall with the
same depth and normal, pass, and keep up to MAX_HISTORY visits of the old pose's light
(bench/results/preset_error: the first frame after the cut to pose 2 at 1.67x the reference preset's indirect
RMSE with dense 64^3, 1.14x for a fresh renderer's first frame). So, the way engines do it, a jump of the camera
as a whole resets the history; callers that know they cut (a pose list, a scripted shot change) say so with
``Renderer.render(..., cut=True)``.

Thresholds, chosen so that neither the viewer's flying nor a camera path played at interactive frame times
ever trips them (numbers for Sponza, diagonal 4637 units, scenes/sponza_path.json):

- position: a move of more than CUT_DISTANCE of the scene's diagonal in one frame. The viewer caps a frame's
  step at MAX_STEP_S = 0.1 s per axis (vbct/viewer_input.py) at 0.15 diagonals/s, x4 with Shift: at most
  sqrt(3) x 0.1 x 0.15 x 4 = 0.104 diagonals a frame at wheel 0 (0.026 without Shift). The Sponza path moves at
  most 0.049 diagonals/s, so it trips only at frames longer than 2.5 s (the interactive preset: 0.36 s dense,
  1.6 s SVO at 640x360). ``vbct bench`` spreads its 1 + warm-up + timed frames over the 10 s path: 5 frames
  (``--quick``) step 2.5 s, 0.121 diagonals at most, no cut; 6 (``--frames 4``) 0.097; only a 4-frame plan
  (3.3 s steps, 0.162) cuts at every step. bench/preset_error.py's cuts move 0.16 (pose 0 -> 1, 1 -> 2) and
  0.32 (2 -> 0) diagonals.
- direction: a turn of more than CUT_TURN_DEG between the two view directions. A pure rotation reprojects
  exactly (no parallax), so this catches what the position test cannot, a turn in place: 45 degrees is half
  the horizontal field of view (91 degrees at 60 vertical and 16:9); past it less than half of the previous
  view is still on screen. The path turns at most 12.7 degrees/s (3.5 s frames to trip it; 27.8 degrees in
  the quick bench's 2.5 s steps; 18.5 at preset_error's cut to pose 2, which the position test catches); the
  viewer's mouse look needs a 196-pixel drag within one frame (0.004 rad per pixel).

A false cut costs one frame of a fresh renderer's quality (which meets issue 12's 1.5x bound); a missed one
keeps the stale light for up to MAX_HISTORY visits. So the position threshold sits just above capped flying
(1.2x the Shift step at wheel 0), not far above it: flying with Shift and the wheel raised (speed x 1.25 a
notch) trips it, and is then reset every frame, like a cold start.
"""

from __future__ import annotations

import math

import numpy as np

from vbct.scene.model import Camera

CUT_DISTANCE = 0.125  # scene diagonals moved in one frame
CUT_TURN_DEG = 45.0  # degrees between consecutive view directions


def _forward(camera: Camera) -> np.ndarray:
    d = np.subtract(camera.target, camera.eye).astype(np.float64)
    return d / max(float(np.linalg.norm(d)), 1e-30)


def is_camera_cut(previous: Camera | None, current: Camera, diagonal: float) -> bool:
    """Whether ``current`` is a jump from ``previous`` (None: the first frame, nothing to forget)."""
    if previous is None:
        return False
    moved = float(np.linalg.norm(np.subtract(current.eye, previous.eye)))
    cos_turn = float(np.dot(_forward(previous), _forward(current)))
    return moved > CUT_DISTANCE * diagonal or cos_turn < math.cos(math.radians(CUT_TURN_DEG))
