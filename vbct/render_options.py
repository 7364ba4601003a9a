"""The options `vbct render` and `vbct view` share, and the RenderSettings they make: the shared ones, the
cone tracer's, and every registered structure's (from their typed settings dataclasses)."""

from __future__ import annotations

import argparse
from typing import Any

from vbct.argtypes import (
    add_memory_budget_option,
    choice_item,
    finite_float,
    list_type,
    non_negative_int,
    positive_float,
    positive_int,
)
from vbct.command_options import add_preset_option, add_scene_options
from vbct.settings import TERMS as TERM_CHOICES
from vbct.settings import VIEWS as VIEW_CHOICES

DEFAULT_SIZE = (960, 540)


def _terms(text: str) -> tuple[str, ...]:
    return tuple(list_type("--terms", choice_item(TERM_CHOICES, "term"))(text))


def default_structure() -> str:
    """'dense' once it is built, else 'none' (direct light only)."""
    from vbct.structures import available_structures

    return "dense" if "dense" in available_structures() else "none"


def render_settings(args: argparse.Namespace, caps: Any = None) -> Any:
    """RenderSettings from the parsed options: shared ones, the tracer's, and the chosen structure's (a flag of
    another structure is an error naming whose it is). The preset is ``--preset``, else the renderer's default
    (vbct.presets.default_preset of ``caps``; ``reference`` while no GL context is known)."""
    from vbct.options import given
    from vbct.presets import default_preset
    from vbct.settings import RenderSettings, TraceSettings
    from vbct.structures import registry

    w, h = args.size
    shared = {"terms": args.terms, "view": args.view, "view_level": args.view_level, "exposure": args.exposure,
              "shadow_size": args.shadow_size, "shadow_cascades": getattr(args, "shadow_cascades", None),
              "texture_size": args.texture_size,
              "memory_budget": getattr(args, "memory_budget", None)}
    flat = {k: v for k, v in shared.items() if v is not None}
    preset = getattr(args, "preset", None) or (default_preset(caps) if caps is not None else "reference")
    flat = {"preset": preset, **flat}  # the bundle first: the flags given beside it win
    flat.update(given(args, [RenderSettings, TraceSettings]))
    flat.update(given(args, registry.settings_classes()))
    return RenderSettings.create(args.structure or default_structure(), width=w, height=h, **flat)


def add_render_options(r: argparse.ArgumentParser) -> None:
    """Options shared by `vbct render` and `vbct view`."""
    add_scene_options(r, DEFAULT_SIZE)
    r.add_argument("--time", type=finite_float, default=0.0, metavar="T", help="scene time in seconds (animation)")
    r.add_argument("--frames", type=positive_int, default=1, metavar="N",
                   help="render: timed frames after the build frame, the image is the last (default 1); "
                        "view: frames to show, then exit")
    from vbct.options import add_arguments
    from vbct.settings import RenderSettings, TraceSettings
    from vbct.structures import registry

    r.add_argument("--structure", choices=registry.choices(), default=None,
                   help="voxel structure for indirect light (default: dense when built, else none)")
    add_arguments(r, [RenderSettings, TraceSettings])
    add_preset_option(r)
    add_arguments(r, registry.settings_classes(), owners=lambda classes: _owners(classes))
    r.add_argument("--terms", type=_terms, metavar="LIST", help="comma list of direct,diffuse,specular,ao "
                   "(default all)")
    r.add_argument("--view", choices=VIEW_CHOICES, help="what the image shows (default composite)")
    r.add_argument("--view-level", type=non_negative_int, metavar="K", help="mip level of the voxels view")
    r.add_argument("--exposure", type=positive_float, metavar="E", help="exposure before tone mapping (default 1)")
    r.add_argument("--shadow-size", type=positive_int, metavar="N",
                   help="texels per side of each sun shadow cascade (default 2048)")
    r.add_argument("--shadow-cascades", type=positive_int, metavar="N",
                   help="sun shadow cascades over the view, 1 to 4 (default 4)")
    r.add_argument("--texture-size", type=positive_int, metavar="N", help="texture array layer size (default 512)")
    add_memory_budget_option(r)
    add_strict_option(r)


def add_strict_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--strict", action="store_true",
                   help="treat a missing texture as an error (default: a warning, and the material's own colour)")


def _owners(classes: list[type]) -> str:
    """' [clipmap]' after the help of a flag only some structures have."""
    from vbct.structures import registry

    names = [n for n in registry.names() if registry.spec(n).settings in classes]
    return "" if len(names) == len(registry.names()) else f" [{', '.join(names)}]"




# what reference, report and bench may set
SETTINGS_FLAGS = ("materials", "ssaa", "bounces", "bounce_update", "sky_update")


def add_settings_options(p: argparse.ArgumentParser, only: tuple[str, ...] = SETTINGS_FLAGS) -> None:
    """RenderSettings' own flags (``--materials``, ``--ssaa``, ``--bounces``, ``--bounce-update``,
    ``--sky-update``) for the commands that build settings themselves (reference, report, bench), generated
    from the fields' option() metadata as `vbct render`'s are."""
    from vbct.options import add_arguments
    from vbct.settings import RenderSettings

    add_arguments(p, [RenderSettings], only=only)


def settings_given(args: argparse.Namespace, only: tuple[str, ...] = SETTINGS_FLAGS) -> dict[str, Any]:
    """The RenderSettings flags of ``add_settings_options`` that the user gave (absent: the field's default)."""
    from vbct.options import given
    from vbct.settings import RenderSettings

    return given(args, [RenderSettings], only=only)
