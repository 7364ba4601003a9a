"""What the studies of ``vbct report`` share (vbct.report_studies, vbct.report_bounces): the plan of sizes,
the structures and voxel models tried, and the rule that turns a refusal into an absent row."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vbct.errors import VbctError

log = logging.getLogger(__name__)
STUDIES = ("sweep", "convergence", "leak", "phase", "bounces")
NEEDS_MITSUBA = ("sweep", "convergence", "bounces")


@dataclass
class StudyPlan:
    """What the studies render: ``studies`` (a subset of STUDIES, the sweep handled by vbct.report) and sizes."""

    studies: tuple[str, ...] = STUDIES
    size: int = 64  # Cornell image side (convergence, phase, bounces)
    spp: int = 256  # Mitsuba samples per pixel of the Cornell references
    voxels: tuple[int, ...] = (64, 128)  # convergence and phase
    leak_voxels: int = 64
    leak_size: int = 48  # the sealed room's image side (as tests/test_directional.py)
    bounce_counts: tuple[int, ...] = (1, 2, 3)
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


__all__ = ["NEEDS_MITSUBA", "STUDIES", "StudyPlan", "absent", "attempt", "default_model", "errored", "structures",
           "trace_settings", "voxel_models"]
