"""``vbct view``: the interactive flythrough in a glfw window (same Renderer, passes and structures).

Keys: W/A/S/D move, Q/E down/up, Shift faster, drag with the left mouse button to look around;
1..6 show composite / direct / diffuse / specular / AO / albedo; Space pauses the animation; P plays the
scene's camera path; R starts/stops recording a camera path (saved with --record, default
recorded_path.json, atomically); K saves a screenshot PNG; +/- change exposure; Esc quits. The window title
shows the build frame's ms, then the median and p95 frame ms of the last 60 frames and the slowest pass
(vbct.harness.FrameLog).
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vbct.errors import CapabilityError, VbctError

log = logging.getLogger(__name__)
VIEW_KEYS = ("composite", "direct", "diffuse", "specular", "ao", "albedo")
STATS_WINDOW = 60  # frames in the title's rolling median / p95


class FlyCamera:
    """Yaw/pitch camera; moves in the scene's units at a speed relative to the scene's size."""

    def __init__(self, eye: Any, target: Any, fov: float, near: float, far: float, speed: float) -> None:
        self.eye = np.asarray(eye, dtype=np.float64)
        d = np.asarray(target, dtype=np.float64) - self.eye
        d /= np.linalg.norm(d)
        self.yaw = math.atan2(d[2], d[0])
        self.pitch = math.asin(max(-1.0, min(1.0, d[1])))
        self.fov, self.near, self.far, self.speed = fov, near, far, speed

    @property
    def forward(self) -> np.ndarray:
        cp = math.cos(self.pitch)
        return np.array([cp * math.cos(self.yaw), math.sin(self.pitch), cp * math.sin(self.yaw)])

    def camera(self) -> Any:
        from vbct.scene.model import Camera

        return Camera(tuple(self.eye), tuple(self.eye + self.forward), (0.0, 1.0, 0.0), self.fov, self.near, self.far)

    def move(self, forward: float, right: float, up: float, dt: float) -> None:
        f = self.forward
        r = np.cross(f, [0.0, 1.0, 0.0])
        r /= max(np.linalg.norm(r), 1e-9)
        self.eye = self.eye + (f * forward + r * right + np.array([0.0, 1.0, 0.0]) * up) * self.speed * dt

    def look(self, dx: float, dy: float) -> None:
        self.yaw += dx * 0.004
        self.pitch = max(-1.5, min(1.5, self.pitch - dy * 0.004))


def _create_window(width: int, height: int, title: str) -> Any:
    import glfw

    if not glfw.init():
        raise CapabilityError("glfw could not initialise a display (is DISPLAY set? headless: use xvfb-run)")
    for minor in (6, 5):
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 4)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, minor)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        window = glfw.create_window(width, height, title, None, None)
        if window:
            return window
    glfw.terminate()
    raise CapabilityError("glfw could not create an OpenGL 4.5 core window")


@dataclass
class _State:
    """What the keys change between frames."""

    exposure: float
    paused: bool
    anim_time: float
    play_t: float | None = None
    recording: list[Any] | None = None
    record_t0: float = 0.0
    shot_requested: bool = False
    frame: int = 0


class _Viewer:
    """One window's loop: input, camera, render, present, statistics (vbct.harness.FrameLog: frame 0 is the
    build frame and is shown apart; the title shows the median and p95 of the last STATS_WINDOW frames)."""

    def __init__(self, args: argparse.Namespace, window: Any, ctx: Any, renderer: Any, fly: FlyCamera) -> None:
        from vbct.harness import FrameLog
        from vbct.passes.base import Fullscreen

        self.args, self.window, self.ctx, self.renderer, self.fly = args, window, ctx, renderer, fly
        self.scene, self.settings = renderer.scene, renderer.settings
        self.present = Fullscreen(renderer.gpu, "present.frag")
        self.state = _State(self.settings.exposure, paused=args.frames is not None, anim_time=args.time)
        self.stats = FrameLog(window=STATS_WINDOW)
        self.build_ms: float | None = None

    def run(self) -> None:
        import glfw

        last = time.perf_counter()
        self.cursor = glfw.get_cursor_pos(self.window)
        try:
            while not glfw.window_should_close(self.window):
                now = time.perf_counter()
                dt, last = now - last, now
                if not self._input(dt, now):
                    break
                if self._frame(dt, now):
                    break
        finally:
            self.present.vao.release()

    def _input(self, dt: float, now: float) -> bool:
        """Poll keys and mouse; False when the user quits."""
        import glfw

        win, st = self.window, self.state
        glfw.poll_events()
        key = lambda k: glfw.get_key(win, k) == glfw.PRESS  # noqa: E731
        boost = 4.0 if key(glfw.KEY_LEFT_SHIFT) else 1.0
        self.fly.move((key(glfw.KEY_W) - key(glfw.KEY_S)) * boost, (key(glfw.KEY_D) - key(glfw.KEY_A)) * boost,
                      (key(glfw.KEY_E) - key(glfw.KEY_Q)) * boost, dt)
        pos = glfw.get_cursor_pos(win)
        if glfw.get_mouse_button(win, glfw.MOUSE_BUTTON_LEFT) == glfw.PRESS:
            self.fly.look(pos[0] - self.cursor[0], pos[1] - self.cursor[1])
        self.cursor = pos
        for i, name in enumerate(VIEW_KEYS):
            if key(glfw.KEY_1 + i) and name != self.renderer.settings.view and (
                    self.renderer.settings.structure != "none" or name in ("composite", "direct", "albedo")):
                self.renderer.configure(view=name)
        if key(glfw.KEY_EQUAL):
            st.exposure *= 1.0 + dt
        if key(glfw.KEY_MINUS):
            st.exposure /= 1.0 + dt
        for ev in _pressed(win, (glfw.KEY_SPACE, glfw.KEY_P, glfw.KEY_R, glfw.KEY_K)):
            self._toggle(ev, now)
        return not key(glfw.KEY_ESCAPE)

    def _toggle(self, ev: int, now: float) -> None:
        import glfw

        from vbct.scene.camera_path import save_camera_path
        from vbct.scene.model import CameraPath

        st = self.state
        if ev == glfw.KEY_SPACE:
            st.paused = not st.paused
        elif ev == glfw.KEY_P and self.scene.camera_path is not None:
            st.play_t = 0.0 if st.play_t is None else None
        elif ev == glfw.KEY_R and st.recording is None:
            st.recording, st.record_t0 = [], now
        elif ev == glfw.KEY_R:
            if st.recording:
                save_camera_path(Path(self.args.record), CameraPath(st.recording))  # atomic (vbct.outputs)
                log.info("recorded %d keys to %s", len(st.recording), self.args.record)
            st.recording = None
        elif ev == glfw.KEY_K:
            st.shot_requested = True

    def _camera(self, dt: float, now: float) -> Any:
        from vbct.scene.model import CameraKey

        st, path = self.state, self.scene.camera_path
        if not st.paused:
            st.anim_time += dt
        camera = self.fly.camera()
        if st.play_t is not None and path is not None:
            st.play_t += dt
            camera = path.at(st.play_t, self.scene.camera)
            if st.play_t > path.duration:
                st.play_t = None
        rec = st.recording
        if rec is not None and (not rec or now - st.record_t0 - rec[-1].time > 0.25):
            rec.append(CameraKey(now - st.record_t0, camera.eye, camera.target, camera.fov_y_deg))
        return camera

    def _frame(self, dt: float, now: float) -> bool:
        """Render and present one frame; True when a scripted run (--frames) is done."""
        import glfw

        st, args = self.state, self.args
        result = self.renderer.render(time=st.anim_time, camera=self._camera(dt, now), readback=False)
        if st.frame == 0:
            self.build_ms = result.frame_ms  # the build frame: shown apart, never in the statistics
        else:
            self.stats.add(result)
        w, h = glfw.get_framebuffer_size(self.window)
        self.ctx.screen.use()
        self.ctx.viewport = (0, 0, w, h)
        self.renderer.resource("hdr").use(0)
        self.present.program["u_hdr"].value = 0
        self.present.program["u_exposure"].value = st.exposure
        self.present.draw()
        done = args.frames is not None and st.frame + 1 >= args.frames
        if st.shot_requested or (done and args.screenshot):
            # What the window shows (the present shader's tone map), read before the swap.
            out = Path(args.screenshot or f"vbct_{self.scene.name}_{st.frame}.png")
            _save_screen(self.ctx, w, h, out)
            log.info("screenshot %s", out)
            st.shot_requested = False
        glfw.swap_buffers(self.window)
        st.frame += 1
        glfw.set_window_title(self.window, self._title(result))
        return done

    def _title(self, result: Any) -> str:
        head = f"vbct - {self.scene.name} - {self.settings.structure}"
        rec = " - REC" if self.state.recording is not None else ""
        if not len(self.stats):
            return f"{head} - build frame {result.frame_ms:.0f} ms{rec}"
        f = self.stats.frame_ms()
        name, ms = self.stats.slowest()
        return (f"{head} - {f['median']:.0f} ms median, {f['p95']:.0f} p95 of {len(self.stats)} "
                f"(slowest: {name} {ms:.0f} ms; build {self.build_ms:.0f} ms){rec}")


def run_viewer(args: argparse.Namespace) -> int:
    import glfw
    import moderngl

    from vbct.gl import Gpu, enable_mesa_gl46
    from vbct.harness import Session
    from vbct.render_options import render_settings  # the same options as `vbct render`
    from vbct.renderer import Renderer
    from vbct.scenes import load_scene

    settings = render_settings(args)
    scene = load_scene(args.scene, args.assets, strict=args.strict)
    enable_mesa_gl46()
    window = _create_window(settings.width, settings.height, f"vbct - {scene.name}")
    try:
        glfw.make_context_current(window)
        glfw.swap_interval(0)
        gpu = Gpu.create(moderngl.create_context(require=450))
        settings = render_settings(args, gpu.caps)  # the default preset depends on the renderer
        Session(gpu).compile(scene, settings)  # the harness's warm-up rule, step 1: shaders compiled first
        lo, hi = scene.bounds()
        cam = scene.camera
        fly = FlyCamera(cam.eye, cam.target, cam.fov_y_deg, cam.near, cam.far,
                        speed=0.15 * float(np.linalg.norm(hi - lo)))
        with Renderer(scene, settings, gpu=gpu) as renderer:
            _Viewer(args, window, gpu.ctx, renderer, fly).run()
    finally:
        glfw.destroy_window(window)
        glfw.terminate()
    return 0


def _save_screen(ctx: Any, w: int, h: int, out: Path) -> None:
    from vbct.outputs import save_rgb8_png

    data = np.frombuffer(ctx.screen.read(viewport=(0, 0, w, h), components=3), dtype=np.uint8).reshape(h, w, 3)
    save_rgb8_png(out, np.flipud(data))


_previous: dict[int, bool] = {}


def _pressed(window: Any, keys: tuple[int, ...]) -> list[int]:
    """Keys that went down since the last poll (edge-triggered toggles)."""
    import glfw

    out = []
    for k in keys:
        down = glfw.get_key(window, k) == glfw.PRESS
        if down and not _previous.get(k, False):
            out.append(k)
        _previous[k] = down
    return out


def add_view_parser(sub: Any, add_render_options: Any) -> None:
    v = sub.add_parser("view", help="interactive flythrough in a window (WASD, mouse; see vbct.viewer)")
    add_render_options(v)
    v.add_argument("--record", default="recorded_path.json", metavar="JSON", help="where R saves a camera path")
    v.add_argument("--screenshot", metavar="PNG", help="with --frames: save the last frame and exit")
    v.set_defaults(func=_run, frames=None)


def _run(args: argparse.Namespace) -> int:
    if args.frames is not None and args.frames < 1:
        raise VbctError("--frames must be >= 1")
    return run_viewer(args)
