from __future__ import annotations

import json
from pathlib import Path
from typing import TypedDict

import numpy as np
import pytest

pytest.importorskip("open3d")

from plan2pcd.errors import InputError, OutputError, ParameterError, Plan2PcdError
from plan2pcd.evaluation.rules import FailureRules
from plan2pcd.evaluation.sequence import Evaluation, evaluate_maps, interpolate_poses
from plan2pcd.geometry.transforms import matrix_from_xyzrpy
from plan2pcd.io.recordings import read_tum, write_tum
from plan2pcd.simulation.run import SimulationReport, simulate
from plan2pcd.simulation.scene import Box, Scene, Wall
from plan2pcd.simulation.trajectory import TestPointsTrajectory, Trajectory

SCENE = Scene(
    walls=[Wall(rect_m=(0, 0, 12, 0.2)), Wall(rect_m=(0, 8.8, 12, 9)), Wall(rect_m=(0, 0.2, 0.2, 8.8)),
           Wall(rect_m=(11.8, 0.2, 12, 8.8)), Wall(rect_m=(4, 3, 4.5, 6))],
    boxes=[Box(rect_m=(8, 2, 9, 3), height_m=1.5)],
    test_points={"A": (2.0, 7.0, 0.0), "B": (9.0, 6.5, 90.0)},
)  # fmt: skip


class Run(TypedDict):
    dir: Path
    rep: SimulationReport
    ev: Evaluation


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    d = tmp_path_factory.mktemp("eval")
    traj = Trajectory(test_points=TestPointsTrajectory(order=["A", "B"], dwell_s=1.0, speed_m_s=1.0))
    rep = simulate(SCENE, d / "sim", trajectory=traj, fmt="bag", seed=1)
    from plan2pcd.io.pcd import read_pcd, write_pcd

    assert rep.lidar_map is not None
    lidar = read_pcd(rep.lidar_map).points
    write_pcd(d / "shifted.pcd", lidar + np.array([0.7, 0.0, 0.0]))  # a map 0.7 m off: localizes 0.7 m off
    ev = evaluate_maps([rep.lidar_map, d / "shifted.pcd"], rep.output, d / "out", ground_truth=rep.ground_truth,
                       names=["lidar", "shifted"], rules=FailureRules(max_error_m=0.3))  # fmt: skip
    return {"dir": d, "rep": rep, "ev": ev}


def test_lidar_map_localizes_to_the_centimetre(run: Run) -> None:
    s = {x["map"]: x for x in run["ev"].summary}
    assert s["lidar"]["frames"] == run["rep"].scans
    assert s["lidar"]["error_m_median"] < 0.02 and s["lidar"]["failures"] == 0
    assert s["lidar"]["tp_mean"] > 1.5  # speed is measured by benchmarks/bench_sim.py, not here


def test_errors_are_the_distance_to_the_ground_truth(run: Run) -> None:
    # Recomputed here from the TUM file and the frames' positions: the simulated scans are stamped at the true
    # poses, so each frame's error is its distance to the true pose at its stamp.
    stamps, poses = read_tum(run["rep"].ground_truth)
    truth = {round(float(t), 6): p[:3, 3] for t, p in zip(stamps, poses, strict=True)}
    for name, offset in (("lidar", 0.0), ("shifted", 0.7)):
        frames = run["ev"].frames[name]
        errs = np.array([np.linalg.norm(np.array([f.x, f.y, f.z]) - truth[round(f.stamp, 6)]) for f in frames])
        np.testing.assert_allclose([f.error_m for f in frames], errs, atol=1e-6)
        s = {x["map"]: x for x in run["ev"].summary}[name]
        assert s["error_m_median"] == pytest.approx(float(np.median(errs)), abs=1e-9)
        if offset:  # the map is 0.7 m off along x: a frame that follows it is 0.7 m off
            assert np.median(errs) >= offset - 0.05


def test_an_offset_map_is_caught_as_failing(run: Run) -> None:
    s = {x["map"]: x for x in run["ev"].summary}
    # NDT either follows the shifted map (0.7 m off) or loses it (farther): either way, far off and caught.
    assert s["shifted"]["error_m_median"] > 0.5
    assert s["shifted"]["failures"] > 0.8 * s["shifted"]["frames"]  # all but the first frames, which start right


def test_outputs_are_written(run: Run) -> None:
    out = run["dir"] / "out"
    for name in ("summary.md", "summary.json", "frames_lidar.csv", "frames_shifted.json", "tp.png", "error.png",
                 "top_lidar.png"):  # fmt: skip
        assert (out / name).is_file(), name
    frames = json.loads((out / "frames_lidar.json").read_text())
    assert {"stamp", "tp", "nvtl", "iterations", "ms", "error_m", "failed"} <= set(frames[0])
    assert "| lidar |" in (out / "summary.md").read_text()


def test_deterministic(run: Run, tmp_path: Path) -> None:
    rep = run["rep"]
    assert rep.lidar_map is not None
    ev = evaluate_maps([rep.lidar_map], rep.output, tmp_path, ground_truth=rep.ground_truth, plots=False)
    a = [f.x for f in ev.frames["lidar_map"]]
    b = [f.x for f in run["ev"].frames["lidar"]]
    assert a == b


