"""Rigid transforms as 4x4 matrices, named by frames: ``T_map_sensor`` takes sensor coordinates to the map.

Poses as (x, y, z, roll, pitch, yaw) follow ROS and Autoware: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from plan2pcd.errors import ParameterError

Matrix4 = npt.NDArray[np.float64]


def rot_x(a: float) -> npt.NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> npt.NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> npt.NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def matrix_from_xyzrpy(x: float, y: float, z: float, roll: float, pitch: float, yaw: float) -> Matrix4:
    """4x4 transform of a pose; angles in radians, ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    t = np.eye(4)
    t[:3, :3] = rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)
    t[:3, 3] = (x, y, z)
    return t


def xyzrpy_from_matrix(t: Matrix4) -> tuple[float, float, float, float, float, float]:
    """(x, y, z, roll, pitch, yaw) of a 4x4 transform, the inverse of :func:`matrix_from_xyzrpy`."""
    r = t[:3, :3]
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    roll = math.atan2(r[2, 1], r[2, 2])
    yaw = math.atan2(r[1, 0], r[0, 0])
    return (float(t[0, 3]), float(t[1, 3]), float(t[2, 3]), roll, pitch, yaw)


def parse_pose(text: str, degrees: bool = True) -> Matrix4:
    """``"x,y,z,roll,pitch,yaw"`` (angles in degrees unless ``degrees=False``), or ``"x,y,yaw"``."""
    try:
        v = [float(p) for p in text.replace(",", " ").split()]
    except ValueError:
        v = []
    if len(v) == 3:
        v = [v[0], v[1], 0.0, 0.0, 0.0, v[2]]
    if len(v) != 6 or not all(math.isfinite(a) for a in v):
        raise ParameterError(f"expected a pose as x,y,z,roll,pitch,yaw (or x,y,yaw), got {text!r}")
    if degrees:
        v[3:] = [math.radians(a) for a in v[3:]]
    return matrix_from_xyzrpy(*v)


def pose_from_at(x: float, y: float, yaw_deg: float, z: float = 0.0) -> Matrix4:
    """A pose on the floor from a position and a heading in degrees (a scan's rough place in a map)."""
    return matrix_from_xyzrpy(x, y, z, 0.0, 0.0, math.radians(yaw_deg))


def parse_at(text: str, z: float = 0.0) -> Matrix4:
    """``"x,y,yaw"`` (metres, degrees) at height ``z`` as a pose, or a :class:`ParameterError`."""
    try:
        v = [float(p) for p in text.replace(",", " ").split()]
    except ValueError:
        v = []
    if len(v) != 3 or not all(math.isfinite(a) for a in v):
        raise ParameterError(f"expected a rough pose as x,y,yaw (metres, degrees), got {text!r}")
    if not math.isfinite(z):
        raise ParameterError(f"expected a finite height of the scan's origin (--z), got {z}")
    return pose_from_at(v[0], v[1], v[2], z)


def check_transform(t: Sequence[Sequence[float]] | npt.ArrayLike, name: str = "transform") -> Matrix4:
    """A valid rigid transform as a float64 4x4 array, or a :class:`ParameterError` saying what is wrong."""
    m = np.asarray(t, dtype=np.float64)
    if m.shape != (4, 4):
        raise ParameterError(f"{name} must be a 4x4 matrix, got shape {m.shape}")
    if not np.isfinite(m).all():
        raise ParameterError(f"{name} has NaN or infinite entries")
    if not np.allclose(m[3], [0, 0, 0, 1], atol=1e-9):
        raise ParameterError(f"{name} must have a last row of 0 0 0 1, got {m[3].tolist()}")
    r = m[:3, :3]
    err = float(np.abs(r.T @ r - np.eye(3)).max())
    if err > 1e-4 or np.linalg.det(r) < 0:
        raise ParameterError(f"{name} is not a rigid transform: its rotation is not orthonormal (error {err:.2g})")
    return m


def transform_points(t: Matrix4, points: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """``(N, 3)`` points mapped by a 4x4 transform."""
    return np.asarray(points @ t[:3, :3].T + t[:3, 3], dtype=np.float64)


def pose_error(t_est: Matrix4, t_true: Matrix4) -> tuple[float, float]:
    """Translation (metres) and rotation (degrees) of ``inv(t_true) @ t_est``."""
    d = np.linalg.inv(t_true) @ t_est
    r = d[:3, :3]
    # atan2 of the rotation's sine and cosine: acos of the cosine alone loses small angles (a float rotation
    # off by 1e-7 read as 0.014 degrees).
    sine = math.hypot(r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]) / 2.0
    angle = math.degrees(math.atan2(sine, (np.trace(r) - 1.0) / 2.0))
    return float(np.linalg.norm(d[:3, 3])), angle
