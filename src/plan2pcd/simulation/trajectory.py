"""Trajectories of the simulated robot: test points visited in order, or a path of via points; their poses
sampled at the LiDAR's rate and checked clear of the scene's solids."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import Field, model_validator

from plan2pcd.errors import ParameterError
from plan2pcd.geometry.transforms import matrix_from_xyzrpy
from plan2pcd.simulation.base import FloatArray, SimModel, load_model
from plan2pcd.simulation.lidar import Lidar
from plan2pcd.simulation.scene import Scene
from plan2pcd.validation import validated

MAX_POSES = 1_000_000  # a day's drive at 10 Hz is 864,000 scans; more is a mistyped dwell or speed


class TestPointsTrajectory(SimModel):
    """Visit the scene's test points in ``order``, staying ``dwell_s`` at each, moving at ``speed_m_s``."""

    __test__ = False  # not a test class, despite its name

    order: list[str]
    dwell_s: Annotated[float, Field(ge=0)] = 10.0
    speed_m_s: Annotated[float, Field(gt=0)] = 0.5


class ViaPoint(SimModel):
    x: float
    y: float
    speed_m_s: Annotated[float, Field(gt=0)]


class PathTrajectory(SimModel):
    """Drive through via points (heading along the path), at the speed given at each, interpolated."""

    via: list[ViaPoint]

    @model_validator(mode="after")
    def _check(self) -> PathTrajectory:
        if len(self.via) < 2:
            raise ValueError("a path needs two or more via points")
        return self


class Trajectory(SimModel):
    test_points: TestPointsTrajectory | None = None
    path: PathTrajectory | None = None

    @model_validator(mode="after")
    def _one(self) -> Trajectory:
        if (self.test_points is None) == (self.path is None):
            raise ValueError("give either test_points or path")
        return self


def trajectory_from_options(order: str | None, dwell_s: float, speed_m_s: float, path: str | Path | None) -> Trajectory:
    """A trajectory from the command line: test points in order (``C,F,B,E,A,D``) or a trajectory YAML."""
    if (order is None) == (path is None):
        raise ParameterError("expected --test-points ORDER or --trajectory FILE (one of them)")
    if path is not None:
        return load_model(Trajectory, path, "trajectory")
    names = [n.strip() for n in str(order).split(",") if n.strip()]
    data = {"test_points": {"order": names, "dwell_s": dwell_s, "speed_m_s": speed_m_s}}
    return validated(Trajectory, data, "invalid trajectory: ", skip=1)  # a NaN --dwell is an error line, not a crash


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def trajectory_poses(traj: Trajectory, scene: Scene, rate_hz: float) -> float:
    """About how many poses :func:`sample_trajectory` makes (counted without making them)."""
    if traj.test_points is not None:
        tp = traj.test_points
        pts = [scene.test_points[n] for n in tp.order if n in scene.test_points]
        dwell = len(pts) * max(1.0, tp.dwell_s * rate_hz)
        return dwell + sum(math.hypot(b[0] - a[0], b[1] - a[1]) / tp.speed_m_s * rate_hz
                           for a, b in itertools.pairwise(pts))  # fmt: skip
    assert traj.path is not None
    return 1 + sum(math.hypot(b.x - a.x, b.y - a.y) / min(a.speed_m_s, b.speed_m_s) * rate_hz
                   for a, b in itertools.pairwise(traj.path.via))  # fmt: skip


def sample_trajectory(traj: Trajectory, scene: Scene, rate_hz: float) -> tuple[FloatArray, FloatArray]:
    """Times (s from 0) and planar poses (x, y, yaw in radians) of the robot at ``rate_hz``."""
    dt = 1.0 / rate_hz
    poses = trajectory_poses(traj, scene, rate_hz)
    if poses > MAX_POSES:
        raise ParameterError(f"expected a trajectory of at most {MAX_POSES:,} scans, got one of about "
                             f"{poses:,.0f} ({poses / rate_hz:,.0f} s at {rate_hz:g} Hz): check the dwell and the "
                             "speeds")  # fmt: skip
    out: list[tuple[float, float, float]] = []
    if traj.test_points is not None:
        tp = traj.test_points
        missing = [n for n in tp.order if n not in scene.test_points]
        if missing:
            have = ", ".join(scene.test_points) or "none"
            raise ParameterError(f"test points {', '.join(missing)} are not in the scene (it has {have})")
        pts = [scene.test_points[n] for n in tp.order]
        for k, (x, y, yaw_deg) in enumerate(pts):
            yaw = math.radians(yaw_deg)
            out += [(x, y, yaw)] * max(1, round(tp.dwell_s * rate_hz))
            if k + 1 < len(pts):
                nx, ny, nyaw_deg = pts[k + 1]
                dist = math.hypot(nx - x, ny - y)
                steps = max(1, round(dist / tp.speed_m_s * rate_hz))
                dyaw = _wrap(math.radians(nyaw_deg) - yaw)
                for s in range(1, steps):
                    f = s / steps
                    out.append((x + (nx - x) * f, y + (ny - y) * f, yaw + dyaw * f))
    else:
        assert traj.path is not None
        via = traj.path.via
        for a, b in itertools.pairwise(via):
            seg = math.hypot(b.x - a.x, b.y - a.y)
            yaw = math.atan2(b.y - a.y, b.x - a.x)
            along = 0.0
            while along < seg:
                f = along / seg
                out.append((a.x + (b.x - a.x) * f, a.y + (b.y - a.y) * f, yaw))
                along += (a.speed_m_s + (b.speed_m_s - a.speed_m_s) * f) * dt
        out.append((via[-1].x, via[-1].y, out[-1][2]))
    arr = np.array(out, dtype=np.float64)
    return np.arange(len(arr), dtype=np.float64) * dt, arr


