"""The one float64 transform code: view / projection, translation, scaling, Euler rotations and the
camera-relative compositions (NumPy, column-vector convention: clip = P @ V @ M @ [p, 1]).

Everything is composed in float64 on the CPU and cast to float32 only as the final product handed to a
shader, so the GPU never sees a large coordinate before the subtraction that makes it small: meshes are drawn
with ``model_view`` matrices relative to the camera (or the light, or the voxel lattice), never with world
matrices (float32 spaces world points 1/16 unit apart at 10^6). No pyglm: its default ``mat4`` is float32.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

Vec = Sequence[float] | np.ndarray


def normalize(v: Vec) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if not n > 0.0 or not math.isfinite(n):
        raise ValueError(f"cannot normalize vector {v}")
    return np.asarray(v, dtype=np.float64) / n


def translation(t: Vec) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = np.asarray(t, dtype=np.float64)
    return m


def scaling(s: float | Vec) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = np.diag(np.broadcast_to(np.asarray(s, dtype=np.float64), (3,)))
    return m


def euler_xyz(rotate_deg: Vec) -> np.ndarray:
    """3x3 rotation for Euler angles in degrees applied X, then Y, then Z (R = Rz @ Ry @ Rx): the one Euler
    convention of scene files and keyframe animations."""
    rx, ry, rz = (math.radians(float(a)) for a in rotate_deg)
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    mx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    my = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    mz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return mz @ my @ mx


def trs(translate: Vec, rotate_deg: Vec, scale: float | Vec) -> np.ndarray:
    """4x4 world = T @ Rz @ Ry @ Rx @ S."""
    m = np.eye(4)
    m[:3, :3] = euler_xyz(rotate_deg) @ np.diag(np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,)))
    m[:3, 3] = np.asarray(translate, dtype=np.float64)
    return m


def look_at(eye: Vec, target: Vec, up: Vec = (0.0, 1.0, 0.0)) -> np.ndarray:
    """World -> view."""
    e = np.asarray(eye, dtype=np.float64)
    return look_at_rotation(e, target, up) @ translation(-e)


def look_at_rotation(eye: Vec, target: Vec, up: Vec = (0.0, 1.0, 0.0)) -> np.ndarray:
    """The rotation part of ``look_at``: camera-relative world (world - eye) -> view."""
    eye, target, up = (np.asarray(x, dtype=np.float64) for x in (eye, target, up))
    f = normalize(target - eye)
    if abs(float(np.dot(f, normalize(up)))) > 0.999:  # looking along `up`: pick any other up vector
        up = np.array([0.0, 0.0, 1.0]) if abs(f[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    s = normalize(np.cross(f, up))
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    return m


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def ortho(left: float, right: float, bottom: float, top: float, near: float, far: float) -> np.ndarray:
    m = np.eye(4)
    m[0, 0], m[1, 1], m[2, 2] = 2 / (right - left), 2 / (top - bottom), -2 / (far - near)
    m[:3, 3] = -(right + left) / (right - left), -(top + bottom) / (top - bottom), -(far + near) / (far - near)
    return m


def relative_to(matrix: np.ndarray, origin: Vec) -> np.ndarray:
    """``matrix`` (which takes world points) as a matrix taking points relative to ``origin``:
    matrix @ T(origin), composed in float64 so the large translations cancel before any cast."""
    return np.asarray(matrix, dtype=np.float64) @ translation(origin)


def world_to_lattice(origin: Vec, voxel_size: float) -> np.ndarray:
    """World -> lattice coordinates (voxel units from the lattice's min corner)."""
    return scaling(1.0 / float(voxel_size)) @ translation(-np.asarray(origin, dtype=np.float64))


# Cube-map face directions and up vectors, in the order +X -X +Y -Y +Z -Z.
CUBE_FACES = (
    ((1, 0, 0), (0, -1, 0)), ((-1, 0, 0), (0, -1, 0)), ((0, 1, 0), (0, 0, 1)),
    ((0, -1, 0), (0, 0, -1)), ((0, 0, 1), (0, -1, 0)), ((0, 0, -1), (0, -1, 0)),
)
