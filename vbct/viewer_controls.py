"""What the viewer's keys and HUD change: settings (applied through Renderer.configure at the start of the next
frame, never by touching passes), animation, camera-path playback and recording, screenshots.

Keys (glfw names): F1 HUD; Esc quit; W/A/S/D/Q/E move (Shift x4; the wheel scales the speed); left drag look;
1..7 view composite/direct/diffuse/specular/ao/albedo/voxels; [ ] voxel view level; F2..F5 structure
none/dense/clipmap/svo, Tab next structure; Z/X/C/V toggle the direct/diffuse/specular/ao terms; N/M fewer/more
cones; +/- exposure; Space pause; , . animation speed /2 x2; P play the camera path; R record (again: stop and
save); K screenshot (with its HUD-less twin).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vbct.errors import VbctError
from vbct.settings import TERMS, VIEWS, VOXEL_VIEWS

log = logging.getLogger(__name__)


@dataclass
class ViewState:
    """Everything the viewer keeps between frames besides the settings and the camera."""

    hud: bool = True
    quit: bool = False
    paused: bool = False
    anim_time: float = 0.0
    anim_speed: float = 1.0
    play_t: float | None = None  # seconds into the camera path being played
    clock_rate: float = 1.0  # scene seconds per wall second last frame (< 1 where --clock-cap bound)
    recording: list[Any] | None = None  # CameraKey per frame while recording
    record_t0: float = 0.0
    shot: bool = False  # save a screenshot (and its HUD-less twin) this frame
    message: str = ""  # the last action's outcome, shown in the HUD
    build: dict[str, float] = field(default_factory=dict)  # structure -> build ms (constructor + first frame)


def structure_names() -> list[str]:
    from vbct.structures import available_structures, registry

    return [registry.NONE, *available_structures()]


class Controls:
    """Queues setting changes (``change``) and applies them all at the next frame's start (``apply``)."""

    def __init__(self, renderer: Any, state: ViewState, record_path: Path, camera_path: Any,
                 structure_flags: dict[str, Any] | None = None) -> None:
        self.renderer, self.state = renderer, state
        self.record_path, self.camera_path = record_path, camera_path
        self.pending: dict[str, Any] = {}
        # Structure settings the user chose (command line, HUD): applied to every structure that has them when
        # it is switched to, so `--structure none --voxels 16` then F3 gives a 16^3 grid.
        self.structure_flags: dict[str, Any] = dict(structure_flags or {})
        self.built_now: str | None = None  # structure built by the last apply (its first frame completes it)

    @property
    def settings(self) -> Any:
        return self.renderer.settings

    def change(self, **changes: Any) -> None:
        voxel = self.settings.voxel
        if voxel is not None:
            self.structure_flags.update({k: v for k, v in changes.items() if k in voxel.field_names()})
        self.pending.update(changes)

    def apply(self) -> float:
        """Configure the renderer with every queued change; returns the wall ms it took (0 when none).
        Changes the settings refuse (e.g. a traced view without a structure) are dropped with a message."""
        if not self.pending:
            return 0.0
        changes, self.pending = self.pending, {}
        t0 = time.perf_counter()
        try:
            self.renderer.configure(**changes)
        except VbctError as exc:
            self.state.message = str(exc)
            log.warning("%s", exc)
            return 0.0
        cache = self.renderer.structures
        self.built_now = cache.last_built if cache is not None else None
        if cache is not None:
            cache.last_built = None
        ms = (time.perf_counter() - t0) * 1000.0
        self.state.message = ", ".join(f"{k}={v}" for k, v in changes.items())
        return ms

    # --- settings ------------------------------------------------------------------------------------
    def structure(self, name: str) -> None:
        changes: dict[str, Any] = {"structure": name}
        if name != "none":
            from vbct.structures import registry

            fields = registry.spec(name).settings.field_names()
            changes.update({k: v for k, v in self.structure_flags.items() if k in fields})
        view = self.pending.get("view", self.settings.view)
        if name == "none" and view in VOXEL_VIEWS:
            changes["view"] = "composite"
        self.change(**changes)

    def next_structure(self) -> None:
        names = structure_names()
        current = self.pending.get("structure", self.settings.structure)
        self.structure(names[(names.index(current) + 1) % len(names)] if current in names else names[0])

    def toggle_term(self, term: str) -> None:
        terms = list(self.pending.get("terms", self.settings.terms))
        terms = [t for t in terms if t != term] if term in terms else [t for t in TERMS if t in [*terms, term]]
        self.change(terms=tuple(terms))

    def view(self, name: str) -> None:
        structure = self.pending.get("structure", self.settings.structure)
        if name in VOXEL_VIEWS and structure == "none":
            self.state.message = f"view {name} needs a voxel structure (F3..F5)"
            return
        self.change(view=name)

    def view_level(self, delta: int) -> None:
        self.change(view_level=max(0, self.pending.get("view_level", self.settings.view_level) + delta))

    def cones(self, delta: int) -> None:
        self.change(cones=min(32, max(1, self.pending.get("cones", self.settings.trace.cones) + delta)))

    def exposure(self, factor: float) -> None:
        self.change(exposure=self.pending.get("exposure", self.settings.exposure) * factor)

    # --- animation, camera path, screenshot ----------------------------------------------------------
    def toggle_pause(self) -> None:
        self.state.paused = not self.state.paused

    def anim_speed(self, factor: float) -> None:
        self.state.anim_speed = min(16.0, max(1.0 / 16.0, self.state.anim_speed * factor))

    def play(self) -> None:
        st = self.state
        if self.camera_path is None:
            st.message = "no camera path to play (the scene has none; record one with R)"
            return
        st.play_t = 0.0 if st.play_t is None else None

    def record(self, now: float) -> None:
        st = self.state
        if st.recording is None:
            st.recording, st.record_t0 = [], now
            st.message = "recording"
            return
        self.save_recording()

    def save_recording(self) -> None:
        from vbct.scene.camera_path import save_camera_path
        from vbct.scene.model import CameraPath

        st = self.state
        keys, st.recording = st.recording, None
        if not keys:
            st.message = "nothing recorded"
            return
        save_camera_path(self.record_path, CameraPath(keys))  # atomic (vbct.outputs)
        self.camera_path = CameraPath(keys)  # P now plays what was just recorded
        st.message = f"recorded {len(keys)} keys to {self.record_path}"
        log.info("%s", st.message)

    def key(self, name: str, shift: bool, now: float) -> None:
        """One key press (glfw key name as in KEY_NAMES), in the order it happened."""
        action = _KEY_ACTIONS.get(name)
        if action is not None:
            action(self, shift, now)


