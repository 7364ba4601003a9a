"""The viewer's HUD (Dear ImGui, F1): frame rate, per-pass ms as a stacked bar over the last frames, memory per
group, the structure and its settings, cone tracing, output, animation, camera path, screenshot and the camera
position. Every widget goes through vbct.viewer_controls.Controls (settings via Renderer.configure)."""

from __future__ import annotations

import dataclasses
from collections import deque
from pathlib import Path
from typing import Any

from vbct.settings import TERMS, VIEWS
from vbct.viewer_controls import Controls, structure_names

HISTORY = 90  # frames in the stacked bar
BAR_HEIGHT = 60.0
PALETTE = ((230, 85, 13), (49, 130, 189), (49, 163, 84), (117, 107, 177), (222, 158, 214), (253, 174, 107),
           (158, 202, 225), (161, 217, 155), (188, 189, 34), (140, 86, 75), (127, 127, 127), (23, 190, 207))


class FrameHistory:
    """The last HISTORY frames: wall time between presents (fps) and per-pass GPU/CPU ms."""

    def __init__(self) -> None:
        self.frames: deque[tuple[float, dict[str, float]]] = deque(maxlen=HISTORY)
        self.colours: dict[str, tuple[int, int, int]] = {}
        self.memory: dict[str, int] = {}

    def add(self, wall_ms: float, result: Any) -> None:
        self.frames.append((wall_ms, dict(result.passes)))
        self.memory = dict(result.memory_bytes)
        for name in result.passes:
            self.colours.setdefault(name, PALETTE[len(self.colours) % len(PALETTE)])

    def median_wall_ms(self, last: int = 30) -> float:
        walls = sorted(w for w, _ in list(self.frames)[-last:])
        return walls[len(walls) // 2] if walls else 0.0


def _col(imgui: Any, rgb: tuple[int, int, int], alpha: int = 255) -> int:
    return imgui.IM_COL32(rgb[0], rgb[1], rgb[2], alpha)


def preset_line(info: dict[str, Any]) -> str:
    """The HUD's line naming the active preset and render size (and the window it is scaled to)."""
    return (f"preset {info['preset']}   render {info['render_size'][0]}x{info['render_size'][1]} -> window "
            f"{info['window_size'][0]}x{info['window_size'][1]} ({info['resize']})")


def _timing(imgui: Any, hist: FrameHistory, info: dict[str, Any]) -> None:
    wall = hist.median_wall_ms()
    fps = 1000.0 / wall if wall > 0 else 0.0
    last = hist.frames[-1][1] if hist.frames else {}
    imgui.text(f"{fps:.2f} fps   frame {wall:.1f} ms (median of 30)   passes {sum(last.values()):.1f} ms")
    imgui.text(preset_line(info))
    frames = list(hist.frames)
    top = max((sum(p.values()) for _, p in frames), default=1.0) or 1.0
    draw = imgui.get_window_draw_list()
    origin = imgui.get_cursor_screen_pos()
    width = 3.0
    for i, (_, passes) in enumerate(frames):
        y = origin.y + BAR_HEIGHT
        for name, ms in passes.items():
            h = BAR_HEIGHT * ms / top
            draw.add_rect_filled(imgui.ImVec2(origin.x + i * width, y - h),
                                 imgui.ImVec2(origin.x + (i + 1) * width - 1, y), _col(imgui, hist.colours[name]))
            y -= h
    imgui.dummy(imgui.ImVec2(HISTORY * width, BAR_HEIGHT))
    imgui.text(f"bar top {top:.1f} ms")
    for name, ms in sorted(last.items(), key=lambda kv: -kv[1]):
        imgui.text_colored(imgui.ImVec4(*(c / 255 for c in hist.colours.get(name, (200, 200, 200))), 1.0),
                           f"  {name:<22} {ms:8.2f} ms")


def _memory(imgui: Any, hist: FrameHistory, controls: Controls) -> None:
    if not imgui.collapsing_header("memory per group"):
        return
    for group, nbytes in hist.memory.items():
        imgui.text(f"  {group:<16} {nbytes / 2**20:9.2f} MiB")
    imgui.text(f"  total            {sum(hist.memory.values()) / 2**20:9.2f} MiB")
    cache = controls.renderer.structures
    if cache is not None and cache.kept:
        kept = ", ".join(f"{n} {b / 2**20:.1f} MiB" for n, b in cache.bytes().items())
        imgui.text(f"  kept (LRU first): {kept}")


def _settings_widgets(imgui: Any, controls: Controls) -> None:
    """The structure's own settings, from its typed dataclass (choices, flags, power-of-two ranges)."""
    voxel = controls.settings.voxel
    if voxel is None:
        return
    for f in dataclasses.fields(voxel):
        meta = f.metadata.get("vbct", {})
        if not meta.get("cli"):
            continue
        value = getattr(voxel, f.name)
        if isinstance(value, bool):
            changed, new = imgui.checkbox(f.name, value)
        elif meta.get("choices"):
            choices = ([None] if f.default is None else []) + list(meta["choices"])  # None: the derived default
            labels = ["default" if c is None else str(c) for c in choices]
            changed, index = imgui.combo(f.name, choices.index(value) if value in choices else 0, labels)
            new = choices[index]
        elif meta.get("power_of_two"):
            options = [1 << k for k in range(3, 11) if meta["lo"] <= 1 << k <= min(meta["hi"], 512)]
            changed, index = imgui.combo(f.name, options.index(value) if value in options else 0,
                                         [str(o) for o in options])
            new = options[index]
        elif isinstance(value, int):
            changed, new = imgui.slider_int(f.name, value, int(meta["lo"]), int(meta["hi"]))
        else:
            continue
        if changed and new != value:
            controls.change(**{f.name: new})


def _preset(imgui: Any, controls: Controls) -> None:
    """The quality preset (vbct.presets) and the two settings it bundles besides the cone count."""
    from vbct.presets import PRESET_NAMES

    s = controls.settings
    names = list(PRESET_NAMES)
    changed, index = imgui.combo("preset", names.index(s.preset) if s.preset in names else 0, names)
    if changed and names[index] != s.preset:
        controls.change(preset=names[index])
    scales = [1, 2, 4]
    changed, index = imgui.combo("GI scale 1/S", scales.index(s.trace.gi_scale) if s.trace.gi_scale in scales else 0,
                                 [str(v) for v in scales])
    if changed:
        controls.change(gi_scale=scales[index])
    changed, on = imgui.checkbox("temporal accumulation", s.trace.temporal == "on")
    if changed:
        controls.change(temporal="on" if on else "off")


def _structure(imgui: Any, controls: Controls) -> None:
    s, st = controls.settings, controls.state
    names = structure_names()
    changed, index = imgui.combo("structure (F2-F5, Tab)", names.index(s.structure) if s.structure in names else 0,
                                 names)
    if changed and names[index] != s.structure:
        controls.structure(names[index])
    if st.build:
        imgui.text("built: " + ", ".join(f"{n} {ms:.0f} ms" for n, ms in st.build.items()))
    _settings_widgets(imgui, controls)
    if not imgui.collapsing_header("cone tracing", imgui.TreeNodeFlags_.default_open):
        return
    _preset(imgui, controls)
    changed, cones = imgui.slider_int("cones (N/M)", s.trace.cones, 1, 32)
    if changed:
        controls.change(cones=cones)
    changed, aperture = imgui.slider_float("aperture deg", s.trace.aperture_deg, 5.0, 120.0, "%.0f")
    if changed:
        controls.change(aperture_deg=aperture)


def _output(imgui: Any, controls: Controls) -> None:
    s = controls.settings
    if not imgui.collapsing_header("output", imgui.TreeNodeFlags_.default_open):
        return
    for i, term in enumerate(TERMS):
        if i:
            imgui.same_line()
        changed, _ = imgui.checkbox(f"{term} ({'ZXCV'[i]})", term in s.terms)
        if changed:
            controls.toggle_term(term)
    changed, index = imgui.combo("view (1-7)", VIEWS.index(s.view), list(VIEWS))
    if changed:
        controls.view(VIEWS[index])
    if s.view == "voxels":
        changed, level = imgui.slider_int("voxel level ([ ])", s.view_level, 0, 9)
        if changed:
            controls.change(view_level=level)
    changed, exposure = imgui.slider_float("exposure (+/-)", s.exposure, 0.05, 16.0, "%.2f",
                                           imgui.SliderFlags_.logarithmic)
    if changed:
        controls.change(exposure=exposure)


def _animation_and_path(imgui: Any, controls: Controls, now: float) -> None:
    st = controls.state
    if not imgui.collapsing_header("animation, camera path, screenshot", imgui.TreeNodeFlags_.default_open):
        return
    changed, paused = imgui.checkbox("pause (Space)", st.paused)
    if changed:
        st.paused = paused
    imgui.same_line()
    changed, speed = imgui.slider_float("speed (, .)", st.anim_speed, 1 / 16, 16.0, "%.3g",
                                        imgui.SliderFlags_.logarithmic)
    if changed:
        st.anim_speed = speed
    if imgui.button("stop (P)" if st.play_t is not None else "play (P)"):
        controls.play()
    imgui.same_line()
    if imgui.button("stop + save (R)" if st.recording is not None else "record (R)"):
        controls.record(now)
    imgui.same_line()
    if imgui.button("screenshot (K)"):
        st.shot = True
    slowed = f"   clock x{st.clock_rate:.2f} (--clock-cap)" if st.clock_rate < 0.999 else ""
    imgui.text(f"t = {st.anim_time:.2f} s" + (f"   playing {st.play_t:.2f} s" if st.play_t is not None else "") + slowed
               + (f"   REC {len(st.recording)} keys -> {Path(controls.record_path).name}"
                  if st.recording is not None else ""))


def draw_hud(controls: Controls, hist: FrameHistory, info: dict[str, Any], now: float) -> tuple[int, int, int, int]:
    """Build this frame's HUD window (between ImGuiLayer.new_frame and render); returns its rectangle in window
    pixels (x, y from the top left, w, h), where it draws."""
    from imgui_bundle import imgui

    imgui.set_next_window_pos(imgui.ImVec2(8, 8), imgui.Cond_.first_use_ever)
    # At most about half the window wide, whatever its text: an auto-sized HUD grown by a long line (a path) would
    # cover the view, and the drags and wheel notches over it would go to the HUD instead of the camera.
    display = imgui.get_io().display_size
    imgui.set_next_window_size_constraints(imgui.ImVec2(0, 0), imgui.ImVec2(max(320.0, 0.5 * display.x - 16),
                                                                            max(120.0, display.y - 16)))
    imgui.set_next_window_bg_alpha(0.75)
    imgui.begin("vbct (F1 hides)", None, imgui.WindowFlags_.always_auto_resize)
    imgui.text(f"{info['scene']}   structure {controls.settings.structure}")
    _timing(imgui, hist, info)
    _memory(imgui, hist, controls)
    _structure(imgui, controls)
    _output(imgui, controls)
    _animation_and_path(imgui, controls, now)
    eye = info["eye"]
    imgui.text(f"camera ({eye[0]:.3g}, {eye[1]:.3g}, {eye[2]:.3g})  speed {info['speed']:.3g}/s (wheel)")
    if controls.state.message:
        imgui.text_wrapped(controls.state.message[:300])
    pos, size = imgui.get_window_pos(), imgui.get_window_size()
    imgui.end()
    return (int(pos.x), int(pos.y), int(size.x + 0.999), int(size.y + 0.999))
