"""The viewer driven by real X events (xdotool's XTest input under Xvfb, as a user's keyboard would be): structure
switch, term toggle, movement, screenshots, recording and playback, taps shorter than a frame.

One session (module fixture) runs the viewer once with a script of key events; the tests read what it wrote:
its per-frame pose log (--pose-log: camera, settings and the key events each frame drained), screenshots and
the recorded camera path. Small on purpose: cornell at 640x400 (room beside the HUD), direct light only until
F3 builds a 16^3 grid.
"""

from __future__ import annotations

import itertools
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

XVFB, XDOTOOL = shutil.which("xvfb-run"), shutil.which("xdotool")
pytestmark = [pytest.mark.skipif(XVFB is None, reason="xvfb-run not installed (apt-get install xvfb)"),
              pytest.mark.skipif(XDOTOOL is None, reason="xdotool not installed (apt-get install xdotool)")]
SIZE = (640, 400)
# The reference preset: temporal accumulation off, so a frame is what `vbct render` writes for its camera.
COMMON = ["--scene", "cornell", "--size", f"{SIZE[0]}x{SIZE[1]}", "--voxels", "16", "--preset", "reference"]


@pytest.fixture(scope="module")
def display() -> Iterator[dict[str, str]]:
    """A private Xvfb (xvfb-run -a picks a free display), kept for the module; its env for X clients. Tried up to
    three times: two xvfb-run -a started at once elsewhere on the machine can pick the same display number."""
    for _ in range(3):
        proc = subprocess.Popen([XVFB, "-a", "-s", "-screen 0 1280x720x24", "sh", "-c",
                                 'echo "$DISPLAY $XAUTHORITY"; exec sleep 600'], stdout=subprocess.PIPE, text=True,
                                start_new_session=True)
        line = proc.stdout.readline().split()
        env = {**os.environ, "DISPLAY": line[0] if line else "", "XAUTHORITY": line[1] if len(line) > 1 else ""}
        if line and subprocess.run([XDOTOOL, "getdisplaygeometry"], env=env, capture_output=True,
                                   timeout=30).returncode == 0:
            break
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)
    else:
        raise AssertionError("no Xvfb display could be opened in three tries")
    yield env
    os.killpg(proc.pid, signal.SIGTERM)
    proc.wait(timeout=30)


def _xdo(env: dict[str, str], *args: str) -> str:
    return subprocess.run([XDOTOOL, *args], env=env, check=True, capture_output=True, text=True, timeout=60).stdout


