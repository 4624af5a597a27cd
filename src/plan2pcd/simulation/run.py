"""Simulating a drive: scans cast along a trajectory, the map a robot would make of them, and the files
``plan2pcd simulate`` writes (a bag or PCD folder, TUM ground truth and the LiDAR map)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from plan2pcd.errors import ParameterError
from plan2pcd.geometry.transforms import transform_points
from plan2pcd.io.outputs import staged_outputs
from plan2pcd.io.pcd import write_pcd
from plan2pcd.io.recordings import T0_S, write_bag, write_pcd_folder, write_tum
from plan2pcd.localization.ndt import voxel_filter
from plan2pcd.modes import RecordingFormat
from plan2pcd.simulation.base import FloatArray
from plan2pcd.simulation.lidar import VLP16, Lidar
from plan2pcd.simulation.raycast import Raycaster
from plan2pcd.simulation.scene import Scene, load_scene
from plan2pcd.simulation.trajectory import Trajectory, check_clear, sample_trajectory, sensor_poses


@dataclass(frozen=True)
class Simulation:
    """Scans (sensor frame), their stamps (s) and true poses (``T_map_sensor`` of each scan)."""

    stamps: FloatArray
    poses: list[FloatArray]
    scans: list[npt.NDArray[np.float32]]
    rings: list[npt.NDArray[np.uint16]]


def simulate_scans(scene: Scene, lidar: Lidar, traj: Trajectory, seed: int = 0) -> Simulation:
    """Cast a scan at every pose of the trajectory."""
    times, planar = sample_trajectory(traj, scene, lidar.rate_hz)
    check_clear(scene, times, planar, lidar.mount_height_m)
    poses = sensor_poses(planar, lidar)
    rc = Raycaster(scene, lidar)
    rng = np.random.default_rng(seed)
    scans, rings = [], []
    for pts, ring in rc.scans(poses, rng):
        scans.append(pts)
        rings.append(ring)
    return Simulation(times, poses, scans, rings)


def lidar_map(sim: Simulation, voxel_m: float = 0.2) -> FloatArray:
    """The map a robot driving the trajectory would make: scans at their true poses, voxel filtered."""
    # The NDT module (numba) and the writers (rosbags, pypcd4) are imported inside the functions, not at the top,
    # so that importing this module stays fast.

    in_map = [
        transform_points(T_map_sensor, scan.astype(np.float64))
        for T_map_sensor, scan in zip(sim.poses, sim.scans, strict=True)
    ]
    return voxel_filter(np.concatenate(in_map), voxel_m)


@dataclass(frozen=True)
class SimulationReport:
    """What ``simulate`` wrote."""

    scans: int
    duration_s: float
    scans_per_s: float
    output: Path
    ground_truth: Path
    lidar_map: Path | None

    def to_dict(self) -> dict[str, Any]:
        return {"scans": self.scans, "duration_s": self.duration_s, "scans_per_s": self.scans_per_s,
                "output": str(self.output), "ground_truth": str(self.ground_truth),
                "lidar_map": str(self.lidar_map) if self.lidar_map is not None else None}  # fmt: skip


def recording_format(fmt: RecordingFormat | str) -> RecordingFormat:
    """A recording format by its name (bag or pcd), or a :class:`ParameterError` listing them."""
    try:
        return RecordingFormat(fmt)
    except ValueError:
        names = " or ".join(f.value for f in RecordingFormat)
        raise ParameterError(f"expected the output format {names}, got {fmt!r}") from None


def simulate(
    scene: Scene | str | Path,
    out_dir: str | Path,
    *,
    trajectory: Trajectory,
    lidar: Lidar = VLP16,
    fmt: RecordingFormat | str = RecordingFormat.BAG,
    seed: int = 0,
    lidar_map_voxel_m: float | None = 0.2,
    topic: str = "/points_raw",
    force: bool = False,
    progress: Any = None,
) -> SimulationReport:
    """Simulate scans along a trajectory and write them: a ROS 2 bag (mcap) with PointCloud2 on ``topic``
    (``fmt="bag"``) or a folder of PCD files (``fmt="pcd"``), the true poses as ``ground_truth.tum``, and the
    map a robot would have made (``lidar_map.pcd``, scans at their true poses voxel filtered). An output that
    exists is an :class:`OutputError` unless ``force``."""

    form = recording_format(fmt)
    sc = load_scene(scene) if not isinstance(scene, Scene) else scene
    out = Path(out_dir)
    names = ["scans" if form is RecordingFormat.PCD else "bag", "ground_truth.tum"]
    names += ["lidar_map.pcd"] if lidar_map_voxel_m else []
    data_path, gt_path, map_path = out / names[0], out / "ground_truth.tum", out / "lidar_map.pcd"
    with staged_outputs(out, names, force) as stage:  # the old run stays whole until the new one is
        t0 = time.perf_counter()
        sim = simulate_scans(sc, lidar, trajectory, seed)
        elapsed = time.perf_counter() - t0
        stamps = T0_S + sim.stamps
        if form is RecordingFormat.BAG:
            write_bag(stage / names[0], stamps, sim.scans, sim.rings, topic=topic)
        else:
            write_pcd_folder(stage / names[0], stamps, sim.scans)
        write_tum(stage / "ground_truth.tum", stamps, sim.poses)
        if lidar_map_voxel_m:
            write_pcd(stage / "lidar_map.pcd", lidar_map(sim, lidar_map_voxel_m))
    return SimulationReport(len(sim.scans), float(sim.stamps[-1]) if len(sim.stamps) else 0.0,
                            len(sim.scans) / elapsed if elapsed else 0.0, data_path, gt_path,
                            map_path if lidar_map_voxel_m else None)  # fmt: skip