def _views() -> dict[str, Any]:
    return {str(i + 1): (lambda c, _s, _n, v=v: c.view(v)) for i, v in enumerate(VIEWS)}


def _set(attr: str, value: Any) -> Any:
    return lambda c, _s, _n: setattr(c.state, attr, value if value is not None else not getattr(c.state, attr))


_KEY_ACTIONS: dict[str, Any] = {
    "ESCAPE": _set("quit", True), "F1": _set("hud", None), "K": _set("shot", True),
    "F2": lambda c, _s, _n: c.structure("none"), "F3": lambda c, _s, _n: c.structure("dense"),
    "F4": lambda c, _s, _n: c.structure("clipmap"), "F5": lambda c, _s, _n: c.structure("svo"),
    "TAB": lambda c, _s, _n: c.next_structure(),
    "Z": lambda c, _s, _n: c.toggle_term("direct"), "X": lambda c, _s, _n: c.toggle_term("diffuse"),
    "C": lambda c, _s, _n: c.toggle_term("specular"), "V": lambda c, _s, _n: c.toggle_term("ao"),
    "N": lambda c, _s, _n: c.cones(-1), "M": lambda c, _s, _n: c.cones(+1),
    "LEFT_BRACKET": lambda c, _s, _n: c.view_level(-1), "RIGHT_BRACKET": lambda c, _s, _n: c.view_level(+1),
    "EQUAL": lambda c, _s, _n: c.exposure(1.25), "KP_ADD": lambda c, _s, _n: c.exposure(1.25),
    "MINUS": lambda c, _s, _n: c.exposure(0.8), "KP_SUBTRACT": lambda c, _s, _n: c.exposure(0.8),
    "SPACE": lambda c, _s, _n: c.toggle_pause(),
    "COMMA": lambda c, _s, _n: c.anim_speed(0.5), "PERIOD": lambda c, _s, _n: c.anim_speed(2.0),
    "P": lambda c, _s, _n: c.play(), "R": lambda c, _s, now: c.record(now),
    **_views(),
}
