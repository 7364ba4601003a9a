"""RenderSettings: everything a Renderer is built from, typed and validated. The structure's own settings are
its registered dataclass (vbct/structures/settings.py); the cone tracer's are TraceSettings.

``RenderSettings.create(structure="clipmap", levels=4, cones=9, width=320)`` routes flat keywords to the
dataclass that declares them (a structure field by its name or by its flag: ``update`` or ``clipmap_update``)
and names any key nobody declares, so a typo is an error, never ignored.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from vbct.argtypes import AUTO_BUDGET, more_bounces
from vbct.argtypes import UNLIMITED_BOUNCES as UNLIMITED
from vbct.errors import VbctError
from vbct.options import Options, flag_of, option
from vbct.scene.materials import MATERIAL_MODES

TERMS = ("direct", "diffuse", "specular", "ao")
VIEWS = ("composite", "direct", "diffuse", "specular", "ao", "albedo", "voxels")
MAX_BOUNCES = 16  # a closed box of albedo 0.8 is within 3 % of its unlimited-bounce radiance at 16
MAX_BOUNCE_UPDATE = 64
MAX_SSAA = 4  # 16 samples a pixel: past it the K^2 cost buys little against a reference's own noise
MAX_IMAGE_SIDE = 8192
TRACED_TERMS = ("diffuse", "specular", "ao")  # the terms the cone tracer computes
VOXEL_VIEWS = ("diffuse", "specular", "ao", "voxels")  # views that show traced data


@dataclass
class TraceSettings(Options):
    cones: int = option(6, "diffuse cones", lo=1, hi=32)
    # The footprint cap (shaders/conetrace.glsl: diameter <= height above the start surface / 3) binds for
    # full angles above 2 atan(cos(theta) / 6), <= 18 degrees for the 6-cone set (bench/results/cone_footprint.md).
    aperture_deg: float = option(60.0, "diffuse cone full angle in degrees; the surface footprint cap "
                                 "(diameter <= height / 3) binds above ~20 degrees, so wider apertures "
                                 "give the same image", lo=1.0, hi=179.0, flag="--aperture")
    ao_falloff: float = option(1.0, "AO falloff lambda, in 1 / scene diagonal", cli=False, lo=0.0)
    diffuse_step: float = option(1.0, "diffuse cone step, in cone diameters", cli=False, lo=0.05)
    specular_step: float = option(0.5, "specular cone step, in cone diameters", cli=False, lo=0.05)
    max_distance: float | None = option(None, "cone length in world units (default: the scene diagonal)",
                                        cli=False, lo=0.0)
    gi_scale: int = option(1, "diffuse cones traced at 1/S resolution (1, 2 or 4), bilaterally upsampled",
                           lo=1, hi=4, power_of_two=True)
    temporal: str = option("off", "temporal accumulation of the diffuse cones (rotated cones, jittered samples)",
                           choices=("on", "off"))
    specular_rate: str = option("full", "the specular cone per pixel (full), or with the diffuse cones at the GI "
                                "scale, bilaterally upsampled (gi; needs --gi-scale 2 or 4)", choices=("full", "gi"))


def _word_or_whole(flag: str, word: str, usage: str) -> Any:
    """A parser for ``flag``: ``word``, or a whole number (its range checked by validate); ``usage`` names both
    in the error."""
    import argparse

    def parse(text: str) -> str | int:
        if text == word:
            return text
        try:
            return int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"bad {flag} '{text}': use {usage}") from None

    return parse


# "every", or K frames over which an update is spread.
parse_bounce_update = _word_or_whole("--bounce-update", "every", "every or a number of frames")
parse_sky_update = _word_or_whole("--sky-update", "every", "every or a number of frames")
# A bounce count, or "many" (unlimited).
parse_bounces = _word_or_whole("--bounces", UNLIMITED, f"1 to {MAX_BOUNCES} or {UNLIMITED}")


def _aliases(cls: type) -> dict[str, str]:
    """Keyword -> field name: each field by its name and by its flag (``--clipmap-update`` -> clipmap_update)."""
    out = {}
    for f in dataclasses.fields(cls):
        out[f.name] = f.name
        out[flag_of(f).lstrip("-").replace("-", "_")] = f.name
    return out


@dataclass
class RenderSettings(Options):
    width: int = 960
    height: int = 540
    structure: str = "none"  # a registered structure name, or "none"
    voxel: Any = None  # the structure's settings dataclass (None with structure "none")
    trace: TraceSettings = field(default_factory=TraceSettings)
    terms: tuple[str, ...] = TERMS
    view: str = "composite"
    view_level: int = 0  # mip level for the voxel debug view
    shadow_size: int = 2048  # texels per side of each sun cascade (the camera view's sun shadow)
    shadow_cascades: int = 4  # sun cascades over the view (vbct/passes/cascades.py)
    inject_shadow_texels: float = 8.0  # injection sun map texels per voxel of its lattice (>= 2 above 2048^2)
    point_shadow_size: int = 512
    area_shadow_size: int = 128  # texels a cube face of each of an area light's 16 sample maps (passes/area_shadow.py)
    shadow_mode: str = option("exact", "sun cascades: exact (refitted to every view) or cached (fitted with a "
                              "margin, kept while the view stays inside it, one refit a frame; "
                              "vbct/cascade_keeper.py)", choices=("exact", "cached"))
    texture_size: int = 512
    exposure: float = 1.0
    check_finite: bool = True
    preset: str = "reference"  # the vbct.presets bundle these settings started from (recorded in the JSON)
    memory_budget: int | None = None  # bytes of GPU memory allocations may use (None: unlimited;
    #                                   AUTO_BUDGET = -1: what the driver reports, vbct.gl_memory.budget_for)
    # Faithful comparisons against the path-traced reference (render and reference alike: vbct.scene.materials).
    materials: str = option("full", "materials rendered: full, or diffuse (textures and cut-out masks kept, "
                            "specular and normal maps dropped; the reference follows)", choices=MATERIAL_MODES)
    ssaa: int = option(1, "supersampling: render K x K samples a pixel and box-filter the linear HDR image "
                       "down, as the reference's box pixel filter does", lo=1, hi=MAX_SSAA,
                       why="K^2 cost per pixel pass")

    # Light bounces held in the voxels (vbct/structures/bounces.py): 1 = direct light only (what the cones gather
    # is then the first bounce: today's images); N >= 2 cone-traces N - 1 more from the voxels, ping-pong; "many"
    # gathers one more a frame from the previous frame's volume (feedback), converging to unlimited bounces.
    bounces: int | str = option(1, "light bounces in the voxels: 1 = direct light only, N >= 2 adds N - 1 bounces "
                                "cone-traced from the voxels, many = unlimited, one more bounce a frame (dense)",
                                lo=1, hi=MAX_BOUNCES, parse=parse_bounces, why="each bounce costs a full gather")
    bounce_update: str | int = option("every", "how the bounce volumes follow a change: every (all of them, the "
                                      "frame the voxels change) or K (the changed region at once, the rest one "
                                      "1/K slab a frame)", lo=1, hi=MAX_BOUNCE_UPDATE, parse=parse_bounce_update)
    # The movers' sky shadows (vbct/passes/sky_defer.py): re-injected exactly the frame they move, or in 1/K slabs.
    sky_update: str | int = option("every", "how the voxels follow the moving objects' sky shadows: every (the "
                                   "frame they move) or K (one 1/K slab a frame, exact 2K - 2 frames after they stop; "
                                   "the sun and point lights stay exact)", lo=1, hi=MAX_BOUNCE_UPDATE,
                                   parse=parse_sky_update)

    @classmethod
    def create(cls, structure: str = "none", **flat: Any) -> RenderSettings:
        return cls(structure=structure, voxel=_structure_settings(structure)).replace(**flat)

    def replace(self, **flat: Any) -> RenderSettings:
        """A validated copy with ``flat`` changes routed to this, the trace or the structure settings. A new
        ``structure`` keeps the shared structure settings (voxels, coverage) that the new one also has."""
        s = dataclasses.replace(self)
        if "structure" in flat and flat["structure"] != self.structure:
            s.structure = flat.pop("structure")
            s.voxel = _carry_over(self.voxel, _structure_settings(s.structure))
        flat.pop("structure", None)
        own = {f.name for f in dataclasses.fields(self)} - {"voxel", "trace", "structure"}
        trace_keys, voxel_keys = _aliases(TraceSettings), _aliases(type(s.voxel)) if s.voxel is not None else {}
        if "preset" in flat:  # the bundle first (what this structure has of it); keys given beside it win
            from vbct.presets import preset_settings

            bundle = preset_settings(flat["preset"])
            flat = {**{k: v for k, v in bundle.items() if k in own or k in trace_keys or k in voxel_keys}, **flat}
        mine = {k: v for k, v in flat.items() if k in own}
        trace = {trace_keys[k]: v for k, v in flat.items() if k in trace_keys and k not in own}
        voxel = {voxel_keys[k]: v for k, v in flat.items() if k in voxel_keys and k not in own and k not in trace_keys}
        unknown = sorted(set(flat) - set(mine) - {k for k in flat if k in trace_keys or k in voxel_keys})
        if unknown:
            raise VbctError(_unknown_message(unknown, s.structure))
        s = dataclasses.replace(s, **mine)
        if trace:
            s.trace = s.trace.replace_checked(**trace)
        if voxel:
            s.voxel = s.voxel.replace_checked(**voxel)
        s.validate()
        return s

    @property
    def traced_terms(self) -> tuple[str, ...]:
        """Terms the cone tracer must compute: the enabled traced terms, or the one a voxel view shows."""
        if self.structure == "none":
            return ()
        if self.view in VOXEL_VIEWS:
            return (self.view,) if self.view != "voxels" else ("voxels",)
        return tuple(t for t in self.terms if t in TRACED_TERMS)

    @property
    def render_size(self) -> tuple[int, int]:
        """The size the pixel passes (G-buffer, direct, cone trace, composite) render at: ssaa x the image."""
        return self.width * self.ssaa, self.height * self.ssaa

    def validate(self) -> None:
        if not (8 <= self.width <= MAX_IMAGE_SIDE and 8 <= self.height <= MAX_IMAGE_SIDE):
            raise VbctError(f"image size {self.width}x{self.height} out of range (8..{MAX_IMAGE_SIDE} per side)")
        if isinstance(self.ssaa, bool) or not isinstance(self.ssaa, int):
            raise VbctError(f"--ssaa {self.ssaa!r}: must be a whole number from 1 to {MAX_SSAA}")
        Options.validate(self)  # the option() fields: materials, ssaa
        if max(self.render_size) > MAX_IMAGE_SIDE:
            w, h = self.render_size
            raise VbctError(f"--ssaa {self.ssaa} at {self.width}x{self.height} renders {w}x{h}, over "
                            f"{MAX_IMAGE_SIDE} per side; use a smaller --ssaa or --size")
        unknown = [t for t in self.terms if t not in TERMS]
        if unknown:
            raise VbctError(f"unknown term(s) {', '.join(unknown)} (choose from {', '.join(TERMS)})")
        if self.view not in VIEWS:
            raise VbctError(f"unknown view '{self.view}' (choose from {', '.join(VIEWS)})")
        if self.view in VOXEL_VIEWS and self.structure == "none":
            raise VbctError(f"--view {self.view} needs a voxel structure (--structure "
                            f"{'|'.join(_registry().names())})")
        from vbct.presets import PRESET_NAMES

        if self.preset not in PRESET_NAMES:
            raise VbctError(f"--preset {self.preset}: choose from {', '.join(PRESET_NAMES)}")
        for flag, value in (("--bounce-update", self.bounce_update), ("--sky-update", self.sky_update)):
            if isinstance(value, str) and value != "every":
                raise VbctError(f"{flag} {value}: use every or a whole number of frames 1 to {MAX_BOUNCE_UPDATE}")
        self._validate_bounces()
        if more_bounces(self.bounces) and self.structure == "none":
            raise VbctError(f"--bounces {self.bounces}: needs a voxel structure (--structure dense)")
        if not 1 <= self.shadow_cascades <= 4:
            raise VbctError(f"--shadow-cascades {self.shadow_cascades}: must be 1 to 4")
        if not self.inject_shadow_texels > 0:
            raise VbctError(f"inject_shadow_texels {self.inject_shadow_texels}: texels per voxel, must be positive")
        if self.view_level < 0:
            raise VbctError(f"--view-level {self.view_level}: must be 0 or more")
        if self.memory_budget is not None and self.memory_budget <= 0 and self.memory_budget != AUTO_BUDGET:
            raise VbctError(f"--memory-budget {self.memory_budget}: must be a positive number of bytes")
        self.trace.validate()
        if self.voxel is not None:
            self.voxel.validate()

    def _validate_bounces(self) -> None:
        if isinstance(self.bounces, bool) or not (isinstance(self.bounces, int) or self.bounces == UNLIMITED):
            raise VbctError(f"--bounces {self.bounces}: use 1 to {MAX_BOUNCES} or {UNLIMITED}")
        if self.bounces == UNLIMITED and self.bounce_update != "every":
            raise VbctError(f"--bounces {UNLIMITED} --bounce-update {self.bounce_update}: unlimited bounces already "
                            f"gather one bounce a frame over the whole grid; use --bounce-update every")

    def summary(self) -> dict[str, Any]:
        """JSON-able settings (the structure's under ``voxel``)."""
        return dataclasses.asdict(self)


def _registry() -> Any:
    from vbct.structures import registry

    return registry


def _structure_settings(structure: str) -> Any:
    if structure == "none":
        return None
    return _registry().spec(structure).settings()


def _carry_over(old: Any, new: Any) -> Any:
    if old is None or new is None:
        return new
    shared = {f.name: getattr(old, f.name) for f in dataclasses.fields(old)
              if f.name in new.field_names() and getattr(old, f.name) != f.default}
    return new.replace_checked(**shared) if shared else new


def _unknown_message(unknown: list[str], structure: str) -> str:
    registry = _registry()
    owners = []
    for key in unknown:
        holders = [n for n in registry.names() if key in _aliases(registry.spec(n).settings)]
        if holders:
            owners.append(f"'{key}' is a setting of {' and '.join(holders)}, not of structure '{structure}'")
        else:
            owners.append(f"unknown setting '{key}'")
    return "; ".join(owners)
