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
    bounces: int | None = None  # RenderSettings.bounces (vbct/structures/bounces.py); None: 1, direct light only
    bounce_update: str | int | None = None  # RenderSettings.bounce_update
    sky_update: str | int | None = None  # RenderSettings.sky_update (None: every, the movers' sky exact)
    diffuse_step: float | None = None  # TraceSettings.diffuse_step / specular_step: the cones' steps, in
    specular_step: float | None = None  # diameters

    def settings(self) -> dict[str, Any]:
        out: dict[str, Any] = {"gi_scale": self.gi_scale, "temporal": self.temporal, "cones": self.cones,
                               "specular_rate": self.specular_rate}
        for key in ("voxel_model", "shadow_mode", "shadow_size", "bounces", "bounce_update", "sky_update",
                    "diffuse_step", "specular_step"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        return out


PRESETS: dict[str, Preset] = {
    # Diffuse cones at half resolution, accumulated over frames with rotated cones and jittered samples; the
    # specular cone traced with them and upsampled (at full rate it cost as much as the 6 low-res diffuse cones:
    # Sponza 640x360, 139 against 145 ms). GI scale 4 was measured and left out: on the atrium (dense 32^3,
    # 128x72, bench/stability.py) its flicker is 0.087 against the reference preset's 0.060 (scale 2: 0.062),
    # its indirect RMSE 1.47-1.49x the reference's on a cut and 1.05-1.14x after 16 frames (scale 2: 1.17-1.19x,
    # 0.68-0.75x). In the viewer it renders at 640x360 at least, scaled to the window.
    # Cascades kept while the camera stays inside their margin (vbct/cascade_keeper.py), 1024^2 each: a
    # cascade's static redraw is fill-bound on llvmpipe (Sponza: ~2.7x faster than at 2048^2), and the sun's
    # direct term on Sponza stays within 0.3 % of the path-traced one (bench/results/shadow_accuracy.md).
    # Cone steps (in cone diameters): the diffuse cones step 2 (the reference 1), the specular cone 1 (the
    # reference 0.5). A diffuse cone's diameter grows with t, so its samples lie (1 + step x 2 tan 30 deg) apart in
    # t: ~8 a cone at 1, ~5 at 2, and the trace is fetch-bound. Sponza 640x360, dense 64^3, conetrace_lowres
    # CPU ms (4-6 re-runs of one frame): diffuse 1 -> 2: 266-278 -> 178-190 (-30 %); specular 0.5 -> 1: -8 to
    # -11 %. Indirect RMSE against a 32-cone trace, relative to the reference preset's (issue 12: <= 1.5 first
    # frame, <= 1.15 after 16): atrium 3 poses 1.20-1.22 -> 1.33-1.38 and 0.67-0.74 -> 0.73-0.78; Sponza
    # 1.06 -> 1.21 and 0.73 -> 0.82. Flicker (atrium) 0.0528 -> 0.0541 (reference 0.0508), popping ratio
    # 2.32 -> 2.30 (bench/results/perf_frame.md).
    # The movers' sky shadows in 1/8 slabs a frame and their sky-map tiles round-robin (vbct/passes/sky_defer.py;
    # exact 2K - 2 = 14 frames after they stop): Sponza dense 64^3 inject 634-1462 -> 264-600 ms a moving frame
    # with the slabs (paired, load 4.5-7; bench/results/sky_update.md), sky-map update 99-170 -> 13-23 ms with
    # the tiles (paired, load 1.1-1.3); quiet bench: inject 37 ms (bench/results/bench_sponza).
    "interactive": Preset("half-resolution diffuse and specular cones, diffuse temporally accumulated, longer "
                          "cone steps; cached 1024^2 sun cascades", gi_scale=2, temporal="on",
                          cones=6, specular_rate="gi", view_size=(640, 360), shadow_mode="cached", shadow_size=1024,
                          diffuse_step=2.0, specular_step=1.0, sky_update=8),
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


def view_render_size(name: str, window: tuple[int, int]) -> tuple[int, int]:
    """The viewer's render size for a window under preset ``name``: the window scaled down, keeping its aspect,
    until one side reaches the preset's ``view_size`` (so both are at least that; never above the window);
    the window's own size for a preset without one (``quality`` and ``reference``: full quality)."""
    want = PRESETS[name].view_size if name in PRESETS else None
    if want is None:
        return window
    scale = min(1.0, max(want[0] / window[0], want[1] / window[1]))
    return (max(1, round(window[0] * scale)), max(1, round(window[1] * scale)))
