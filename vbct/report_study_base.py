"""What the studies of ``vbct report`` share (vbct.report_studies, vbct.report_bounces): the plan of sizes,
the structures and voxel models tried, and the rule that turns a refusal into an absent row."""

from __future__ import annotations

import argparse
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vbct.argtypes import bounces_item, choice_item, int_item, list_type
from vbct.errors import VbctError

log = logging.getLogger(__name__)
STUDIES = ("sweep", "convergence", "leak", "phase", "bounces")
NEEDS_MITSUBA = ("sweep", "convergence", "bounces")
# --quick: the studies at their smallest (about 20 s on llvmpipe with the references cached).
QUICK_STUDIES = {"study_size": 32, "study_spp": 16, "study_voxels": [32], "leak_voxels": 32, "leak_size": 32,
                 "bounce_voxels": 32}


@dataclass
class StudyPlan:
    """What the studies render: ``studies`` (a subset of STUDIES, the sweep handled by vbct.report) and sizes."""

    studies: tuple[str, ...] = STUDIES
    size: int = 64  # Cornell image side (convergence, phase, bounces)
    spp: int = 256  # Mitsuba samples per pixel of the Cornell references
    voxels: tuple[int, ...] = (64, 128)  # convergence and phase
    leak_voxels: int = 64
    leak_size: int = 48  # the sealed room's image side (as tests/test_directional.py)
    bounce_counts: tuple[int | str, ...] = (1, 2, 3, "many")  # many: unlimited, frame-amortized
    bounce_voxels: int = 64
    cache_dir: Path | None = None
    use_cache: bool = True
    structures: tuple[str, ...] = field(default_factory=tuple)  # empty: every built structure

    def wants(self, study: str) -> bool:
        return study in self.studies


def voxel_models() -> tuple[str, ...]:
    from vbct.structures.settings import VOXEL_MODELS

    return tuple(VOXEL_MODELS)


def structures(plan: StudyPlan) -> list[str]:
    from vbct.structures import available_structures

    built = available_structures()
    return [s for s in (plan.structures or built) if s in built]


def default_model(structure: str) -> str:
    """The voxel model a structure uses when none is asked for (its settings' default)."""
    from vbct.settings import RenderSettings

    return str(RenderSettings.create(structure=structure).voxel.model())


def absent(structure: str, model: str, why: VbctError, **keys: Any) -> dict[str, Any]:
    return {"structure": structure, "voxel_model": model, **keys, "status": "absent",
            "reason": str(why).splitlines()[0] if str(why) else type(why).__name__}


def errored(structure: str, model: str, why: Exception, **keys: Any) -> dict[str, Any]:
    return {"structure": structure, "voxel_model": model, **keys, "status": "error",
            "error": str(why).splitlines()[0] if str(why) else type(why).__name__}


def attempt(run: Any, structure: str, model: str, **keys: Any) -> dict[str, Any]:
    """``run()``'s row, or an absent row when the structure refuses the settings (a VbctError before any
    image), or an error row when the image itself is bad (NaN/Inf: vbct.renderer.NumericalError)."""
    from vbct.renderer import NumericalError

    try:
        return {"structure": structure, "voxel_model": model, **keys, "status": "ok", **run()}
    except NumericalError as e:
        log.warning("%s %s %s: error: %s", structure, model, keys, e)
        return errored(structure, model, e, **keys)
    except VbctError as e:
        log.info("%s %s %s: absent: %s", structure, model, keys, str(e).splitlines()[0])
        return absent(structure, model, e, **keys)


def trace_settings(scene: Any, structure: str, voxels: int) -> dict[str, Any]:
    """Per-structure settings the Cornell studies need: the clipmap's finest level sized to hold the box."""
    from vbct.convergence import clipmap_extent

    return {"extent": clipmap_extent(scene)} if structure == "clipmap" else {}



# ------------------------------------------------------------------------------------------------ command line
def _whole(lo: int, hi: int, power_of_two: bool = False) -> Any:
    """An argparse ``type=`` for one whole number in lo..hi, its reason in argparse's one-line error."""
    item = int_item(lo, hi, power_of_two)

    def parse(text: str) -> int:
        try:
            return item(text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    return parse


def add_study_options(p: argparse.ArgumentParser) -> None:
    """``--studies`` and the studies' sizes (vbct report)."""
    d = StudyPlan()
    p.add_argument("--studies", type=list_type("--studies", choice_item(STUDIES, "study")), default=list(STUDIES),
                   metavar="LIST", help=f"what to run, comma-separated (default all: {','.join(STUDIES)}); sweep is "
                                        "the error-against-run-time sweep of --sweep")
    p.add_argument("--study-size", type=_whole(16, 1024), default=None, metavar="N",
                   help=f"Cornell image side of the convergence, phase and bounce studies (default {d.size})")
    p.add_argument("--study-spp", type=_whole(1, 1 << 16), default=None, metavar="N",
                   help=f"Mitsuba samples per pixel of their references (default {d.spp})")
    p.add_argument("--study-voxels", type=list_type("--study-voxels", int_item(16, 512, power_of_two=True)),
                   default=None, metavar="LIST",
                   help=f"voxel counts of the convergence and phase studies (default {','.join(map(str, d.voxels))})")
    p.add_argument("--leak-voxels", type=_whole(16, 512, power_of_two=True), default=None, metavar="N",
                   help=f"the sealed room's voxel count (default {d.leak_voxels})")
    p.add_argument("--leak-size", type=_whole(16, 1024), default=None, metavar="N",
                   help=f"the sealed room's image side (default {d.leak_size})")
    p.add_argument("--bounce-counts", type=list_type("--bounce-counts", bounces_item(16)), default=None,
                   metavar="LIST", help=f"bounce counts of the bounce sweep (default "
                                        f"{','.join(map(str, d.bounce_counts))})")
    p.add_argument("--bounce-voxels", type=_whole(16, 512, power_of_two=True), default=None, metavar="N",
                   help=f"the bounce sweep's voxel count (default {d.bounce_voxels})")


def plan_from_args(args: argparse.Namespace) -> StudyPlan:
    """The studies' plan from the command line (--quick: QUICK_STUDIES where no size is given)."""
    quick = QUICK_STUDIES if getattr(args, "quick", False) else {}

    def given(name: str, default: Any) -> Any:
        v = getattr(args, name, None)
        return quick.get(name, default) if v is None else v

    d = StudyPlan()
    cache = getattr(args, "cache_dir", None)
    return StudyPlan(studies=tuple(getattr(args, "studies", None) or STUDIES), size=given("study_size", d.size),
                     spp=given("study_spp", d.spp), voxels=tuple(given("study_voxels", d.voxels)),
                     leak_voxels=given("leak_voxels", d.leak_voxels), leak_size=given("leak_size", d.leak_size),
                     bounce_counts=tuple(given("bounce_counts", d.bounce_counts)),
                     bounce_voxels=given("bounce_voxels", d.bounce_voxels),
                     cache_dir=Path(cache) if cache else None, use_cache=not getattr(args, "no_cache", False))


__all__ = ["NEEDS_MITSUBA", "QUICK_STUDIES", "STUDIES", "StudyPlan", "absent", "add_study_options", "attempt",
           "default_model", "errored", "plan_from_args", "structures", "trace_settings", "voxel_models"]