def check_clear(scene: Scene, times: FloatArray, planar: FloatArray, height_m: float, margin_m: float = 0.1) -> None:
    """Refuse a trajectory whose sensor passes through a solid of the scene (a wall, a machine ...): at a
    sampled pose, or on the straight way between two consecutive poses (a fast drive past a thin wall samples
    poses on both sides of it and none inside)."""
    solids = [(w.name or "a wall", w.rect_m, 0.0, w.height_m) for w in scene.walls]
    solids += [(b.name or "a box", b.rect_m, b.z0_m, b.z0_m + b.height_m) for b in scene.boxes]
    solids = [s for s in solids if s[2] <= height_m <= s[3]]
    names = {tuple(v): k for k, v in scene.test_points.items()}
    for name, (x0, y0, x1, y1), _, _ in solids:
        hit = ((planar[:, 0] > x0 - margin_m) & (planar[:, 0] < x1 + margin_m) & (planar[:, 1] > y0 - margin_m)
               & (planar[:, 1] < y1 + margin_m))  # fmt: skip
        if hit.any():
            k = int(np.argmax(hit))
            x, y, yaw = planar[k]
            tp = names.get((float(x), float(y), round(math.degrees(yaw), 9)))
            where = f"test point {tp}" if tp else f"the trajectory at t = {times[k]:.1f} s"
            raise ParameterError(f"{where} ({x:.2f}, {y:.2f}) is inside {name} ({x0:g}..{x1:g}, {y0:g}..{y1:g} m)")
    if len(planar) < 2:
        return
    start, step = planar[:-1, :2], np.diff(planar[:, :2], axis=0)
    for name, (x0, y0, x1, y1), _, _ in solids:
        enter = segments_entering(start, step, (x0 - margin_m, y0 - margin_m, x1 + margin_m, y1 + margin_m))
        if np.isfinite(enter).any():
            k = int(np.argmax(np.isfinite(enter)))
            x, y = start[k] + enter[k] * step[k]
            raise ParameterError(
                f"the trajectory between t = {times[k]:.1f} and {times[k + 1]:.1f} s runs through {name} "
                f"({x0:g}..{x1:g}, {y0:g}..{y1:g} m), entering it at ({x:.2f}, {y:.2f}): expected a way clear of "
                "walls and objects (a slower speed, or via points around it)"
            )


def segments_entering(start: FloatArray, step: FloatArray, rect: tuple[float, float, float, float]) -> FloatArray:
    """For each segment ``start + t * step`` (t in 0..1), the first t at which it is inside the open rectangle
    (x0, y0, x1, y1), or infinity when it never is (the slab test, all segments at once)."""
    lo, hi = np.array(rect[:2]), np.array(rect[2:])
    t_in = np.zeros(len(start))
    t_out = np.ones(len(start))
    for axis in (0, 1):
        p, d = start[:, axis], step[:, axis]
        moving = d != 0
        with np.errstate(divide="ignore", invalid="ignore"):
            a, b = (lo[axis] - p) / d, (hi[axis] - p) / d
        near, far = np.where(moving, np.minimum(a, b), -np.inf), np.where(moving, np.maximum(a, b), np.inf)
        still_outside = ~moving & ((p <= lo[axis]) | (p >= hi[axis]))  # parallel to this slab and out of it
        t_in = np.maximum(t_in, near)
        t_out = np.minimum(t_out, np.where(still_outside, -np.inf, far))
    return np.where(t_in < t_out, t_in, np.inf)


def sensor_poses(planar: FloatArray, lidar: Lidar) -> list[FloatArray]:
    """``T_map_sensor`` of each planar robot pose, the sensor ``mount_height_m`` above the floor."""
    return [matrix_from_xyzrpy(x, y, lidar.mount_height_m, 0.0, 0.0, yaw) for x, y, yaw in planar]
