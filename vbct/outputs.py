"""Output files, written atomically: a temporary file beside the target, then ``os.replace``, so a failed or
interrupted run never leaves a half-written image, table or JSON behind."""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np

from vbct.errors import VbctError


def write_atomic(path: Path, write: Callable[[IO[bytes]], None]) -> None:
    """Write through ``write(file)`` into a temporary file beside ``path``, then rename it into place."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as e:
        raise VbctError(f"{path}: cannot create the output file ({e.strerror or e})") from None
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        umask = os.umask(0)  # mkstemp makes 0600 files; give the result the usual permissions
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except OSError as e:
        raise VbctError(f"{path}: cannot write the output file ({e.strerror or e})") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_atomic_path(path: Path, write: Callable[[Path], None]) -> None:
    """For writers that need a file name (Mitsuba's Bitmap picks the format from it): ``write(tmp)`` to a
    temporary name with the same suffix beside ``path``, then rename it into place."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}")
        os.close(fd)
    except OSError as e:
        raise VbctError(f"{path}: cannot create the output file ({e.strerror or e})") from None
    tmp = Path(name)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except OSError as e:
        raise VbctError(f"{path}: cannot write the output file ({e.strerror or e})") from None
    finally:
        if tmp.exists():
            tmp.unlink()


def save_png(path: Path, hdr: np.ndarray, exposure: float) -> None:
    """Tone-mapped 8-bit image (vbct.metrics.to_srgb8); the format follows the extension (.png by default)."""
    from PIL import Image

    from vbct.metrics import to_srgb8

    fmt = Image.registered_extensions().get(Path(path).suffix.lower())
    if fmt is None:
        raise VbctError(f"{path}: unknown image extension; use .png")
    img = Image.fromarray(to_srgb8(hdr, exposure), "RGB")
    write_atomic(path, lambda f: img.save(f, format=fmt))


def save_npy(path: Path, image: np.ndarray) -> None:
    data = np.ascontiguousarray(image, dtype=np.float32)
    write_atomic(path, lambda f: np.save(f, data))


def jsonable(value: Any) -> Any:
    """The one JSON sanitizer: NumPy scalars and arrays to Python, paths to strings, tuples to lists and
    non-finite floats to None (JSON has no NaN; a number that is not finite is written as null)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def json_text(data: Any, indent: int | None = 2) -> str:
    return json.dumps(jsonable(data), indent=indent, allow_nan=False) + "\n"


def save_json(path: str | Path, data: dict[str, Any]) -> None:
    """Write ``data`` (sanitized) as JSON to ``path``, atomically; ``"-"`` writes to stdout."""
    text = json_text(data)
    if str(path) == "-":
        sys.stdout.write(text)
        return
    write_atomic(Path(path), lambda f: f.write(text.encode()))


def save_rgb8_png(path: Path, rgb8: np.ndarray) -> None:
    from PIL import Image

    img = Image.fromarray(np.ascontiguousarray(rgb8), "RGB")
    write_atomic(path, lambda f: img.save(f, format="PNG"))


def save_text(path: Path, text: str) -> None:
    write_atomic(path, lambda f: f.write(text.encode()))


def save_figure(path: Path, fig: Any, dpi: int = 100) -> None:
    """A matplotlib figure as PNG."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    write_atomic(path, lambda f: f.write(buf.getvalue()))
