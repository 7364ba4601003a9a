"""The one measurement harness (vbct.harness): the warm-up rule, the scenarios on built-in scenes, median/p95,
the clock from the Gpu, and the one JSON schema of every command's measurement file."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from vbct.argtypes import comma_list, int_item
from vbct.errors import VbctError
from vbct.gl import Gpu
from vbct.harness import FrameLog, Plan, Session, measure, motion, poses, summarize
from vbct.measurement_schema import SCHEMA, SchemaError, validate
from vbct.outputs import json_text
from vbct.renderer import FrameResult, Renderer
from vbct.scene.builtin import atrium, cornell
from vbct.scene.model import CameraKey, CameraPath
from vbct.settings import RenderSettings

TINY = {"width": 32, "height": 32, "voxels": 16}
SMALL = {"width": 32, "height": 32}


def _frame(frame_ms: float, **passes: float) -> FrameResult:
    return FrameResult(hdr=np.zeros((0, 0, 3), np.float32), passes=passes, skipped=[], frame_ms=frame_ms,
                       wall_ms=frame_ms, memory_bytes={}, clock="finish+perf_counter", stats={})


def _with_path(scene):
    c = scene.camera
    moved = tuple(float(v) + 1.0 for v in c.eye)
    scene.camera_path = CameraPath([CameraKey(2.0, c.eye, c.target, c.fov_y_deg),
                                    CameraKey(6.0, moved, c.target, c.fov_y_deg)])
    return scene


# ------------------------------------------------------------------------------------------- statistics
def test_median_and_p95_are_numpys_linear_percentiles() -> None:
    s = summarize(float(v) for v in range(1, 21))  # 1..20
    # p95 by linear interpolation: rank 0.95 * 19 = 18.05 -> 19 + 0.05 * (20 - 19)
    assert s == {"median": 10.5, "p95": 19.05, "mean": 10.5, "min": 1.0, "max": 20.0}
    assert summarize([7.0]) == dict.fromkeys(("median", "p95", "mean", "min", "max"), 7.0)
    with pytest.raises(ValueError):
        summarize([])


def test_a_skipped_pass_counts_zero_and_the_window_keeps_the_last_frames() -> None:
    log = FrameLog()
    for ms, passes in ((10.0, {"a": 4.0, "b": 6.0}), (4.0, {"a": 4.0}), (12.0, {"a": 2.0, "b": 10.0})):
        log.add(_frame(ms, **passes))
    p = log.passes()
    assert p["b"]["ran"] == 2 and p["b"]["median"] == 6.0 and p["b"]["min"] == 0.0  # frame 2 skipped b: 0 ms
    assert p["a"]["ran"] == 3 and log.frame_ms()["median"] == 10.0
    assert log.slowest() == ("b", 6.0)
    rolling = FrameLog(window=2)
    for ms in (100.0, 1.0, 3.0):
        rolling.add(_frame(ms, a=ms))
    assert len(rolling) == 2 and rolling.frame_ms()["max"] == 3.0  # the first frame fell out of the window


# ------------------------------------------------------------------------------------------- scenarios
def test_scenario_poses() -> None:
    scene = _with_path(atrium())  # atrium's mover loops over 9 s; the path runs from t=2 to t=6
    plan = dict(frames=3, warmup=1, time=0.5)
    still = poses(scene, Plan("still", **plan))
    assert len(still) == 5 and all(p.time == 0.5 and p.camera == scene.camera for p in still)
    cam = poses(scene, Plan("camera", **plan))
    assert all(p.time == 0.5 for p in cam)  # objects frozen
    assert cam[0].camera.eye == scene.camera_path.keys[0].eye and cam[-1].camera.eye == scene.camera_path.keys[1].eye
    assert len({p.camera.eye for p in cam}) == 5
    obj = poses(scene, Plan("objects", **plan))
    assert all(p.camera == scene.camera for p in obj)
    assert [p.time for p in obj] == pytest.approx([0.5 + 9.0 * i / 4 for i in range(5)])
    both = poses(scene, Plan("both", **plan))
    assert [p.time for p in both] == pytest.approx([0.5 + 4.0 * i / 4 for i in range(5)])  # the path's 4 s
    assert [p.camera for p in both] == [p.camera for p in cam]


def test_stepped_poses_play_the_path_at_its_speed() -> None:
    scene = _with_path(atrium())  # the path runs from t=2 to t=6 (4 s)
    both = poses(scene, Plan("both", frames=3, warmup=1, time=0.5, frame_step=1.5))
    assert [p.time for p in both] == pytest.approx([0.5 + 1.5 * i for i in range(5)])  # objects at their speed
    path = scene.camera_path
    want = [path.at(2.0 + (0.5 + 1.5 * i) % 4.0, scene.camera) for i in range(5)]  # the camera wraps its 4 s
    assert [p.camera for p in both] == want
    assert both[2].camera != both[3].camera  # 3.5 s and 5.0 s along: it moves
    with pytest.raises(VbctError, match="frame step"):
        Plan("both", frame_step=0.0)


def test_frame_step_option() -> None:
    import argparse

    from vbct.command_options import DEFAULT_FRAME_STEP, add_measure_options

    ap = argparse.ArgumentParser()
    add_measure_options(ap, frames=4, warmup=1, scenario="both")
    assert ap.parse_args([]).frame_step == DEFAULT_FRAME_STEP
    assert ap.parse_args(["--frame-step", "spread"]).frame_step is None
    assert ap.parse_args(["--frame-step", "0.05"]).frame_step == 0.05
    for bad in ("0", "-1", "nan", "fast"):
        with pytest.raises(SystemExit):
            ap.parse_args(["--frame-step", bad])


def test_scenarios_without_motion() -> None:
    with pytest.raises(VbctError, match="no camera path"):
        poses(cornell(), Plan("camera"))
    m = motion(cornell(), "both")  # nothing moves in the Cornell box: both degrades to a still camera
    assert not m.camera_moves and not m.objects_move
    with pytest.raises(VbctError, match="unknown scenario"):
        Plan("moving")
    with pytest.raises(VbctError):
        Plan("still", frames=0)


@pytest.fixture(scope="module")
def session():
    with Session() as s:
        yield s


def test_warm_up_rule(session: Session) -> None:
    """Frame 0 is the build (reported apart), W frames are discarded, the last N are timed."""
    scene = cornell()
    seen: list[FrameResult] = []
    with session.renderer(scene, RenderSettings.create("dense", **TINY)) as (r, _setup, compile_ms):
        m = measure(r, Plan("still", frames=3, warmup=2), on_frame=lambda i, res: seen.append(res))
        assert r.frames == 6
    assert compile_ms is None or compile_ms > 0
    assert m.build is seen[0] and list(m.timed.results) == seen[3:] and m.last is seen[-1]
    d = m.as_dict()
    assert "voxelize" in d["build"]["passes"]  # the build frame built the structure ...
    assert "voxelize" not in d["passes"] and "voxelize" in d["skipped_passes"]  # ... the timed frames did not
    assert d["frame_ms"]["median"] == pytest.approx(float(np.median([s.frame_ms for s in seen[3:]])), abs=1e-3)
    assert d["frames"] == 3 and d["warmup"] == 2 and d["structure_bytes"] == d["memory_bytes"]["dense"] > 0


def test_compile_frame_once_per_shader_configuration(session: Session) -> None:
    scene = cornell()
    s = RenderSettings.create("svo", cones=3, **TINY)
    first = session.compile(scene, s)
    assert first is not None and first > 0
    assert session.compile(scene, RenderSettings.create("svo", cones=3, width=64, height=48, voxels=32)) is None
    assert session.compile(scene, RenderSettings.create("svo", cones=3, svo_traversal="topdown", **TINY))


def test_objects_scenario_updates_the_structure_every_frame(session: Session) -> None:
    scene = atrium()
    settings = RenderSettings.create("dense", **TINY)
    moving = session.run(scene, settings, Plan("objects", frames=2, warmup=0)).as_dict()
    still = session.run(scene, settings, Plan("still", frames=2, warmup=0)).as_dict()
    assert moving["objects_move"] and moving["passes"]["voxelize"]["ran"] == 2  # the mover is re-voxelized
    assert not still["objects_move"] and "voxelize" not in still["passes"]


def test_clock_and_renderer_come_from_the_gpu() -> None:
    gpu = Gpu.create(clock="gl_timer")  # not llvmpipe's default clock: the harness must report this one
    try:
        with Renderer(cornell(), RenderSettings.create(**SMALL), gpu=gpu) as r:
            m = measure(r, Plan("still", frames=1, warmup=0))
        assert m.clock == m.as_dict()["clock"] == "gl_timer"
        assert Session(gpu).clock == "gl_timer" and m.gl_renderer == gpu.caps.renderer
    finally:
        gpu.release()
        gpu.ctx.release()


# ------------------------------------------------------------------------------------------- JSON schema
def _render_json(tmp_path: Path) -> dict:
    from vbct.cli import main

    out = tmp_path / "r.json"
    assert main(["render", "--scene", "cornell", "--size", "32x32", "--structure", "dense", "--voxels", "16",
                 "--frames", "2", "--out", "", "--json", str(out)]) == 0
    return json.loads(out.read_text())


def test_render_and_bench_json_follow_the_schema(tmp_path: Path) -> None:
    from vbct.cli import main

    doc = _render_json(tmp_path)
    assert doc["schema"] == SCHEMA and doc["command"] == "render" and validate(doc) == ["$.measurement"]
    assert main(["bench", "--quick", "--scene", "cornell", "--structures", "dense,svo", "--frames", "1",
                 "--out", str(tmp_path / "b")]) == 0
    bench = json.loads((tmp_path / "b" / "bench.json").read_text())
    assert validate(bench) == ["$.runs[0].measurement", "$.runs[1].measurement"]
    assert bench["quick"] and [r["voxels"] for r in bench["runs"]] == [32, 32]
    assert bench["runs"][0]["measurement"]["scenario"] == "both"  # the bench's default scenario
    assert bench["runs"][0]["measurement"]["frames"] == 1 and bench["size"] == [160, 90]  # --frames beats --quick
    assert "| dense | 32 |" in (tmp_path / "b" / "bench.md").read_text()


def test_the_schema_checker_rejects_what_it_should(tmp_path: Path) -> None:
    doc = _render_json(tmp_path)

    def broken(edit) -> str:
        d = json.loads(json.dumps(doc))
        edit(d)
        with pytest.raises(SchemaError) as e:
            validate(d)
        return str(e.value)

    assert "missing 'clock'" in broken(lambda d: d.pop("clock"))
    assert "$.measurement: missing 'frame_ms'" in broken(lambda d: d["measurement"].pop("frame_ms"))
    assert "out of order" in broken(lambda d: d["measurement"]["frame_ms"].update(p95=-1.0))
    assert "non-finite" in broken(lambda d: d["measurement"]["stats"].update(x=math.nan))
    assert "memory_total_bytes" in broken(lambda d: d["measurement"].update(memory_total_bytes=1))
    assert "expected 'vbct.measurement/1'" in broken(lambda d: d.update(schema="other"))
    assert ".ran" in broken(lambda d: next(iter(d["measurement"]["passes"].values())).update(ran=99))


def test_one_json_sanitizer() -> None:
    text = json_text({"a": np.float32(1.5), "b": [math.inf, np.int64(3)], "c": np.arange(2), "d": (Path("x"),)})
    assert json.loads(text) == {"a": 1.5, "b": [None, 3], "c": [0, 1], "d": ["x"]}


def test_one_list_parser() -> None:
    assert comma_list(" 64, 32,,64 ", "--voxels", int_item(8, 512)) == [64, 32]
    with pytest.raises(VbctError, match=r"^--voxels=6: 6 is out of range; use 8\.\.512$"):
        comma_list("6", "--voxels", int_item(8, 512))
    with pytest.raises(VbctError, match="at least one value"):
        comma_list(" , ", "--voxels", int_item(8, 512))


def test_library_modules_log_and_never_print() -> None:
    """Only the command's own output prints (cli.py; bench.py's table; outputs.py's ``--json -``); everything
    else logs through logging.getLogger(__name__) and shows progress through vbct.progress."""
    import ast

    import vbct

    root = Path(vbct.__file__).parent
    offenders = []
    for path in sorted(root.rglob("*.py")):
        if path.relative_to(root).as_posix() in ("cli.py", "bench.py", "outputs.py"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            call = node.func if isinstance(node, ast.Call) else None
            if (isinstance(call, ast.Name) and call.id == "print") or (
                    isinstance(call, ast.Attribute) and call.attr == "write"
                    and ast.unparse(call.value) in ("sys.stderr", "sys.stdout")):
                offenders.append(f"{path.relative_to(root)}:{node.lineno}")
    assert offenders == [], offenders
