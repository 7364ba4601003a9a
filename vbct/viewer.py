"""``vbct view``: the interactive flythrough in a glfw window (same Renderer, passes and structures).

Keys: W/A/S/D move, Q/E down/up, Shift faster, drag with the left mouse button to look around;
1..6 show composite / direct / diffuse / specular / AO / albedo; Space pauses the animation; P plays the
scene's camera path; R starts/stops recording a camera path (saved with --record, default
recorded_path.json); K saves a screenshot PNG; +/- change exposure; Esc quits. The window title shows the
frame time and the slowest pass.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from vbct.errors import CapabilityError, VbctError

VIEW_KEYS = ("composite", "direct", "diffuse", "specular", "ao", "albedo")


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


def run_viewer(args: argparse.Namespace) -> int:
    import glfw
    import moderngl

    from vbct.gl import Gpu, enable_mesa_gl46
    from vbct.passes.base import Fullscreen
    from vbct.render_options import render_settings  # the same options as `vbct render`
    from vbct.renderer import Renderer
    from vbct.scene.camera_path import save_camera_path
    from vbct.scene.model import CameraKey, CameraPath
    from vbct.scenes import load_scene

    settings = render_settings(args)
    scene = load_scene(args.scene, args.assets, strict=args.strict)
    enable_mesa_gl46()
    window = _create_window(settings.width, settings.height, f"vbct - {scene.name}")
    try:
        glfw.make_context_current(window)
        glfw.swap_interval(0)
        ctx = moderngl.create_context(require=450)
        gpu = Gpu.create(ctx)
        lo, hi = scene.bounds()
        cam = scene.camera
        fly = FlyCamera(cam.eye, cam.target, cam.fov_y_deg, cam.near, cam.far,
                        speed=0.15 * float(np.linalg.norm(hi - lo)))
        with Renderer(scene, settings, gpu=gpu) as renderer:
            present = Fullscreen(gpu, "present.frag")
            exposure = settings.exposure
            paused = args.frames is not None  # scripted runs are deterministic
            anim_time, play_t = args.time, None
            recording: list[CameraKey] | None = None
            record_t0 = 0.0
            last = time.perf_counter()
            cursor = glfw.get_cursor_pos(window)
            frame = 0
            shot_requested = False
            while not glfw.window_should_close(window):
                now = time.perf_counter()
                dt, last = now - last, now
                glfw.poll_events()
                key = lambda k: glfw.get_key(window, k) == glfw.PRESS  # noqa: E731
                boost = 4.0 if key(glfw.KEY_LEFT_SHIFT) else 1.0
                fly.move((key(glfw.KEY_W) - key(glfw.KEY_S)) * boost, (key(glfw.KEY_D) - key(glfw.KEY_A)) * boost,
                         (key(glfw.KEY_E) - key(glfw.KEY_Q)) * boost, dt)
                pos = glfw.get_cursor_pos(window)
                if glfw.get_mouse_button(window, glfw.MOUSE_BUTTON_LEFT) == glfw.PRESS:
                    fly.look(pos[0] - cursor[0], pos[1] - cursor[1])
                cursor = pos
                for i, name in enumerate(VIEW_KEYS):
                    if key(glfw.KEY_1 + i) and name != renderer.settings.view and (
                            renderer.settings.structure != "none" or name in ("composite", "direct", "albedo")):
                        renderer.configure(view=name)
                if key(glfw.KEY_EQUAL):
                    exposure *= 1.0 + dt
                if key(glfw.KEY_MINUS):
                    exposure /= 1.0 + dt
                if key(glfw.KEY_ESCAPE):
                    break
                for ev in _pressed(window, (glfw.KEY_SPACE, glfw.KEY_P, glfw.KEY_R, glfw.KEY_K)):
                    if ev == glfw.KEY_SPACE:
                        paused = not paused
                    elif ev == glfw.KEY_P and scene.camera_path is not None:
                        play_t = 0.0 if play_t is None else None
                    elif ev == glfw.KEY_R:
                        if recording is None:
                            recording, record_t0 = [], now
                        else:
                            if len(recording) >= 1:
                                save_camera_path(Path(args.record), CameraPath(recording))
                                print(f"recorded {len(recording)} keys to {args.record}")
                            recording = None
                    elif ev == glfw.KEY_K:
                        shot_requested = True
                if not paused:
                    anim_time += dt
                camera = fly.camera()
                if play_t is not None and scene.camera_path is not None:
                    play_t += dt
                    camera = scene.camera_path.at(play_t, scene.camera)
                    if play_t > scene.camera_path.duration:
                        play_t = None
                if recording is not None and (not recording or now - record_t0 - recording[-1].time > 0.25):
                    recording.append(CameraKey(now - record_t0, camera.eye, camera.target, camera.fov_y_deg))
                w, h = glfw.get_framebuffer_size(window)
                result = renderer.render(time=anim_time, camera=camera, readback=False)
                ctx.screen.use()
                ctx.viewport = (0, 0, w, h)
                renderer.resource("hdr").use(0)
                present.program["u_hdr"].value = 0
                present.program["u_exposure"].value = exposure
                present.draw()
                done = args.frames is not None and frame + 1 >= args.frames
                if shot_requested or (done and args.screenshot):
                    # What the window shows (the present shader's tone map), read before the swap.
                    out = Path(args.screenshot or f"vbct_{scene.name}_{frame}.png")
                    _save_screen(ctx, w, h, out)
                    print(f"screenshot {out}")
                    shot_requested = False
                glfw.swap_buffers(window)
                frame += 1
                slowest = max(result.passes.items(), key=lambda kv: kv[1]) if result.passes else ("-", 0.0)
                glfw.set_window_title(window, f"vbct - {scene.name} - {settings.structure} - "
                                      f"{result.frame_ms:.0f} ms (slowest: {slowest[0]} {slowest[1]:.0f} ms)"
                                      f"{' - REC' if recording is not None else ''}")
                if done:
                    break
            present.vao.release()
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
