"""Camera-path JSON files (scripted flythroughs shared by the benchmark and the viewer).

Format::

    {"loop": false,
     "keys": [{"t": 0.0, "eye": [x, y, z], "target": [x, y, z], "fov": 60.0}, ...]}

``t`` in seconds, sorted (non-decreasing; equal times make a cut), at least one key; ``fov`` is the
vertical field of view in degrees (0 < fov < 180). Eye, target and fov are interpolated linearly
(model.CameraPath.at); up, near and far come from the scene's camera.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from vbct.errors import SceneError
from vbct.scene.mesh_checks import FLOAT32_MAX
from vbct.scene.model import CameraKey, CameraPath

_TOP_KEYS = ("loop", "keys")
_KEY_KEYS = ("t", "eye", "target", "fov")


def _number(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SceneError(f"{where}: expected a finite number, got {value!r}")
    if abs(float(value)) > FLOAT32_MAX:
        raise SceneError(f"{where}: {float(value):g} overflows 32-bit floats (|x| <= {FLOAT32_MAX:.3g})")
    return float(value)


def _vec3(value: object, where: str) -> tuple[float, float, float]:
    if not isinstance(value, list) or len(value) != 3:
        raise SceneError(f"{where}: expected a list of 3 numbers [x, y, z], got {value!r}")
    x, y, z = (_number(v, where) for v in value)
    return (x, y, z)


def camera_path_from_dict(data: object, source: str) -> CameraPath:
    """Validate a parsed camera-path document; ``source`` names it in error messages."""
    if not isinstance(data, dict):
        raise SceneError(f"{source}: a camera path must be a JSON object with 'keys' (and optional 'loop')")
    unknown = sorted(set(data) - set(_TOP_KEYS))
    if unknown:
        raise SceneError(f"{source}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(_TOP_KEYS)}")
    loop = data.get("loop", False)
    if not isinstance(loop, bool):
        raise SceneError(f"{source}: 'loop' must be true or false, got {loop!r}")
    raw_keys = data.get("keys")
    if not isinstance(raw_keys, list) or not raw_keys:
        raise SceneError(f"{source}: 'keys' must be a non-empty list of {{t, eye, target, fov}} objects")
    keys: list[CameraKey] = []
    for i, k in enumerate(raw_keys):
        where = f"{source}: keys[{i}]"
        if not isinstance(k, dict):
            raise SceneError(f"{where}: expected an object with {', '.join(_KEY_KEYS)}, got {k!r}")
        unknown = sorted(set(k) - set(_KEY_KEYS))
        missing = [name for name in _KEY_KEYS if name not in k]
        if unknown:
            raise SceneError(f"{where}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(_KEY_KEYS)}")
        if missing:
            raise SceneError(f"{where}: missing {', '.join(missing)}")
        t = _number(k["t"], f"{where}.t")
        fov = _number(k["fov"], f"{where}.fov")
        if not 0.0 < fov < 180.0:
            raise SceneError(f"{where}.fov: {fov} is not a vertical field of view in degrees (0 < fov < 180)")
        eye, target = _vec3(k["eye"], f"{where}.eye"), _vec3(k["target"], f"{where}.target")
        if eye == target:
            raise SceneError(f"{where}: eye and target are the same point, the view direction is undefined")
        if keys and t < keys[-1].time:
            raise SceneError(f"{where}.t: {t} is before the previous key's {keys[-1].time}; sort the keys by time")
        keys.append(CameraKey(time=t, eye=eye, target=target, fov_y_deg=fov))
    return CameraPath(keys=keys, loop=loop)


def camera_path_to_dict(path: CameraPath) -> dict:
    return {"loop": bool(path.loop),
            "keys": [{"t": float(k.time), "eye": [float(v) for v in k.eye], "target": [float(v) for v in k.target],
                      "fov": float(k.fov_y_deg)} for k in path.keys]}


def load_camera_path(path: Path) -> CameraPath:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as e:
        raise SceneError(f"{path}: camera path file not found; check the path (relative to the scene file)") from e
    except OSError as e:
        raise SceneError(f"{path}: cannot read camera path ({e})") from e
    except UnicodeDecodeError as e:
        raise SceneError(f"{path}: not a text JSON file (invalid UTF-8 at byte {e.start}); the camera path is "
                         "corrupt") from e
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise SceneError(f"{path}: not valid JSON (line {e.lineno}, column {e.colno}: {e.msg})") from e
    return camera_path_from_dict(data, str(path))


def save_camera_path(path: Path, camera_path: CameraPath) -> None:
    """Write a camera path (validated first, so a saved file always loads again)."""
    data = camera_path_to_dict(camera_path)
    camera_path_from_dict(data, str(path))
    # One key per line: diff-friendly, and easy to edit by hand after recording in the viewer.
    lines = [json.dumps(k) for k in data["keys"]]
    body = ",\n  ".join(lines)
    text = f'{{"loop": {json.dumps(data["loop"])},\n "keys": [\n  {body}\n ]}}\n'
    from vbct.outputs import save_text  # atomic, like every output file

    save_text(Path(path), text)
