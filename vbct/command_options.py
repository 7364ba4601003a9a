"""Command-line options shared by every command and bench script (``vbct render/view/bench/report/reference``,
``bench/*.py``): one definition of ``--scene/--assets/--size`` and of the measurement options. Kept apart from
vbct.argtypes (plain value parsers, imported by the settings layer) because these need the scene and the harness."""

from __future__ import annotations

import argparse
import math

from vbct.argtypes import image_size, non_negative_int, positive_int


def add_scene_options(parser: argparse.ArgumentParser, size: tuple[int, int] = (960, 540)) -> None:
    """``--scene``, ``--assets``, ``--cornell-light`` and ``--size``: the same for every command and bench."""
    from vbct.scene.builtin import CORNELL_DEFAULT_LIGHT, CORNELL_LIGHTS, DEFAULT_SCENE

    parser.add_argument("--scene", default=DEFAULT_SCENE,
                        help=f"built-in or shipped scene name (default {DEFAULT_SCENE}), a .toml scene file, "
                             "or a mesh file (.obj/.gltf/.glb/.ply)")
    parser.add_argument("--assets", metavar="DIR",
                        help="external asset root (default $VBCT_ASSETS, else ../shared/scenes)")
    parser.add_argument("--cornell-light", choices=CORNELL_LIGHTS, default=None,
                        help="the Cornell box's ceiling light: the real area light (exact irradiance, 16 shadow "
                             "samples) or the cosine point proxy "
                             f"(default {CORNELL_DEFAULT_LIGHT}; --scene cornell only)")
    parser.add_argument("--size", type=image_size, default=size, metavar="WxH",
                        help=f"image size (default {size[0]}x{size[1]})")


# Seconds of scene time between measured frames: the camera path and the objects played at their own speed
# at 5 frames a second, issue 12's target rate (Sponza's path: ~40 units and a few degrees a frame). Spreading
# 6 frames over the whole 10-s path instead made every frame a jump of ~420 units: camera cuts that rebuild a
# clipmap's finest levels whole and discard the temporal history, which no flythrough does.
DEFAULT_FRAME_STEP = 0.2


def frame_step(text: str) -> float | None:
    """``--frame-step``: seconds (> 0), or ``spread`` (None: the frames spread over the whole path)."""
    if text == "spread":
        return None
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds or 'spread', got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds or 'spread', got {text!r}")
    return value


def add_measure_options(parser: argparse.ArgumentParser, frames: int, warmup: int, scenario: str) -> None:
    """``--scenario``, ``--frames``, ``--warmup`` and ``--frame-step`` of the measurement harness (vbct.harness)."""
    from vbct.harness import SCENARIOS

    parser.add_argument("--scenario", choices=SCENARIOS, default=scenario,
                        help=f"what moves while timing (default {scenario}; see vbct.harness)")
    parser.add_argument("--frames", type=positive_int, default=frames, metavar="N",
                        help=f"timed frames after the build frame and the warm-up frames (default {frames})")
    parser.add_argument("--warmup", type=non_negative_int, default=warmup, metavar="W",
                        help=f"frames rendered and discarded after the build frame (default {warmup})")
    parser.add_argument("--frame-step", type=frame_step, default=DEFAULT_FRAME_STEP, metavar="SECONDS|spread",
                        help=f"scene time between frames: the path and objects played at their speed at 1/SECONDS "
                             f"frames a second (default {DEFAULT_FRAME_STEP}: 5 fps), or 'spread' over the whole "
                             f"path (every frame a jump)")


def add_preset_option(parser: argparse.ArgumentParser) -> None:
    """``--preset``: the quality bundle (vbct.presets); default per renderer (interactive on llvmpipe)."""
    from vbct.presets import PRESET_NAMES

    parser.add_argument("--preset", choices=PRESET_NAMES, default=None,
                        help="GI resolution, temporal accumulation and cone count as one bundle; flags given "
                             "beside it win (default: interactive on llvmpipe, quality on a GPU)")


def add_shadow_size_option(parser: argparse.ArgumentParser) -> None:
    """``--shadow-size`` for the commands that build their settings themselves (bench, report): the camera
    view's sun cascades are most of a small frame's cost on llvmpipe (4 x 2048^2 draws of the scene)."""
    parser.add_argument("--shadow-size", type=positive_int, default=None, metavar="N",
                        help="texels per side of each sun shadow cascade (default 2048)")


def shadow_size_given(args: argparse.Namespace) -> dict[str, int]:
    """{"shadow_size": N} when ``--shadow-size`` was given, else nothing (the settings' default)."""
    n = getattr(args, "shadow_size", None)
    return {} if n is None else {"shadow_size": n}
