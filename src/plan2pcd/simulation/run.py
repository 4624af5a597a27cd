"""Simulating a drive: scans cast along a trajectory, the map a robot would make of them, and the files
``plan2pcd simulate`` writes (a bag or PCD folder, TUM ground truth and the LiDAR map)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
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
from plan2pcd.localization.ndt import VoxelCentroids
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


Cloud = tuple[npt.NDArray[np.float32], npt.NDArray[np.uint16]]  # a scan's points (sensor frame) and rings


def cast_scans(scene: Scene, lidar: Lidar, traj: Trajectory,
               seed: int = 0) -> tuple[FloatArray, list[FloatArray], Iterator[Cloud]]:  # fmt: skip
    """The stamps (s) and true poses (``T_map_sensor``) of a drive, checked clear of the scene, and its scans,
    cast one batch at a time as the iterator is read (a drive of any length in the memory of one batch)."""
    times, planar = sample_trajectory(traj, scene, lidar.rate_hz)
    check_clear(scene, times, planar, lidar.mount_height_m)
    poses = sensor_poses(planar, lidar)
    return times, poses, Raycaster(scene, lidar).scans(poses, np.random.default_rng(seed))


def simulate_scans(scene: Scene, lidar: Lidar, traj: Trajectory, seed: int = 0) -> Simulation:
    """Cast a scan at every pose of the trajectory, all held in memory (for short drives and experiments;
    :func:`simulate` streams them to its files instead)."""
    times, poses, stream = cast_scans(scene, lidar, traj, seed)
    scans, rings = [], []
    for pts, ring in stream:
        scans.append(pts)
        rings.append(ring)
    return Simulation(times, poses, scans, rings)


def lidar_map(sim: Simulation, voxel_m: float = 0.2) -> FloatArray:
    """The map a robot driving the trajectory would make: scans at their true poses, voxel filtered."""
    acc = VoxelCentroids(voxel_m)
    for T_map_sensor, scan in zip(sim.poses, sim.scans, strict=True):
        acc.add(transform_points(T_map_sensor, scan.astype(np.float64)))
    return acc.centroids()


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
    progress: Callable[[int, int], None] | None = None,
) -> SimulationReport:
    """Simulate scans along a trajectory and write them: a ROS 2 bag (mcap) with PointCloud2 on ``topic``
    (``fmt="bag"``) or a folder of PCD files (``fmt="pcd"``), the true poses as ``ground_truth.tum``, and the
    map a robot would have made (``lidar_map.pcd``, scans at their true poses voxel filtered). An output that
    exists is an :class:`OutputError` unless ``force``. Scans are written as they are cast, so memory does not
    grow with the drive's length; ``scans_per_s`` counts casting and writing. ``progress(done, total)`` is
    called after each scan."""

    form = recording_format(fmt)
    sc = load_scene(scene) if not isinstance(scene, Scene) else scene
    out = Path(out_dir)
    names = ["scans" if form is RecordingFormat.PCD else "bag", "ground_truth.tum"]
    names += ["lidar_map.pcd"] if lidar_map_voxel_m else []
    data_path, gt_path, map_path = out / names[0], out / "ground_truth.tum", out / "lidar_map.pcd"
    times, poses, stream = cast_scans(sc, lidar, trajectory, seed)  # the drive is checked before any file
    stamps = T0_S + times
    acc = VoxelCentroids(lidar_map_voxel_m) if lidar_map_voxel_m else None
    with staged_outputs(out, names, force) as stage:  # the old run stays whole until the new one is
        t0 = time.perf_counter()

        def cast() -> Iterator[Cloud]:
            # Each scan goes to the file as it is cast, and into the LiDAR map's voxel sums: no scan is kept.
            for k, (T_map_sensor, (pts, ring)) in enumerate(zip(poses, stream, strict=True)):
                if acc is not None:
                    acc.add(transform_points(T_map_sensor, pts.astype(np.float64)))
                yield pts, ring
                if progress is not None:
                    progress(k + 1, len(poses))

        if form is RecordingFormat.BAG:
            write_bag(stage / names[0], stamps, cast(), topic=topic)
        else:
            write_pcd_folder(stage / names[0], stamps, (pts for pts, _ in cast()))
        elapsed = time.perf_counter() - t0
        write_tum(stage / "ground_truth.tum", stamps, poses)
        if acc is not None:
            write_pcd(stage / "lidar_map.pcd", acc.centroids())
    return SimulationReport(len(poses), float(times[-1]) if len(times) else 0.0,
                            len(poses) / elapsed if elapsed else 0.0, data_path, gt_path,
                            map_path if lidar_map_voxel_m else None)  # fmt: skip
