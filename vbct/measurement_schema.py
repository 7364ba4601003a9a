"""The one JSON schema of every measurement file (``vbct render --json``, ``bench.json``, ``report.json``,
``bench/results/*.json``), and its checker.

Every file is a :func:`document`: ``schema`` (:data:`SCHEMA`), ``command``, ``scene``, ``gl`` (renderer,
version), ``clock`` (both from the ``Gpu``), ``created`` (UTC, ISO 8601), then the command's own keys. Each
timed configuration in it carries a ``measurement`` block (vbct.harness.Measurement.as_dict). Numbers are
finite: the writer (vbct.outputs.jsonable) turns NaN/Inf into null.
"""

from __future__ import annotations

import datetime as _dt
import math
from typing import Any

SCHEMA = "vbct.measurement/1"
_NUMBER = (int, float)
_STAT_KEYS = ("median", "p95", "mean", "min", "max")
TOP_KEYS: dict[str, Any] = {"schema": str, "command": str, "scene": str, "gl": dict, "clock": str, "created": str}
MEASUREMENT_KEYS: dict[str, Any] = {
    "scenario": str, "frames": int, "warmup": int, "start_time": _NUMBER, "camera_moves": bool,
    "objects_move": bool, "duration_s": _NUMBER, "clock": str, "setup_ms": _NUMBER, "build": dict,
    "frame_ms": dict, "wall_ms": dict, "passes": dict, "skipped_passes": list, "memory_bytes": dict,
    "memory_total_bytes": int, "structure_bytes": int, "stats": dict, "structure_passes": list, "clock_stats": dict}
FRAME_KEYS: dict[str, Any] = {"frame_ms": _NUMBER, "wall_ms": _NUMBER, "passes": dict, "skipped_passes": list}


class SchemaError(ValueError):
    """A measurement file that does not follow the schema; the message names the key path."""


def document(command: str, scene: str, gl: dict[str, str], clock: str, **payload: Any) -> dict[str, Any]:
    """The envelope of every measurement file."""
    created = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    return {"schema": SCHEMA, "command": command, "scene": scene, "gl": dict(gl), "clock": clock,
            "created": created, **payload}


def _keys(where: str, d: Any, spec: dict[str, Any]) -> None:
    if not isinstance(d, dict):
        raise SchemaError(f"{where}: expected an object, got {type(d).__name__}")
    for key, kind in spec.items():
        if key not in d:
            raise SchemaError(f"{where}: missing '{key}'")
        v = d[key]
        ok = isinstance(v, kind) and not (kind is int and isinstance(v, bool))
        if kind == _NUMBER and isinstance(v, bool):
            ok = False
        if not ok:
            raise SchemaError(f"{where}.{key}: expected {getattr(kind, '__name__', 'number')}, got {v!r}")


def _stats(where: str, d: Any) -> None:
    _keys(where, d, dict.fromkeys(_STAT_KEYS, _NUMBER))
    if not d["min"] <= d["median"] <= d["p95"] <= d["max"] or not d["min"] <= d["mean"] <= d["max"]:
        raise SchemaError(f"{where}: statistics out of order (min <= median <= p95 <= max, min <= mean <= max): {d}")


def _numbers(where: str, d: Any) -> None:
    for key, v in d.items():
        if not isinstance(v, _NUMBER) or isinstance(v, bool):
            raise SchemaError(f"{where}.{key}: expected a number, got {v!r}")


def validate_measurement(where: str, m: Any) -> None:
    _keys(where, m, MEASUREMENT_KEYS)
    if m["scenario"] not in ("still", "camera", "objects", "both"):
        raise SchemaError(f"{where}.scenario: unknown scenario {m['scenario']!r}")
    if m["frames"] < 1 or m["warmup"] < 0:
        raise SchemaError(f"{where}: frames must be >= 1 and warmup >= 0")
    _keys(f"{where}.build", m["build"], FRAME_KEYS)
    _numbers(f"{where}.build.passes", m["build"]["passes"])
    _stats(f"{where}.frame_ms", m["frame_ms"])
    _stats(f"{where}.wall_ms", m["wall_ms"])
    for name, p in m["passes"].items():
        _stats(f"{where}.passes.{name}", p)
        if not isinstance(p.get("ran"), int) or not 0 <= p["ran"] <= m["frames"]:
            raise SchemaError(f"{where}.passes.{name}.ran: expected 0..{m['frames']}, got {p.get('ran')!r}")
    _numbers(f"{where}.memory_bytes", m["memory_bytes"])
    if m["memory_total_bytes"] != sum(m["memory_bytes"].values()):
        raise SchemaError(f"{where}.memory_total_bytes: is not the sum of memory_bytes")


def _walk(where: str, value: Any, found: list[str]) -> None:
    if isinstance(value, float) and not math.isfinite(value):
        raise SchemaError(f"{where}: non-finite number {value!r} (write null instead)")
    if isinstance(value, dict):
        for k, v in value.items():
            if k == "measurement" and v is not None:
                validate_measurement(f"{where}.{k}", v)
                found.append(f"{where}.{k}")
            _walk(f"{where}.{k}", v, found)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _walk(f"{where}[{i}]", v, found)


def validate(doc: Any) -> list[str]:
    """Raise SchemaError unless ``doc`` follows the schema; return the key paths of its measurement blocks."""
    _keys("$", doc, TOP_KEYS)
    if doc["schema"] != SCHEMA:
        raise SchemaError(f"$.schema: expected {SCHEMA!r}, got {doc['schema']!r}")
    _keys("$.gl", doc["gl"], {"renderer": str, "version": str})
    found: list[str] = []
    _walk("$", doc, found)
    return found
