"""Sanity checks for loaded meshes: what makes a file bad (an error) and what is only odd (a warning).

Errors (SceneError, one line naming the file): a truncated or malformed OBJ statement (a vertex with fewer than
three coordinates, a face with fewer than three corners), binary junk in a text format, arrays of the wrong
shape, face indices out of range, and coordinates beyond 32-bit float range (they would become Inf on the GPU
and give infinite bounds and a NaN lattice).
Warnings (logging, one line): non-finite (NaN/Inf) vertices, dropped with the triangles that use them;
zero-area triangles when they are a noticeable share of the mesh (they are kept, see vbct.scene.loading).
"""

from __future__ import annotations

import logging
import re
from pathlib import Path

import numpy as np

from vbct.errors import SceneError

log = logging.getLogger(__name__)

FLOAT32_MAX = float(np.finfo(np.float32).max)
# Zero-area triangles below this share of a mesh are reported at INFO only (Sponza has a few, as published).
DEGENERATE_WARN_FRACTION = 0.01

_NUMBER = rb"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?(?:nan|inf|infinity)"
# A vertex statement with fewer than three numbers, or whose coordinates are not numbers (after a newline:
# the literal prefix keeps the scan of Sponza's 28 MB at ~0.15 s).
_BAD_VERTEX = re.compile(rb"\n[ \t]*v[ \t]+(?!(?:" + _NUMBER + rb")[ \t]+(?:" + _NUMBER + rb")[ \t]+(?:" + _NUMBER
                         + rb"))[^\r\n]*|\n[ \t]*v[ \t]*(?=\r?\n|$)", re.I)
# A face statement with fewer than three corners; checked on the last line only (where truncation cuts).
_BAD_FACE = re.compile(rb"[ \t]*f(?:[ \t]+\S+){0,2}[ \t]*")


def _line_of(data: bytes, offset: int) -> int:
    return data.count(b"\n", 0, offset) + 1


def check_text_file(path: Path, data: bytes, kind: str) -> None:
    """Reject binary junk in a text format (NUL bytes or invalid UTF-8 in the first 64 KiB)."""
    head = data[:65536]
    nul = head.find(b"\0")
    if nul >= 0:
        raise SceneError(f"{path}: not a text {kind} file (binary data at byte {nul}); the file is corrupt or has "
                         "the wrong extension")
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as e:
        if e.start < len(head) - 4:  # a multi-byte character cut by the 64 KiB window is fine
            raise SceneError(f"{path}: not a text {kind} file (invalid UTF-8 at byte {e.start}); the file is "
                             "corrupt or has the wrong extension") from None


def check_obj_statements(path: Path, data: bytes) -> None:
    """A truncated or malformed ``v`` / ``f`` line is an error naming its line (trimesh would drop or misread it)."""
    check_text_file(path, data, "OBJ")
    m = _BAD_VERTEX.search(b"\n" + data)
    if m is not None:
        line = m.group(0).decode("utf-8", "replace").strip()
        raise SceneError(f"{path}: line {_line_of(data, m.start())}: vertex {line!r} needs three numbers x y z; "
                         "the file is truncated or corrupt, re-export it")
    last = data.rstrip().rsplit(b"\n", 1)[-1]
    if _BAD_FACE.fullmatch(last.rstrip(b"\r")):
        line, number = last.decode("utf-8", "replace").strip(), _line_of(data, len(data.rstrip()))
        raise SceneError(f"{path}: line {number}: face {line!r} needs at least three "
                         "corners; the file is truncated or corrupt, re-export it")


def check_arrays(path: Path, name: str, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Shapes and index range of one geometry as the parser returned it."""
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise SceneError(f"{path}: geometry {name!r}: vertices have shape {vertices.shape}, expected (N, 3); "
                         "the file is truncated or corrupt, re-export it")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise SceneError(f"{path}: geometry {name!r}: faces have shape {faces.shape}, expected (M, 3) triangles; "
                         "the file is truncated or corrupt, re-export it")
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise SceneError(f"{path}: geometry {name!r}: a face uses vertex {int(faces.max())} of "
                         f"{len(vertices)}; the file is truncated or corrupt, re-export it")


def count_nonfinite(vertices: np.ndarray) -> int:
    return int((~np.isfinite(vertices).all(axis=1)).sum()) if vertices.ndim == 2 else 0


def check_range(path: Path, positions: np.ndarray, what: str = "vertex") -> None:
    """Finite coordinates beyond float32 range are an error (they would become Inf on the GPU)."""
    finite = positions[np.isfinite(positions)]
    if finite.size and float(np.abs(finite).max()) > FLOAT32_MAX:
        worst = float(finite[np.argmax(np.abs(finite))])
        raise SceneError(f"{path}: {what} coordinate {worst:g} overflows 32-bit floats (|x| <= {FLOAT32_MAX:.3g}); "
                         "rescale the model or fix the file")


def zero_area_count(positions: np.ndarray, faces: np.ndarray) -> int:
    if not len(faces):
        return 0
    tri = positions[faces].astype(np.float64)
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return int((np.linalg.norm(cross, axis=1) == 0.0).sum())


def report_mesh_oddities(path: Path, dropped_vertices: int, zero_area: int, triangles: int) -> None:
    """One warning line per mesh file for what is odd but renderable."""
    if dropped_vertices:
        log.warning("%s: %d vertex(es) with NaN/Inf coordinates dropped, with the triangles that use them",
                    path, dropped_vertices)
    if zero_area:
        level = logging.WARNING if zero_area >= DEGENERATE_WARN_FRACTION * max(triangles, 1) else logging.INFO
        log.log(level, "%s: %d of %d triangles have zero area (kept; they draw nothing)", path, zero_area, triangles)
