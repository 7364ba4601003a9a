"""``vbct report --sweep``: which configurations a report measures.

A sweep is structures (the registered structures, or the registry's report variants, e.g. ``dense-aniso``) x
voxel models (``models=``: every model by default, so error against run time shows what directional voxels
buy; a variant that sets its own model keeps it; a model a structure refuses is an absent row) x voxels, then
per preset (vbct.presets): the ``reference`` preset (today's full-rate trace) once per cone count, every other
preset once with its own bundle (GI scale, temporal accumulation, cone count), so the presets appear as rows of
error against run time beside the cone sweep.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from vbct.argtypes import choice_item, comma_list, int_item
from vbct.errors import VbctError

SWEEP_KEYS = ("structures", "models", "voxels", "cones", "presets")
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


def voxel_models() -> list[str]:
    from vbct.structures.settings import VOXEL_MODELS

    return list(VOXEL_MODELS)


def default_sweep() -> dict[str, list[Any]]:
    from vbct.presets import PRESET_NAMES
    from vbct.structures import names

    return {"structures": names(), "models": voxel_models(), "voxels": list(DEFAULT_VOXELS),
            "cones": list(DEFAULT_CONES), "presets": list(PRESET_NAMES)}


SWEEP_HELP = ("structures=<the registered structures> models=isotropic,crassin,directional voxels=64,128,256 "
              "cones=4,6,9 presets=reference,quality,interactive")


def parse_sweep(tokens: list[str] | None) -> dict[str, list[Any]]:
    """``["structures=dense,svo", "voxels=64,128", "cones=4"]`` -> {key: values}; missing keys keep the
    defaults. Any unknown key or value raises one VbctError line naming it and what is allowed."""
    from vbct.presets import PRESET_NAMES

    sweep = default_sweep()
    items = {"structures": choice_item(sweep_names(), "structure"), "models": choice_item(voxel_models(), "model"),
             "voxels": int_item(8, 512, power_of_two=True), "cones": int_item(1, 32),
             "presets": choice_item(PRESET_NAMES, "preset")}
    seen: set[str] = set()
    for tok in tokens or []:
        key, sep, text = tok.partition("=")
        key = key.strip().lower()
        key = {"structure": "structures", "model": "models", "voxel": "voxels", "cone": "cones",
               "preset": "presets"}.get(key, key)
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
    model: str | None = None  # --voxel-model; None: the structure's (or its variant's) own

    @property
    def label(self) -> str:
        """The sweep name with its voxel model: one curve of the pareto plot per label and preset."""
        return self.structure if self.model is None else f"{self.structure}-{self.model}"

    @property
    def name(self) -> str:
        if self.preset == CONE_SWEPT:
            return f"{self.label}-v{self.voxels}-c{self.cones}"
        return f"{self.label}-v{self.voxels}-{self.preset}"

    def settings(self) -> dict[str, Any]:
        """The RenderSettings keywords of this row (a cone count given beside the preset wins)."""
        return {"preset": self.preset, **({} if self.cones is None else {"cones": self.cones}),
                **({} if self.model is None else {"voxel_model": self.model})}


def models_of(name: str, models: list[str]) -> list[str | None]:
    """The models a sweep name is swept over: none for a variant that sets its own (``dense-aniso``)."""
    from vbct.structures.settings import ModelledLatticeSettings

    structure, changes = structure_of(name)
    if "voxel_model" in changes or "anisotropic" in changes:
        return [None]
    try:
        from vbct.structures import spec

        modelled = issubclass(spec(structure).settings, ModelledLatticeSettings)
    except VbctError:
        modelled = False
    return list(models) if modelled and models else [None]


def sweep_configs(sweep: dict[str, list[Any]]) -> list[Config]:
    presets = sweep.get("presets", [CONE_SWEPT])
    out = []
    for s in sweep["structures"]:
        for m in models_of(s, sweep.get("models", [])):
            for v in sweep["voxels"]:
                out += [Config(s, v, c, model=m) for c in sweep["cones"]] if CONE_SWEPT in presets else []
                out += [Config(s, v, None, p, model=m) for p in presets if p != CONE_SWEPT]
    return out
