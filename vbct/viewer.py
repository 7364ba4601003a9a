"""``vbct view``: the interactive flythrough in a glfw window (same Renderer, passes and structures), with a
Dear ImGui HUD (vbct/viewer_hud.py, F1) on the same moderngl context.

Each frame: drain the input queue (vbct/viewer_input.py: glfw callbacks, so no tap is lost), apply the queued
setting changes through Renderer.configure (vbct/viewer_controls.py, which lists the keys), advance the scene
clock (by at most --clock-cap seconds a frame) and move the camera, render, present (letterboxed when the render
size is fixed), screenshot, HUD, swap. Structures switched away from are kept for switching back
(vbct/viewer_structures.py, LRU within the memory budget).
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from vbct.argtypes import finite_float
from vbct.errors import CapabilityError, MemoryBudgetError, VbctError
from vbct.viewer_controls import Controls, ViewState
from vbct.viewer_input import FlyCamera, HeldKeys, InputQueue

log = logging.getLogger(__name__)
STATS_WINDOW = 60  # frames in the title's rolling median / p95
TAP_S = 1.0 / 30.0  # a key pressed and released within one frame moves the camera this many seconds' worth
BOOST = 4.0  # Shift
DEFAULT_CLOCK_CAP_S = 0.2  # scene seconds a frame at most (--clock-cap)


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


def key_names() -> dict[int, str]:
    """glfw key code -> its name without KEY_ (``ESCAPE``, ``F1``, ``W``, ``1``)."""
    import glfw

    return {getattr(glfw, n): n[4:] for n in dir(glfw) if n.startswith("KEY_") and n != "KEY_UNKNOWN"}


def letterbox(image: tuple[int, int], window: tuple[int, int]) -> tuple[int, int, int, int]:
    """The largest viewport of the image's aspect centred in the window (fixed render size, scaled)."""
    scale = min(window[0] / image[0], window[1] / image[1])
    w, h = max(1, round(image[0] * scale)), max(1, round(image[1] * scale))
    return ((window[0] - w) // 2, (window[1] - h) // 2, w, h)


class _Viewer:
    """One window's loop; see the module docstring for the order of a frame."""

    def __init__(self, args: argparse.Namespace, window: Any, renderer: Any, fly: FlyCamera, path: Any,
                 structure_flags: dict[str, Any]) -> None:
        import glfw

        from vbct.harness import FrameLog
        from vbct.passes.base import Fullscreen
        from vbct.viewer_hud import FrameHistory
        from vbct.viewer_imgui import ImGuiLayer

        self.args, self.window, self.renderer, self.fly = args, window, renderer, fly
        self.gpu, self.scene = renderer.gpu, renderer.scene
        with self.gpu.memory.scope("viewer"):
            self.present = Fullscreen(renderer.gpu, "present.frag")
        paused = args.frames is not None if args.paused is None else args.paused  # scripted runs: still by default
        self.state = ViewState(hud=args.hud, paused=paused, anim_time=args.time)
        self.controls = Controls(renderer, self.state, Path(args.record), path, structure_flags)
        self.queue, self.held, self.keys = InputQueue(window), HeldKeys(), key_names()
        self.imgui = ImGuiLayer(self.gpu)
        self.history, self.stats = FrameHistory(), FrameLog(window=STATS_WINDOW)
        self.frame, self.looking, self.cursor = 0, False, glfw.get_cursor_pos(window)
        self.poses: list[dict[str, Any]] = []
        self.hud_rect: tuple[int, int, int, int] | None = None
        self.hud_ms = 0.0  # building and drawing the HUD this frame
        self.hud_preset = ""  # the HUD's preset / render size line as last drawn
        self.events_this_frame: list[str] = []
        if args.play:
            self.controls.play()

    def run(self) -> None:
        import glfw

        last = glfw.get_time()
        self.held.begin(last)
        try:
            while not glfw.window_should_close(self.window) and not self.state.quit:
                glfw.poll_events()
                now = glfw.get_time()
                dt, last = now - last, now
                self._input(now)
                if self._frame(dt, now) or self.state.quit:  # Esc: this frame (and a K before it) still runs
                    break
        finally:
            if self.args.pose_log:
                from vbct.outputs import save_text

                save_text(Path(self.args.pose_log), "".join(_json_line(p) for p in self.poses))
            self.imgui.release()
            with self.gpu.memory.scope("viewer"):
                self.gpu.memory.release_namespace()

    # --- input ---------------------------------------------------------------------------------------
    def _input(self, now: float) -> None:
        """Everything queued since the last frame, in order; then the camera moves by what was held."""
        import glfw

        self.events_this_frame = []
        pressed: set[str] = set()
        for ev in self.queue.drain():
            if ev.kind == "key":
                self._key(int(ev.a), int(ev.b), int(ev.c), ev.t, pressed)
            elif ev.kind == "char":
                self.imgui.char(int(ev.a))
            elif ev.kind == "button":
                self.imgui.mouse_button(int(ev.a), ev.b == glfw.PRESS)
                if int(ev.a) == glfw.MOUSE_BUTTON_LEFT:
                    self.looking = ev.b == glfw.PRESS and not self._over_hud()
            elif ev.kind == "cursor":
                self.imgui.mouse_pos(ev.a, ev.b)
                if self.looking:
                    self.fly.look(ev.a - self.cursor[0], ev.b - self.cursor[1])
                self.cursor = (ev.a, ev.b)
            elif ev.kind == "scroll":
                self.imgui.scroll(ev.a, ev.b)
                if not self._over_hud():
                    self.fly.wheel += ev.b
            elif ev.kind == "resize" and self.args.resize == "follow" and ev.a >= 8 and ev.b >= 8:
                self.controls.change(width=int(ev.a), height=int(ev.b))
        held = self.held.end(now)
        self.held.begin(now)
        names = {self.keys.get(k, ""): max(s, TAP_S if self.keys.get(k, "") in pressed else 0.0)
                 for k, s in held.items()}
        shift = any(self.held.is_down(getattr(glfw, k)) for k in ("KEY_LEFT_SHIFT", "KEY_RIGHT_SHIFT"))
        if self.state.play_t is None:
            self.fly.move(names, BOOST if shift else 1.0)

    def _over_hud(self) -> bool:
        """Is the cursor on the HUD window as last drawn (a drag or wheel there is the HUD's)? Decided from the
        window's rectangle: ImGui's want_capture_mouse was seen to stay set after the HUD was hidden and shown."""
        if not self.state.hud or self.hud_rect is None:
            return False
        x, y, w, h = self.hud_rect
        return x <= self.cursor[0] < x + w and y <= self.cursor[1] < y + h

    def _key(self, code: int, action: int, mods: int, t: float, pressed: set[str]) -> None:
        import glfw

        name = self.keys.get(code, "")
        self.imgui.key(code, action != glfw.RELEASE, mods)
        if action == glfw.PRESS:
            self.held.press(code, t)
            pressed.add(name)
            self.events_this_frame.append("+" + name)
            if name in ("ESCAPE", "F1") or not self.imgui.wants_keyboard():
                self.controls.key(name, bool(mods & glfw.MOD_SHIFT), t)
        elif action == glfw.RELEASE:
            self.held.release(code, t)
            self.events_this_frame.append("-" + name)
        elif name in ("EQUAL", "MINUS", "LEFT_BRACKET", "RIGHT_BRACKET", "N", "M"):  # repeat while held
            self.controls.key(name, bool(mods & glfw.MOD_SHIFT), t)

    # --- frame ---------------------------------------------------------------------------------------
    def _camera(self, dt: float, now: float) -> Any:
        from vbct.scene.model import CameraKey

        st, path = self.state, self.controls.camera_path
        # The scene clock follows the wall clock, but by at most --clock-cap seconds a frame (as movement is
        # capped): at 1.5 s a frame, real-time playback jumps the camera ~600 Sponza units a frame, which
        # rebuilds the clipmap's fine levels whole and drops the temporal history, and so makes the next frame
        # slower still. Capped, a slow frame slows the playback instead (the HUD says by how much).
        cap = self.args.clock_cap
        step = min(dt, cap) if cap > 0.0 else dt
        st.clock_rate = step / dt if dt > 0.0 else 1.0
        if not st.paused:
            st.anim_time += step * st.anim_speed
        camera = self.fly.camera()
        if st.play_t is not None and path is not None:
            st.play_t = min(st.play_t + (step if self.frame else 0.0), path.duration)
            camera = path.at(path.keys[0].time + st.play_t, self.scene.camera)
            self.fly.set_pose(camera.eye, camera.target)  # flying continues from where playback stops
            if st.play_t >= path.duration:
                st.play_t = 0.0 if self.args.loop else None
        if st.recording is not None:
            st.recording.append(CameraKey(now - st.record_t0, camera.eye, camera.target, camera.fov_y_deg))
        return camera

    def _render(self, camera: Any) -> Any:
        try:
            return self.renderer.render(time=self.state.anim_time, camera=camera, readback=False)
        except MemoryBudgetError:
            cache = self.renderer.structures
            if cache is None or not cache.kept:
                raise
            with self.gpu.memory.scope(self.renderer.namespace), self.gpu.memory.subscope("structure"):
                cache.release_all()  # what a running structure allocates may need the kept ones' memory
            return self.renderer.render(time=self.state.anim_time, camera=camera, readback=False)

    def _frame(self, dt: float, now: float) -> bool:
        """Render and present one frame; True when a scripted run (--frames) is done."""
        import glfw

        t0 = time.perf_counter()
        if "preset" in self.controls.pending and self.args.resize == "scale":  # the new preset's render size
            self.controls.change(**_render_size(self.controls.pending["preset"], tuple(self.args.size)))
        apply_ms = self.controls.apply()
        camera = self._camera(dt, now)
        result = self._render(camera)
        built = self.controls.built_now
        if built is not None:  # constructor (in configure) + the first frame, which voxelizes
            self.state.build[built] = apply_ms + result.wall_ms
            self.controls.built_now = None
        if self.frame == 0:
            self.build_frame = result  # shown apart, never in the statistics (on a GPU its time arrives later)
        else:
            self.stats.add(result)
        played = self.args.play and self.args.frames is not None and self.state.play_t is None
        done = self.args.frames is not None and (self.frame + 1 >= self.args.frames or played)
        self._present(result, camera, now, done)
        glfw.swap_buffers(self.window)
        self.history.add((time.perf_counter() - t0) * 1000.0, result)
        with self.gpu.memory.scope("viewer"):  # the HUD's own textures and buffers, beside the renderer's
            self.history.memory.update({f"viewer/{g}": b for g, b in self.gpu.memory.by_group().items()})
        self._log_pose(camera, now)
        self.frame += 1
        glfw.set_window_title(self.window, self._title(result))
        return done

    def _present(self, result: Any, camera: Any, now: float, done: bool) -> None:
        import glfw

        from vbct.viewer_hud import draw_hud, preset_line

        ctx, s = self.gpu.ctx, self.renderer.settings
        fb = glfw.get_framebuffer_size(self.window)
        ctx.screen.use()
        ctx.viewport = (0, 0, *fb)
        ctx.clear(0.0, 0.0, 0.0)
        view = letterbox((s.width, s.height), fb)
        ctx.viewport = view
        self.renderer.resource("hdr").use(0)
        self.present.program["u_hdr"].value = 0
        self.present.program["u_exposure"].value = s.exposure
        self.present.draw()
        shot = self.state.shot or (done and self.args.screenshot)
        out = Path(self.args.screenshot) if done and self.args.screenshot else \
            Path(self.args.shots) / f"vbct_{self.scene.name}_{self.frame:05d}.png"
        if shot:  # the HUD-less twin first: exactly what the renderer made, tone-mapped like `vbct render`
            _save_screen(ctx, view, out)
        self.hud_ms = 0.0
        if self.state.hud:
            ctx.finish()  # the scene's queued work done first: hud_ms is the HUD's own cost
            t_hud = time.perf_counter()
            win = glfw.get_window_size(self.window)
            self.imgui.new_frame(self.history.median_wall_ms() / 1000.0, win, fb)
            info = {"scene": self.scene.name, "render_size": s.render_size, "window_size": fb, "preset": s.preset,
                    "resize": self.args.resize, "eye": camera.eye, "speed": self.fly.speed}
            self.hud_rect = draw_hud(self.controls, self.history, info, now)
            self.hud_preset = preset_line(info)
            self.imgui.render()
            ctx.finish()
            self.hud_ms = (time.perf_counter() - t_hud) * 1000.0
        if shot:
            _save_screen(ctx, (0, 0, *fb), out.with_name(out.stem + "_hud.png"))
            log.info("screenshot %s (and %s_hud.png with the HUD)", out, out.stem)
            self.state.message = f"screenshot {out}"
            self.state.shot = False

    def _log_pose(self, camera: Any, now: float) -> None:
        if not self.args.pose_log:
            return
        st, s = self.state, self.renderer.settings
        self.poses.append({"frame": self.frame, "t": now, "anim_time": st.anim_time, "play_t": st.play_t,
                           "eye": list(camera.eye), "target": list(camera.target), "up": list(camera.up),
                           "fov": camera.fov_y_deg, "near": camera.near, "far": camera.far,
                           "structure": s.structure, "terms": list(s.terms), "view": s.view, "hud": st.hud,
                           "size": [s.width, s.height], "speed": self.fly.speed, "events": self.events_this_frame,
                           "hud_rect": self.hud_rect if st.hud else None, "hud_ms": self.hud_ms,
                           "preset": s.preset, "hud_preset": self.hud_preset if st.hud else None})

    def _title(self, result: Any) -> str:
        head = f"vbct - {self.scene.name} - {self.renderer.settings.structure}"
        rec = " - REC" if self.state.recording is not None else ""
        if not len(self.stats):
            return f"{head} - build frame {result.frame_ms:.0f} ms{rec}"
        f = self.stats.frame_ms()
        name, ms = self.stats.slowest()
        return (f"{head} - {f['median']:.0f} ms median, {f['p95']:.0f} p95 of {len(self.stats)} "
                f"(slowest: {name} {ms:.0f} ms; build {self.build_frame.frame_ms:.0f} ms){rec}")


def _json_line(data: dict[str, Any]) -> str:
    import json

    return json.dumps(data) + "\n"


def run_viewer(args: argparse.Namespace) -> int:
    import glfw
    import moderngl

    from vbct.gl import Gpu, enable_mesa_gl46
    from vbct.harness import Session
    from vbct.render_options import render_settings  # the same options as `vbct render`
    from vbct.renderer import Renderer
    from vbct.scenes import load_scene
    from vbct.viewer_structures import StructureCache

    start_args, structure_flags = _start_args(args)
    settings = render_settings(start_args)
    scene = load_scene(args.scene, args.assets, strict=args.strict, cornell_light=args.cornell_light)
    path = scene.camera_path
    if args.path:
        from vbct.scene.camera_path import load_camera_path

        path = load_camera_path(Path(args.path))
    enable_mesa_gl46()
    window = _create_window(settings.width, settings.height, f"vbct - {scene.name}")
    try:
        glfw.make_context_current(window)
        glfw.swap_interval(0)
        gpu = Gpu.create(moderngl.create_context(require=450))
        settings = render_settings(start_args, gpu.caps)  # the default preset depends on the renderer
        if args.resize == "scale":  # the preset's render size (interactive: >= 640x360), scaled to the window
            settings = settings.replace(**_render_size(settings.preset, tuple(args.size)))
        Session(gpu).compile(scene, settings)  # the harness's warm-up rule, step 1: shaders compiled first
        lo, hi = scene.bounds()
        cam = scene.camera
        fly = FlyCamera(cam.eye, cam.target, cam.fov_y_deg, cam.near, cam.far, float(np.linalg.norm(hi - lo)))
        with Renderer(scene, settings, gpu=gpu, structures=StructureCache()) as renderer:
            _Viewer(args, window, renderer, fly, path, structure_flags).run()
    finally:
        glfw.destroy_window(window)
        glfw.terminate()
    return 0


def _render_size(preset: str, window: tuple[int, int]) -> dict[str, int]:
    from vbct.presets import view_render_size

    w, h = view_render_size(preset, window)
    return {"width": w, "height": h}


def _start_args(args: argparse.Namespace) -> tuple[argparse.Namespace, dict[str, Any]]:
    """The options to start with, and the structure flags given (kept for the structures switched to later:
    with ``--structure none`` they apply to none yet, which `vbct render` would refuse)."""
    from vbct.options import given
    from vbct.render_options import default_structure
    from vbct.structures import registry

    flags = given(args, registry.settings_classes())
    if (args.structure or default_structure()) == "none":
        args = argparse.Namespace(**{**vars(args), **dict.fromkeys(flags)})
    return args, flags


def _save_screen(ctx: Any, viewport: tuple[int, int, int, int], out: Path) -> None:
    from vbct.outputs import save_rgb8_png

    w, h = viewport[2], viewport[3]
    data = np.frombuffer(ctx.screen.read(viewport=viewport, components=3), dtype=np.uint8).reshape(h, w, 3)
    save_rgb8_png(out, np.flipud(data))


def add_view_parser(sub: Any, add_render_options: Any) -> None:
    v = sub.add_parser("view", help="interactive flythrough in a window with a HUD (keys: vbct.viewer_controls)")
    add_render_options(v)
    v.add_argument("--record", default="recorded_path.json", metavar="JSON", help="where R saves a camera path")
    v.add_argument("--path", metavar="JSON", help="camera path P plays (default: the scene's)")
    v.add_argument("--play", action="store_true",
                   help="start playing the camera path at once (with --frames: exit when it ends)")
    v.add_argument("--loop", action="store_true", help="play the camera path over and over")
    v.add_argument("--clock-cap", type=finite_float, default=DEFAULT_CLOCK_CAP_S, metavar="S",
                   help="advance animation and path playback by at most S seconds a frame, so that a slow frame "
                        f"slows the playback instead of jumping (default {DEFAULT_CLOCK_CAP_S}: the 5 fps target's "
                        "frame, the benchmark's --frame-step; 0: real time)")
    v.add_argument("--paused", action=argparse.BooleanOptionalAction, default=None,
                   help="start with the animation paused (default: only with --frames)")
    v.add_argument("--shots", default=".", metavar="DIR", help="folder K saves screenshots to (default .)")
    v.add_argument("--screenshot", metavar="PNG", help="with --frames: save the last frame (and PNG_hud.png) and exit")
    v.add_argument("--hud", action=argparse.BooleanOptionalAction, default=True, help="show the HUD (F1)")
    v.add_argument("--resize", choices=("scale", "follow"), default="scale",
                   help="on resize: keep the render size and scale it to the window, or render at the window size")
    v.add_argument("--pose-log", metavar="JSONL", help="write each frame's camera, settings and key events")
    v.set_defaults(func=_run, frames=None)


def _run(args: argparse.Namespace) -> int:
    if args.frames is not None and args.frames < 1:
        raise VbctError("--frames must be >= 1")
    if args.clock_cap < 0.0:
        raise VbctError(f"--clock-cap {args.clock_cap}: must be >= 0 seconds (0: real time)")
    return run_viewer(args)