def test_ground_truth_must_cover_the_scans(run: Run, tmp_path: Path) -> None:
    rep = run["rep"]
    assert rep.lidar_map is not None
    stamps, poses = read_tum(rep.ground_truth)
    write_tum(tmp_path / "short.tum", stamps[:5], poses[:5])
    with pytest.raises(InputError, match="ground truth covers"):
        evaluate_maps([rep.lidar_map], rep.output, tmp_path / "o", ground_truth=tmp_path / "short.tum")
    with pytest.raises(InputError, match="no sensor_msgs/PointCloud2 messages on /nope"):
        evaluate_maps([rep.lidar_map], rep.output, tmp_path / "o", topic="/nope", ground_truth=rep.ground_truth)
    with pytest.raises(ParameterError, match="initial pose"):
        evaluate_maps([rep.lidar_map], rep.output, tmp_path / "o")


@pytest.mark.parametrize("second", ["missing", "corrupt", "empty"])
def test_a_bad_later_map_stops_the_run_before_anything_is_written(run: Run, tmp_path: Path, second: str) -> None:
    rep = run["rep"]
    assert rep.lidar_map is not None
    raw = rep.lidar_map.read_bytes()
    bad = tmp_path / f"{second}.pcd"
    if second == "corrupt":
        bad.write_bytes(raw[: len(raw) // 2])  # the header declares more points than the data holds
    elif second == "empty":
        from plan2pcd.io.pcd import write_pcd

        write_pcd(bad, np.empty((0, 3)))
    with pytest.raises(Plan2PcdError):
        evaluate_maps([rep.lidar_map, bad], rep.output, tmp_path / "o", ground_truth=rep.ground_truth, plots=False)
    assert not (tmp_path / "o").exists()


def test_interpolate_poses() -> None:
    a, b = matrix_from_xyzrpy(0, 0, 0, 0, 0, 0), matrix_from_xyzrpy(2, 0, 0, 0, 0, np.pi / 2)
    mid = interpolate_poses(np.array([0.0, 1.0]), [a, b], np.array([0.5]))[0]
    np.testing.assert_allclose(mid, matrix_from_xyzrpy(1, 0, 0, 0, 0, np.pi / 4), atol=1e-9)


def test_earlier_results_are_kept_without_force(run: Run) -> None:
    rep, out = run["rep"], run["dir"] / "out"
    assert rep.lidar_map is not None
    before = (out / "summary.json").read_bytes()
    with pytest.raises(OutputError, match="holds earlier results; use --force"):
        evaluate_maps([rep.lidar_map], rep.output, out, ground_truth=rep.ground_truth, plots=False)
    assert (out / "summary.json").read_bytes() == before
    with pytest.raises(OutputError, match="got a file"):
        evaluate_maps([rep.lidar_map], rep.output, out / "summary.md", ground_truth=rep.ground_truth)


def test_autoware_judge_skips_near_scans_and_localizes_the_rest(run: Run, tmp_path: Path) -> None:
    from plan2pcd.io.recordings import read_scans
    from plan2pcd.localization.config import AutowareRules, NdtConfig
    from plan2pcd.localization.judge import preprocess

    rep = run["rep"]
    assert rep.lidar_map is not None
    cfg = NdtConfig.create(judge="autoware")  # resolution 2.0: at 1.0 no point can score the NVTL threshold 2.3
    with pytest.raises(ParameterError, match="cannot be met at resolution 1 m"):
        evaluate_maps([rep.lidar_map], rep.output, tmp_path / "one", ground_truth=rep.ground_truth,
                      config=NdtConfig.create(judge="autoware", resolution_m=1.0), plots=False)  # fmt: skip
    ev = evaluate_maps([rep.lidar_map], rep.output, tmp_path / "all", ground_truth=rep.ground_truth, config=cfg,
                       names=["lidar"], autoware=AutowareRules(required_distance_m=0.0, voxel_leaf_m=1.0),
                       plots=False)  # fmt: skip
    s = ev.summary[0]
    assert s["skipped"] == 0 and s["failures"] == 0 and s["error_m_median"] < 0.05
    # Autoware's 10 m: the scans whose farthest point (after its preprocessing) is nearer are skipped, no others.
    rules = AutowareRules()
    near = [float(np.linalg.norm(preprocess(p.astype(np.float64), rules, seed=k), axis=1).max()) < 10.0
            for k, (_, p) in enumerate(read_scans(rep.output, None))]  # fmt: skip
    ev = evaluate_maps([rep.lidar_map], rep.output, tmp_path / "ten", ground_truth=rep.ground_truth, config=cfg,
                       names=["lidar"], plots=False)  # fmt: skip
    assert [f.skipped for f in ev.frames["lidar"]] == near and any(near)
    assert all(f.failed for f in ev.frames["lidar"] if f.skipped)


def test_dask_evaluation_gives_the_same_frames(run: Run, tmp_path: Path) -> None:
    from dataclasses import asdict, replace

    from distributed import LocalCluster

    rep = run["rep"]
    assert rep.lidar_map is not None
    here = evaluate_maps([rep.lidar_map], rep.output, tmp_path / "here", ground_truth=rep.ground_truth,
                         names=["lidar"], plots=False)  # fmt: skip
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        there = evaluate_maps([rep.lidar_map], rep.output, tmp_path / "there", ground_truth=rep.ground_truth,
                              names=["lidar"], plots=False, scheduler=cluster.scheduler_address)  # fmt: skip
    same = [asdict(replace(f, ms=0.0)) for f in here.frames["lidar"]]
    assert [asdict(replace(f, ms=0.0)) for f in there.frames["lidar"]] == same