def _viewer(env: dict[str, str], tmp: Path, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "vbct.cli", "view", *COMMON, "--pose-log", str(tmp / "poses.jsonl"),
           "--shots", str(tmp), "--record", str(tmp / "recorded.json"), *extra]
    return subprocess.Popen(cmd, env={**env, "VBCT_LOG": "INFO"}, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


def _poses(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def _wait_for_timed_frames(proc: subprocess.Popen, env: dict[str, str]) -> str:
    """The viewer's window id, once it has shown its build frame and a timed one (its title then shows a
    median)."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        found = subprocess.run([XDOTOOL, "search", "--name", "^vbct.*median"], env=env, capture_output=True,
                               text=True).stdout.split()
        if found:
            return found[0]
        time.sleep(0.2)
    out = proc.communicate(timeout=30)[0] if proc.poll() is not None else ""
    raise AssertionError(f"the viewer showed no timed frame (rc {proc.poll()}): {out[-3000:]}")


@pytest.fixture(scope="module")
def session(display: dict[str, str], tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """F1 tap (HUD off), F1 tap (on), R, W held 0.4 s, R (saved), a 40-pixel drag to the left, one wheel notch
    up, Tab (next structure: dense), F3 (dense), X (diffuse off), K, Esc."""
    tmp = tmp_path_factory.mktemp("viewer_session")
    proc = _viewer(display, tmp, "--structure", "none", "--frames", "100000", "--paused")
    wid = _wait_for_timed_frames(proc, display)
    _xdo(display, "mousemove", "--window", wid, str(SIZE[0] - 4), str(SIZE[1] - 4))  # focus: pointer root
    script = [("key", "--delay", "0", "F1"), 0.5, ("key", "--delay", "0", "F1"), 0.5, ("key", "r"), 0.3,
              ("keydown", "w"), 0.4, ("keyup", "w"), 0.3, ("key", "r"), 0.3,
              ("mousedown", "1"), ("mousemove_relative", "--", "-40", "0"), ("mouseup", "1"), 0.3, ("click", "4"),
              0.3, ("key", "Tab"), 0.5, ("key", "F3"), ("key", "x"),
              ("key", "k"), ("key", "--delay", "0", "Escape")]
    for step in script:
        if isinstance(step, float):
            time.sleep(step)
        else:
            _xdo(display, *step)
    out, _ = proc.communicate(timeout=180)
    assert proc.returncode == 0, out[-3000:]
    return {"tmp": tmp, "poses": _poses(tmp / "poses.jsonl"), "log": out}


def test_taps_shorter_than_a_frame_are_not_lost(session: dict[str, Any]) -> None:
    """xdotool --delay 0 presses and releases within microseconds: both arrive in one frame's queue (so the key
    was never down when a frame looked), and still each tap acts: F1 off, F1 on, Esc quits."""
    poses = session["poses"]
    taps = [p for p in poses if "+F1" in p["events"] and "-F1" in p["events"]]
    assert len(taps) == 2, [p["events"] for p in poses if p["events"]]
    assert taps[0]["hud"] is False and taps[1]["hud"] is True
    last = poses[-1]
    assert "+ESCAPE" in last["events"] and "-ESCAPE" in last["events"]
    assert last["frame"] < 100000 - 1  # Esc ended it, not --frames


def test_x_events_move_switch_and_toggle(session: dict[str, Any]) -> None:
    from vbct.scenes import load_scene
    from vbct.viewer_input import BASE_SPEED, MAX_STEP_S

    poses = session["poses"]
    eyes = np.array([p["eye"] for p in poses])
    start, end = eyes[0], eyes[-1]
    forward = np.subtract(poses[0]["target"], poses[0]["eye"])
    moved = end - start
    assert np.linalg.norm(moved) > 0, "W moved nothing"
    assert np.dot(moved, forward) / (np.linalg.norm(moved) * np.linalg.norm(forward)) > 0.9999  # along the view
    lo, hi = load_scene("cornell").bounds()
    cap = BASE_SPEED * float(np.linalg.norm(hi - lo)) * MAX_STEP_S  # the per-frame cap, in scene units
    steps = np.linalg.norm(np.diff(eyes, axis=0), axis=1)
    assert steps.max() <= cap * (1 + 1e-9)
    assert poses[0]["structure"] == "none" and poses[-1]["structure"] == "dense"
    assert [p["structure"] for p in poses if "+TAB" in p["events"]] == ["dense"]  # the HUD did not take Tab
    # The drag turned the view left by 40 px x LOOK_RADIANS_PER_PIXEL (cursor deltas telescope), pitch kept.
    from vbct.viewer_input import LOOK_RADIANS_PER_PIXEL, WHEEL_FACTOR

    def yaw_pitch(p: dict[str, Any]) -> tuple[float, float]:
        d = np.subtract(p["target"], p["eye"])
        return float(np.arctan2(d[2], d[0])), float(np.arcsin(d[1] / np.linalg.norm(d)))

    (y0, p0), (y1, p1) = yaw_pitch(poses[0]), yaw_pitch(poses[-1])
    assert abs((y1 - y0) - (-40 * LOOK_RADIANS_PER_PIXEL)) < 1e-9 and abs(p1 - p0) < 1e-9
    assert poses[-1]["speed"] == pytest.approx(poses[0]["speed"] * WHEEL_FACTOR, rel=1e-12)  # one notch
    assert "diffuse" in poses[0]["terms"] and "diffuse" not in poses[-1]["terms"]


def _shots(session: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    plain = [p for p in session["tmp"].glob("vbct_cornell_*.png") if not p.stem.endswith("_hud")]
    assert len(plain) == 1, sorted(session["tmp"].iterdir())
    hud = plain[0].with_name(plain[0].stem + "_hud.png")
    return np.asarray(Image.open(plain[0])).astype(int), np.asarray(Image.open(hud)).astype(int)


def test_hudless_screenshot_equals_the_headless_render(session: dict[str, Any]) -> None:
    from vbct.metrics import to_srgb8
    from vbct.renderer import Renderer
    from vbct.scene.model import Camera
    from vbct.scenes import load_scene
    from vbct.settings import RenderSettings

    plain, _ = _shots(session)
    last = session["poses"][-1]  # K and Esc were drained by the last frame: its camera and settings
    camera = Camera(tuple(last["eye"]), tuple(last["target"]), tuple(last["up"]), last["fov"], last["near"],
                    last["far"])
    settings = RenderSettings.create("dense", width=SIZE[0], height=SIZE[1], voxels=16, terms=tuple(last["terms"]))
    with Renderer(load_scene("cornell"), settings) as r:
        headless = to_srgb8(r.render(time=last["anim_time"], camera=camera).hdr).astype(int)
    assert plain.shape == headless.shape == (SIZE[1], SIZE[0], 3)
    assert plain.mean() > 10, "the screenshot is black"
    # Same passes; the tone map in GLSL (present.frag) and NumPy (metrics.to_srgb8) differ only in float
    # rounding before the 8-bit quantisation: at most 1 LSB.
    assert np.abs(plain - headless).max() <= 1


def test_hud_screenshot_differs_only_where_the_hud_is(session: dict[str, Any]) -> None:
    plain, hud = _shots(session)
    x, y, w, h = session["poses"][-1]["hud_rect"]
    inside = np.zeros(plain.shape[:2], bool)
    inside[y:y + h, x:x + w] = True
    differs = np.abs(plain - hud).max(axis=2) > 0
    assert (differs & ~inside).sum() == 0  # nothing drawn outside the HUD window
    assert differs[inside].mean() > 0.5  # the HUD is opaque enough to change most pixels it covers


def test_recording_played_back_reproduces_its_poses(session: dict[str, Any], display: dict[str, str]) -> None:
    from vbct.scene.camera_path import load_camera_path

    tmp = session["tmp"]
    recorded = load_camera_path(tmp / "recorded.json")
    poses = session["poses"]
    # The file holds one key per frame rendered while recording (from the frame that drained the first R to
    # the one before the frame that drained the second): exactly the cameras those frames showed.
    start, stop = (p["frame"] for p in poses if "+R" in p["events"])
    shown = poses[start:stop]
    assert len(recorded.keys) >= 3 and len(shown) == len(recorded.keys)
    for key, pose in zip(recorded.keys, shown, strict=True):
        assert np.array_equal(key.eye, pose["eye"]) and np.array_equal(key.target, pose["target"])
    play_dir = tmp / "play"
    play_dir.mkdir()
    cap = 0.03  # below this scene's frame time, so the clock cap binds on most frames
    proc = _viewer(display, play_dir, "--structure", "none", "--path", str(tmp / "recorded.json"), "--play",
                   "--frames", "100000", "--no-hud", "--clock-cap", str(cap))
    out, _ = proc.communicate(timeout=180)
    assert proc.returncode == 0, out[-3000:]
    played = _poses(play_dir / "poses.jsonl")
    keys = recorded.keys
    times = np.array([k.time for k in keys])
    for pose in played:
        # The path's pose at the played time, interpolated here independently of vbct (linear in eye, target).
        t = keys[0].time + pose["play_t"] if pose["play_t"] is not None else times[-1]
        i = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(keys) - 2))
        a = (t - times[i]) / (times[i + 1] - times[i]) if times[i + 1] > times[i] else 0.0
        want = (1 - a) * np.asarray(keys[i].eye) + a * np.asarray(keys[i + 1].eye)
        assert np.allclose(pose["eye"], want, rtol=0, atol=1e-9 * np.abs(want).max())
    # Playback advances by the frame's wall time (the logged glfw times' difference), capped at --clock-cap.
    steps = [(b["t"] - a["t"], b["play_t"] - a["play_t"]) for a, b in itertools.pairwise(played)
             if b["play_t"] is not None and b["play_t"] < times[-1] - keys[0].time]
    assert len(steps) >= 5 and any(wall > cap for wall, _ in steps)
    for wall, step in steps:
        assert step == pytest.approx(min(wall, cap), rel=1e-9, abs=1e-12)
    assert np.array_equal(played[0]["eye"], keys[0].eye)  # starts at the first recorded pose
    assert np.allclose(played[-1]["eye"], keys[-1].eye, rtol=0, atol=1e-9 * np.abs(keys[-1].eye).max())


def test_interactive_preset_renders_at_least_640x360_scaled_to_the_window(display: dict[str, str],
                                                                          tmp_path: Path) -> None:
    """`vbct view` at its default 960x540 window with the interactive preset renders 640x360 (the preset's
    view size, the window's aspect kept) and shows it upscaled to the whole window; the HUD names both."""
    shot = tmp_path / "shot.png"
    cmd = [sys.executable, "-m", "vbct.cli", "view", "--scene", "cornell", "--structure", "none", "--preset",
           "interactive", "--frames", "3", "--pose-log", str(tmp_path / "poses.jsonl"), "--screenshot", str(shot)]
    proc = subprocess.run(cmd, env=display, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    last = _poses(tmp_path / "poses.jsonl")[-1]
    assert (last["preset"], last["size"]) == ("interactive", [640, 360])
    assert last["hud_preset"].startswith("preset interactive   render 640x360 -> window 960x540")
    plain = np.asarray(Image.open(shot))
    assert plain.shape == (540, 960, 3)
    # The 640x360 image upscaled 1.5x to fill the window (same aspect, no bars): what it shows spans 1.5x the
    # pixels of the headless 640x360 render of the same camera, to within the bilinear filter's reach (2 px).
    from vbct.metrics import to_srgb8
    from vbct.renderer import Renderer
    from vbct.scene.model import Camera
    from vbct.scenes import load_scene
    from vbct.settings import RenderSettings

    camera = Camera(tuple(last["eye"]), tuple(last["target"]), tuple(last["up"]), last["fov"], last["near"],
                    last["far"])
    with Renderer(load_scene("cornell"), RenderSettings.create("none", width=640, height=360)) as r:
        headless = to_srgb8(r.render(time=last["anim_time"], camera=camera).hdr)

    def extent(img: np.ndarray) -> np.ndarray:
        ys, xs = np.nonzero(img.max(axis=2) > 0)
        return np.array([xs.min(), xs.max() + 1, ys.min(), ys.max() + 1], float)

    assert np.abs(extent(plain) - 1.5 * extent(headless)).max() <= 2.0, (extent(plain), extent(headless))
