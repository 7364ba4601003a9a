"""``vbct report --sweep``: which configurations a report measures.

A sweep is structures (the structure registry's report variants, e.g. ``dense-aniso``) x voxels, then per
preset (vbct.presets): the ``reference`` preset (today's full-rate trace) once per cone count, every other
preset once with its own bundle (GI scale, temporal accumulation, cone count), so the presets appear as rows of
error against run time beside the cone sweep.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from vbct.argtypes import choice_item, comma_list, int_item
from vbct.errors import VbctError

SWEEP_KEYS = ("structures", "voxels", "cones", "presets")
DEFAULT_VOXELS, DEFAULT_CONES = [64, 128, 256], [4, 6, 9]
CONE_SWEPT = "reference"  # the preset whose rows sweep the cone count


def report_variants() -> dict[str, Any]:
    """Sweep name -> Variant(name, structure, changes, colour), from the structure registry."""
    from vbct.structures import report_variants as registered

    return registered()


def sweep_names() -> list[str]:
    """What ``--sweep structures=`` accepts: every report variant and every registered structure."""
    from vbct.structures import names

    return list(dict.fromkeys([*report_variants(), *names()]))


def structure_of(name: str) -> tuple[str, dict[str, Any]]:
    """The real structure behind a sweep name, and the settings its variant changes."""
    v = report_variants().get(name)
    return (v.structure, dict(v.changes)) if v is not None else (name, {})


def default_sweep() -> dict[str, list[Any]]:
    from vbct.presets import PRESET_NAMES

    return {"structures": list(report_variants()), "voxels": list(DEFAULT_VOXELS), "cones": list(DEFAULT_CONES),
            "presets": list(PRESET_NAMES)}


SWEEP_HELP = ("structures=<the registry's report variants> voxels=64,128,256 cones=4,6,9 "
              "presets=reference,quality,interactive")


def parse_sweep(tokens: list[str] | None) -> dict[str, list[Any]]:
    """``["structures=dense,svo", "voxels=64,128", "cones=4"]`` -> {key: values}; missing keys keep the
    defaults. Any unknown key or value raises one VbctError line naming it and what is allowed."""
    from vbct.presets import PRESET_NAMES

    sweep = default_sweep()
    items = {"structures": choice_item(sweep_names(), "structure"),
             "voxels": int_item(8, 512, power_of_two=True), "cones": int_item(1, 32),
             "presets": choice_item(PRESET_NAMES, "preset")}
    seen: set[str] = set()
    for tok in tokens or []:
        key, sep, text = tok.partition("=")
        key = key.strip().lower()
        key = {"structure": "structures", "voxel": "voxels", "cone": "cones", "preset": "presets"}.get(key, key)
        if not sep or not text.strip():
            raise VbctError(f"--sweep {tok!r}: use KEY=V1,V2,... with KEY one of {', '.join(SWEEP_KEYS)} "
                            f"(e.g. --sweep {SWEEP_HELP})")
        if key not in SWEEP_KEYS:
            raise VbctError(f"--sweep {tok}: unknown key '{key}'; use {', '.join(SWEEP_KEYS)}")
        if key in seen:
            raise VbctError(f"--sweep {tok}: '{key}' given twice; list all values once, comma-separated")
        seen.add(key)
        sweep[key] = comma_list(text, f"--sweep {key}", items[key])
    return sweep


@dataclass
class Config:
    structure: str
    voxels: int
    cones: int | None  # None: the preset's own cone count
    preset: str = CONE_SWEPT

    @property
    def name(self) -> str:
        if self.preset == CONE_SWEPT:
            return f"{self.structure}-v{self.voxels}-c{self.cones}"
        return f"{self.structure}-v{self.voxels}-{self.preset}"

    def settings(self) -> dict[str, Any]:
        """The RenderSettings keywords of this row (a cone count given beside the preset wins)."""
        return {"preset": self.preset, **({} if self.cones is None else {"cones": self.cones})}


def sweep_configs(sweep: dict[str, list[Any]]) -> list[Config]:
    presets = sweep.get("presets", [CONE_SWEPT])
    out = []
    for s in sweep["structures"]:
        for v in sweep["voxels"]:
            out += [Config(s, v, c) for c in sweep["cones"]] if CONE_SWEPT in presets else []
            out += [Config(s, v, None, p) for p in presets if p != CONE_SWEPT]
    return out
