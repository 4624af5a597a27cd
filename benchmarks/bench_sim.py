"""Benchmark: simulation and evaluation speed on the bundled factory, and the survey build.

Prints VLP-16 scans simulated per second (beside the rate of Open3D's ray casting alone on the same rays, in
the same run), scans evaluated per second per map (Autoware's NDT defaults), and the time of building the
bundled factory with ``--walls survey`` (beside the same build with ``--walls fill``).

Run: ``.venv/bin/python benchmarks/bench_sim.py``.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from plan2pcd import build_map, load_recipe
from plan2pcd.evaluation.sequence import localize_sequence
from plan2pcd.localization.config import NdtConfig
from plan2pcd.localization.matcher import NdtMatcher, prepare_scan
from plan2pcd.modes import WallMode
from plan2pcd.sample import sample_path
from plan2pcd.simulation.lidar import VLP16
from plan2pcd.simulation.raycast import Raycaster
from plan2pcd.simulation.scene import load_scene
from plan2pcd.simulation.trajectory import TestPointsTrajectory, Trajectory, sample_trajectory, sensor_poses
from plan2pcd.validation import revised


def main() -> None:
    scene = load_scene(sample_path("factory_scene.yaml"))
    traj = Trajectory(test_points=TestPointsTrajectory(order=list("CFBEAD"), dwell_s=3.0, speed_m_s=1.0))
    _, planar = sample_trajectory(traj, scene, VLP16.rate_hz)
    poses = sensor_poses(planar, VLP16)
    rc = Raycaster(scene, VLP16)
    rng = np.random.default_rng(0)
    t = time.perf_counter()
    scans = [pts for pts, _ in rc.scans(poses, rng)]
    sim_rate = len(scans) / (time.perf_counter() - t)
    import open3d as o3d

    d = rc.directions.astype(np.float32)
    rays = np.empty((16, len(d), 6), dtype=np.float32)
    for k, p in enumerate(poses[:16]):
        rays[k, :, :3] = p[:3, 3]
        rays[k, :, 3:] = d @ p[:3, :3].T.astype(np.float32)
    tensor = o3d.core.Tensor(rays.reshape(-1, 6))
    rc._scene.cast_rays(tensor)
    t = time.perf_counter()
    for _ in range(5):
        rc._scene.cast_rays(tensor)
    cast_rate = 16 * 5 / (time.perf_counter() - t)
    print(f"simulation: {len(scans):,} VLP-16 scans ({np.mean([len(s) for s in scans]):,.0f} points each): "
          f"{sim_rate:.0f} scans/s (target >= 200); Open3D ray casting alone: {cast_rate:.0f} scans/s; "
          f"ratio {sim_rate / cast_rate:.2f}")  # fmt: skip

    recipe = load_recipe(sample_path("factory_recipe.yaml"))
    fill_t, survey_t = [], []
    for _ in range(3):
        t = time.perf_counter()
        build_map(recipe)
        fill_t.append(time.perf_counter() - t)
        r = revised(recipe, sampling={"walls": WallMode.SURVEY})
        t = time.perf_counter()
        survey = build_map(r)
        survey_t.append(time.perf_counter() - t)
    print(
        f"bundled factory, --walls survey: median {statistics.median(survey_t):.2f} s (target <= 5 s), "
        f"{survey.report.figures['survey_poses']} survey poses; --walls fill: {statistics.median(fill_t):.2f} s"
    )

    cfg = NdtConfig()
    for name, pts in (("survey 0.2 m", survey.points), ("fill 0.2 m", build_map(recipe).points)):
        m = NdtMatcher(pts, cfg)
        t = time.perf_counter()
        prepared = [prepare_scan(s.astype(np.float64), cfg) for s in scans]
        frames = localize_sequence(m, prepared, np.arange(len(scans)) * 0.1, poses[0], poses)
        rate = len(frames) / (time.perf_counter() - t)
        print(f"evaluation on the {name} map: {rate:.0f} scans/s, filter included (target >= 20 per map); "
              f"align median {statistics.median(f.ms for f in frames):.1f} ms")  # fmt: skip


if __name__ == "__main__":
    main()
