"""Quality presets: ``--preset interactive|quality|reference`` bundle the settings that trade image quality for
frame time (GI resolution, temporal accumulation, cone count, the sun cascades' mode and size; the voxel
model once a preset picks one). ``reference`` is the full-rate trace every image test pins; ``interactive``
is the default on a software renderer (llvmpipe), ``quality`` on a GPU.

A preset only fills in defaults: a setting given beside it (``--preset interactive --cones 9``) wins, and the
settings record the preset's name (``RenderSettings.preset``) so the render and bench JSON say what ran.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from vbct.errors import VbctError


@dataclass(frozen=True)
class Preset:
    description: str
    gi_scale: int
    temporal: str
    cones: int
    specular_rate: str = "full"  # the specular cone per pixel, or with the diffuse cones at the GI scale ("gi")
    # The viewer's smallest render size (vbct view scales the window down to it, keeping its aspect, and upscales
    # the image to the window); None = the render size is the window's.
    view_size: tuple[int, int] | None = None
    # Hooks for the directional-voxels and shadow work: a voxel model (dense's --voxel-model) / shadow mode a
    # preset picks, applied to the structures whose settings declare the key. None = not part of the bundle
    # (the settings' own default applies: every preset renders the default voxel model today).
    voxel_model: str | None = None
    shadow_mode: str | None = None  # RenderSettings.shadow_mode (vbct/cascade_keeper.py)
    shadow_size: int | None = None  # texels per side of each sun cascade

    def settings(self) -> dict[str, Any]:
        out: dict[str, Any] = {"gi_scale": self.gi_scale, "temporal": self.temporal, "cones": self.cones,
                               "specular_rate": self.specular_rate}
        for key in ("voxel_model", "shadow_mode", "shadow_size"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        return out


PRESETS: dict[str, Preset] = {
    # Diffuse cones at half resolution, accumulated over frames with rotated cones and jittered samples.
    # Cascades kept while the camera stays inside their margin (vbct/cascade_keeper.py), 1024^2 each: a
    # cascade's static redraw is fill-bound on llvmpipe (Sponza: ~2.7x faster than at 2048^2), and the sun's
    # direct term on Sponza stays within 0.3 % of the path-traced one (bench/results/shadow_accuracy.md).
    "interactive": Preset("half-resolution diffuse cones, temporally accumulated; cached 1024^2 sun cascades",
                          gi_scale=2, temporal="on", cones=6, shadow_mode="cached", shadow_size=1024),
    # Full rate with more cones and no history: temporal accumulation at full resolution flickered 2.4x the
    # reference (vbct.stability on the atrium: 0.097 against 0.040; its 3 x 3 clamp box is too small for the
    # frame-wide change of a cone rotation), so a GPU spends its time on cones instead.
    "quality": Preset("full-rate trace with 9 cones, no history; cached sun cascades", gi_scale=1, temporal="off",
                      cones=9, shadow_mode="cached"),
    # Today's full-rate trace: one fixed cone set per pixel per frame, no history (the golden images).
    "reference": Preset("full-rate trace, no history (the golden images)", gi_scale=1, temporal="off", cones=6),
}
PRESET_NAMES = tuple(PRESETS)


def preset_settings(name: str) -> dict[str, Any]:
    """The RenderSettings keywords of a preset, and ``preset`` itself."""
    if name not in PRESETS:
        raise VbctError(f"--preset {name}: choose from {', '.join(PRESET_NAMES)}")
    return {**PRESETS[name].settings(), "preset": name}


def default_preset(caps: Any) -> str:
    """``interactive`` on a software renderer (vbct.gl.Capabilities.is_llvmpipe), ``quality`` on a GPU."""
    return "interactive" if caps.is_llvmpipe else "quality"
