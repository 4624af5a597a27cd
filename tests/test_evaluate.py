from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("open3d")

from plan2pcd.bags import read_tum, write_tum
from plan2pcd.errors import InputError, ParameterError
from plan2pcd.evaluate import FailureRules, evaluate, interpolate_poses
from plan2pcd.sim import Box, Scene, TestPointsTrajectory, Trajectory, Wall, simulate
from plan2pcd.transforms import matrix_from_xyzrpy

SCENE = Scene(
    walls=[Wall(rect_m=(0, 0, 12, 0.2)), Wall(rect_m=(0, 8.8, 12, 9)), Wall(rect_m=(0, 0.2, 0.2, 8.8)),
           Wall(rect_m=(11.8, 0.2, 12, 8.8)), Wall(rect_m=(4, 3, 4.5, 6))],
    boxes=[Box(rect_m=(8, 2, 9, 3), height_m=1.5)],
    test_points={"A": (2.0, 7.0, 0.0), "B": (9.0, 6.5, 90.0)},
)  # fmt: skip


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> dict:
    d = tmp_path_factory.mktemp("eval")
    traj = Trajectory(test_points=TestPointsTrajectory(order=["A", "B"], dwell_s=1.0, speed_m_s=1.0))
    rep = simulate(SCENE, d / "sim", trajectory=traj, fmt="bag", seed=1)
    from plan2pcd.pcd import read_pcd, write_pcd

    lidar = read_pcd(rep.lidar_map).points
    write_pcd(d / "shifted.pcd", lidar + np.array([0.7, 0.0, 0.0]))  # a map 0.7 m off: localizes 0.7 m off
    ev = evaluate([rep.lidar_map, d / "shifted.pcd"], rep.output, d / "out", ground_truth=rep.ground_truth,
                  names=["lidar", "shifted"], rules=FailureRules(max_error_m=0.3))  # fmt: skip
    return {"dir": d, "rep": rep, "ev": ev}


def test_lidar_map_localizes_to_the_centimetre(run) -> None:
    s = {x["map"]: x for x in run["ev"].summary}
    assert s["lidar"]["frames"] == run["rep"].scans
    assert s["lidar"]["error_m_median"] < 0.02 and s["lidar"]["failures"] == 0
    assert s["lidar"]["tp_mean"] > 1.5 and s["lidar"]["frames_per_s"] > 0  # speed: benchmarks/bench_sim.py


def test_an_offset_map_is_caught_as_failing(run) -> None:
    s = {x["map"]: x for x in run["ev"].summary}
    # NDT either follows the shifted map (0.7 m off) or loses it (farther): either way, far off and caught.
    assert s["shifted"]["error_m_median"] > 0.5
    assert s["shifted"]["failures"] > 0.8 * s["shifted"]["frames"]  # all but the first frames, which start right


def test_outputs_are_written(run) -> None:
    out = run["dir"] / "out"
    for name in ("summary.md", "summary.json", "frames_lidar.csv", "frames_shifted.json", "tp.png", "error.png",
                 "top_lidar.png"):  # fmt: skip
        assert (out / name).is_file(), name
    frames = json.loads((out / "frames_lidar.json").read_text())
    assert {"stamp", "tp", "nvtl", "iterations", "ms", "error_m", "failed"} <= set(frames[0])
    assert "| lidar |" in (out / "summary.md").read_text()


def test_deterministic(run, tmp_path: Path) -> None:
    rep = run["rep"]
    ev = evaluate([rep.lidar_map], rep.output, tmp_path, ground_truth=rep.ground_truth, plots=False)
    a = [f.x for f in ev.frames["lidar_map"]]
    b = [f.x for f in run["ev"].frames["lidar"]]
    assert a == b


def test_ground_truth_must_cover_the_scans(run, tmp_path: Path) -> None:
    rep = run["rep"]
    stamps, poses = read_tum(rep.ground_truth)
    write_tum(tmp_path / "short.tum", stamps[:5], poses[:5])
    with pytest.raises(InputError, match="ground truth covers"):
        evaluate([rep.lidar_map], rep.output, tmp_path / "o", ground_truth=tmp_path / "short.tum")
    with pytest.raises(InputError, match="no sensor_msgs/PointCloud2 messages on /nope"):
        evaluate([rep.lidar_map], rep.output, tmp_path / "o", topic="/nope", ground_truth=rep.ground_truth)
    with pytest.raises(ParameterError, match="initial pose"):
        evaluate([rep.lidar_map], rep.output, tmp_path / "o")


def test_results_for_earlier_maps_are_kept(run, tmp_path: Path) -> None:
    rep = run["rep"]
    with pytest.raises(InputError, match="not found"):
        evaluate([rep.lidar_map, tmp_path / "missing.pcd"], rep.output, tmp_path / "o", ground_truth=rep.ground_truth,
                 plots=False)  # fmt: skip
    assert (tmp_path / "o" / "frames_lidar_map.csv").is_file() and (tmp_path / "o" / "summary.md").is_file()


def test_interpolate_poses() -> None:
    a, b = matrix_from_xyzrpy(0, 0, 0, 0, 0, 0), matrix_from_xyzrpy(2, 0, 0, 0, 0, np.pi / 2)
    mid = interpolate_poses(np.array([0.0, 1.0]), [a, b], np.array([0.5]))[0]
    np.testing.assert_allclose(mid, matrix_from_xyzrpy(1, 0, 0, 0, 0, np.pi / 4), atol=1e-9)
