"""The viewer's input: glfw callbacks append to a queue that the frame drains at its start, so a key tapped and
released between two frames (Esc included) is still seen, in order, and movement integrates how long each key
was really held instead of sampling its state once per frame.

Movement is frame-rate independent (distance = speed x held seconds) but capped per frame (MAX_STEP_S of
motion), so that at 4 s per frame a held key moves the camera by a controllable step, not out of the building.
The speed is relative to the scene's size and the mouse wheel scales it.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

MAX_STEP_S = 0.1  # at most this many seconds of motion per frame
BASE_SPEED = 0.15  # scene diagonals per second at wheel position 0
WHEEL_FACTOR = 1.25  # speed factor per wheel notch
LOOK_RADIANS_PER_PIXEL = 0.004
MOVE_KEYS = ("W", "S", "A", "D", "Q", "E")


@dataclass(frozen=True)
class InputEvent:
    """One callback's worth of input. ``kind``: key (code, action, mods), char (codepoint), button (button,
    action, mods), cursor (x, y), scroll (dx, dy), resize (framebuffer w, h). ``t``: glfw time in seconds."""

    kind: str
    a: float = 0.0
    b: float = 0.0
    c: float = 0.0
    t: float = 0.0


class InputQueue:
    """glfw callbacks -> a deque; ``drain`` hands the frame everything that arrived since the last one."""

    def __init__(self, window: Any) -> None:
        import glfw

        self.events: deque[InputEvent] = deque()
        now = glfw.get_time
        push = self.events.append
        glfw.set_key_callback(window, lambda _w, k, _s, action, mods: push(InputEvent("key", k, action, mods, now())))
        glfw.set_char_callback(window, lambda _w, cp: push(InputEvent("char", cp, t=now())))
        glfw.set_mouse_button_callback(window, lambda _w, b, action, mods:
                                       push(InputEvent("button", b, action, mods, now())))
        glfw.set_cursor_pos_callback(window, lambda _w, x, y: push(InputEvent("cursor", x, y, t=now())))
        glfw.set_scroll_callback(window, lambda _w, dx, dy: push(InputEvent("scroll", dx, dy, t=now())))
        glfw.set_framebuffer_size_callback(window, lambda _w, w, h: push(InputEvent("resize", w, h, t=now())))

    def drain(self) -> list[InputEvent]:
        out = list(self.events)
        self.events.clear()
        return out


@dataclass
class HeldKeys:
    """Which movement keys are down and for how long within the current frame (from event times)."""

    down: dict[int, float] = field(default_factory=dict)  # key -> time it went down (or the frame start)
    held: dict[int, float] = field(default_factory=dict)  # key -> seconds held during this frame
    frame_start: float = 0.0

    def begin(self, t: float) -> None:
        self.held = {}
        self.frame_start = t

    def press(self, key: int, t: float) -> None:
        self.down.setdefault(key, t)

    def release(self, key: int, t: float) -> None:
        start = self.down.pop(key, None)
        if start is not None:
            self.held[key] = self.held.get(key, 0.0) + max(0.0, t - max(start, self.frame_start))

    def end(self, t: float) -> dict[int, float]:
        """Seconds each key was held in [frame start, t]; keys still down count until t."""
        out = dict(self.held)
        for key, start in self.down.items():
            out[key] = out.get(key, 0.0) + max(0.0, t - max(start, self.frame_start))
        return out

    def is_down(self, key: int) -> bool:
        return key in self.down


class FlyCamera:
    """Yaw/pitch camera moving in the scene's units at a speed relative to the scene's size."""

    def __init__(self, eye: Any, target: Any, fov: float, near: float, far: float, diagonal: float) -> None:
        self.eye = np.asarray(eye, dtype=np.float64)
        d = np.asarray(target, dtype=np.float64) - self.eye
        d /= np.linalg.norm(d)
        self.yaw = math.atan2(d[2], d[0])
        self.pitch = math.asin(max(-1.0, min(1.0, d[1])))
        self.fov, self.near, self.far = fov, near, far
        self.diagonal = float(diagonal)
        self.wheel = 0.0  # notches: speed = BASE_SPEED * diagonal * WHEEL_FACTOR ** wheel

    @property
    def speed(self) -> float:
        return BASE_SPEED * self.diagonal * WHEEL_FACTOR ** self.wheel

    @property
    def forward(self) -> np.ndarray:
        cp = math.cos(self.pitch)
        return np.array([cp * math.cos(self.yaw), math.sin(self.pitch), cp * math.sin(self.yaw)])

    def camera(self) -> Any:
        from vbct.scene.model import Camera

        return Camera(tuple(self.eye), tuple(self.eye + self.forward), (0.0, 1.0, 0.0), self.fov, self.near, self.far)

    def set_pose(self, eye: Any, target: Any) -> None:
        """Take a pose (camera path playback) so that flying continues from where it ends."""
        self.eye = np.asarray(eye, dtype=np.float64)
        d = np.asarray(target, dtype=np.float64) - self.eye
        d /= max(float(np.linalg.norm(d)), 1e-30)
        self.yaw, self.pitch = math.atan2(d[2], d[0]), math.asin(max(-1.0, min(1.0, d[1])))

    def move(self, held: dict[str, float], boost: float = 1.0) -> float:
        """Move by the seconds each of W/S/A/D/Q/E was held this frame, capped at MAX_STEP_S of motion per
        axis; returns the distance moved."""
        step = {k: min(held.get(k, 0.0), MAX_STEP_S) for k in MOVE_KEYS}
        f = self.forward
        r = np.cross(f, [0.0, 1.0, 0.0])
        r /= max(np.linalg.norm(r), 1e-9)
        delta = (f * (step["W"] - step["S"]) + r * (step["D"] - step["A"])
                 + np.array([0.0, 1.0, 0.0]) * (step["E"] - step["Q"])) * self.speed * boost
        self.eye = self.eye + delta
        return float(np.linalg.norm(delta))

    def look(self, dx: float, dy: float) -> None:
        self.yaw += dx * LOOK_RADIANS_PER_PIXEL
        self.pitch = max(-1.5, min(1.5, self.pitch - dy * LOOK_RADIANS_PER_PIXEL))
