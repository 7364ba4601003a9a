"""How often the sun cascades' static layers are redrawn along a scene's camera path (CPU only: the fitting of
vbct/cascade_keeper.py, no GL), per shadow mode, cascade margin and frames over the path.

    python bench/cascade_refits.py [--scene sponza] [--size 1024] [--frames 6,60,300]

``exact`` redraws every cascade whose snapped fit changed; ``cached`` keeps a fit while the view stays inside its
margin and refits at most ``REFITS_PER_FRAME`` a frame (besides the last cascade). Prints one line per row.
"""

from __future__ import annotations

import argparse

import numpy as np

import vbct.cascade_keeper as keeper
from vbct.scenes import load_scene
from vbct.shadow_fit import cascade_spheres, cascade_splits, shadow_distance
from vbct.transforms import normalize


def redraws_per_frame(scene: object, mode: str, frames: int, size: int, aspect: float) -> float:
    """Static cascade redraws per frame after the first, along the whole camera path in ``frames`` frames."""
    path, lo, hi = scene.camera_path, *scene.bounds()  # type: ignore[attr-defined]
    sun = np.asarray(scene.sun.direction, np.float64)  # type: ignore[attr-defined]
    k = keeper.CascadeKeeper(mode, 4, size, lo, hi)
    draws = 0
    for i in range(frames):
        cam = path.at(path.keys[0].time + i / (frames - 1) * path.duration, scene.camera)  # type: ignore[attr-defined]
        eye = np.asarray(cam.eye, np.float64)
        splits = cascade_splits(cam.near, shadow_distance(eye, cam.near, cam.far, lo, hi), 4)
        spheres = cascade_spheres(eye, normalize(np.asarray(cam.target, np.float64) - eye), cam.fov_y_deg, aspect,
                                  splits, size)
        stale = k.choose(sun, spheres, i == 0)[1]
        draws += sum(stale) if i else 0  # the first frame draws every cascade in any mode
    return draws / (frames - 1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="sponza")
    ap.add_argument("--size", type=int, default=1024, help="texels per cascade side")
    ap.add_argument("--frames", default="6,60,300", help="comma list of frame counts over the whole path")
    args = ap.parse_args()
    scene = load_scene(args.scene)
    if scene.camera_path is None:
        raise SystemExit(f"scene '{args.scene}' has no camera path")
    for frames in (int(x) for x in args.frames.split(",")):
        print(f"{frames} frames over {scene.camera_path.duration:g} s: exact "
              f"{redraws_per_frame(scene, 'exact', frames, args.size, 16 / 9):.2f} redraws/frame")
        for margin in (0.1, 0.25, 0.5):
            keeper.MARGIN = margin
            print(f"  cached, margin {margin:.2f}: {redraws_per_frame(scene, 'cached', frames, args.size, 16 / 9):.2f}")
        keeper.MARGIN = 0.25


if __name__ == "__main__":
    main()
