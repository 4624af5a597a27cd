"""The autoware judge: ndt_omp's voxel covariances and steps, ndt_scan_matcher's preprocessing and rules; the pcl
judge's degenerate voxels as PCL 1.13 keeps them."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from plan2pcd import build_map
from plan2pcd.cli import main
from plan2pcd.errors import ParameterError
from plan2pcd.evaluation.assess import floor_places
from plan2pcd.geometry.transforms import matrix_from_xyzrpy, pose_error
from plan2pcd.io.pcd import write_pcd
from plan2pcd.localization.config import AutowareRules, NdtConfig
from plan2pcd.localization.judge import autoware_align, count_oscillation, estimate_covariance, preprocess
from plan2pcd.localization.matcher import NdtMatcher
from plan2pcd.localization.ndt import gauss_constants, voxel_gaussians
from plan2pcd.modes import CovarianceEstimation
from plan2pcd.simulation.lidar import VLP16
from plan2pcd.simulation.raycast import Raycaster
from tests.helpers import draw_walls

# A 30 x 20 m hall at 0.02 m/px with pillars and a partition: far walls beyond Autoware's required 10 m.
HALL = [(0, 0, 1500, 15), (0, 985, 1500, 1000), (0, 15, 15, 985), (1485, 15, 1500, 985), (400, 300, 425, 325),
        (900, 600, 925, 625), (600, 200, 610, 500), (1100, 150, 1125, 175)]  # fmt: skip
# A 6 x 5 m room: no wall 10 m away.
ROOM = [(0, 0, 300, 10), (0, 240, 300, 250), (0, 10, 10, 240), (290, 10, 300, 240), (100, 100, 115, 115)]


def _site(d: Path, rects: list[tuple[int, int, int, int]], size: tuple[int, int], at: tuple[float, float]
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    draw_walls(d / "plan.png", size, rects)
    res = build_map(d / "plan.png", metres_per_pixel=0.02, walls="survey", gap_m=0.2)
    _, model = floor_places(res.recipe, 2.0, 0.5)
    truth = matrix_from_xyzrpy(at[0], at[1], VLP16.mount_height_m, 0, 0, math.radians(25))
    return res.points, Raycaster(model, VLP16).scan(truth, np.random.default_rng(3)), truth


@pytest.fixture(scope="module")
def hall(tmp_path_factory: pytest.TempPathFactory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return _site(tmp_path_factory.mktemp("hall"), HALL, (1500, 1000), (12.0, 9.0))


def test_ndt_omp_covariance_starts_from_the_identity() -> None:
    rng = np.random.default_rng(0)
    pts = rng.normal([0.5, 0.5, 0.5], [0.2, 0.15, 0.1], (40, 3)).clip(0.01, 0.99)
    pts = pts.astype(np.float32).astype(np.float64)
    n, s = len(pts), pts.sum(axis=0)
    mu = s / n
    want_omp = ((np.eye(3) + pts.T @ pts - 2 * np.outer(s, mu)) / n + np.outer(mu, mu)) * (n - 1) / n
    want_pcl = np.cov(pts.T)
    omp = voxel_gaussians(pts, 1.0, style="ndt_omp")
    pcl = voxel_gaussians(pts, 1.0, style="pcl")
    np.testing.assert_allclose(omp.covs[0], want_omp, rtol=1e-9)
    np.testing.assert_allclose(pcl.covs[0], want_pcl, rtol=1e-9)
    np.testing.assert_allclose(omp.inv_covs[0], np.linalg.inv(want_omp), rtol=1e-8)
    with pytest.raises(ParameterError, match="voxel style"):
        voxel_gaussians(pts, 1.0, style="open3d")


def test_a_degenerate_voxel_stays_searchable_with_a_zero_inverse_as_pcl_keeps_it() -> None:
    rng = np.random.default_rng(1)
    spread = rng.uniform(0.05, 0.95, (30, 3)) + np.array([3.0, 0.0, 0.0])  # a well-formed voxel at x 3..4
    same = np.tile([0.5, 0.5, 0.5], (8, 1))  # 8 equal points: no covariance at all
    matcher = NdtMatcher(np.vstack([spread, same]), NdtConfig(resolution_m=1.0, leaf_m=0.0, threads=1))
    assert len(matcher.voxels) == 2
    zero = ~matcher.voxels.inv_covs.reshape(2, -1).any(axis=1)
    assert zero.sum() == 1
    # A point 0.3 m from the equal points scores -d1, the most a voxel gives: PCL's score there.
    d1, _ = gauss_constants(1.0, 0.55)
    s = matcher.score(np.array([[0.8, 0.5, 0.5]]), np.eye(4), prepared=True)
    assert s.points_with_voxel == 1
    assert s.transformation_probability == pytest.approx(-d1, rel=1e-12)


def test_autoware_judge_aligns_and_accepts(hall: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
    points, scan, truth = hall
    matcher = NdtMatcher(points, NdtConfig.create(judge="autoware"))
    assert matcher.config.resolution_m == 2.0 and matcher.config.leaf_m == 0.0  # ndt_scan_matcher's defaults
    start = truth @ matrix_from_xyzrpy(0.3, -0.2, 0, 0, 0, math.radians(2))
    result, verdict = autoware_align(matcher, scan, start, seed=0)
    assert result is not None
    dt, dr = pose_error(result.T_map_sensor, truth)
    assert dt < 0.1 and dr < 1.0, (dt, dr)
    assert verdict.accepted and verdict.reason == ""
    assert verdict.iteration_ok and verdict.iterations == result.iterations < 30
    assert verdict.score == result.nvtl > 2.3
    assert verdict.max_distance_m > 10.0
    assert verdict.scan_points <= 1500
    assert len(result.positions) == result.iterations + 1
    np.testing.assert_allclose(result.positions[0], start[:3, 3], atol=1e-6)
    # The same scan with a threshold it cannot meet: aligned, not published, and the verdict says why.
    strict = AutowareRules(nvtl_threshold=4.1)
    _, refused = autoware_align(matcher, scan, start, strict, seed=0)
    assert not refused.accepted and "score" in refused.reason


def test_autoware_steps_without_line_search_and_stops_on_the_first_short_step(
    hall: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> None:
    points, scan, truth = hall
    matcher = NdtMatcher(points, NdtConfig.create(judge="autoware", leaf_m=1.0, threads=1))
    start = truth @ matrix_from_xyzrpy(0.25, 0.0, 0, 0, 0, 0)
    result = matcher.align(scan, start)
    steps = np.linalg.norm(np.diff(result.positions, axis=0), axis=1)
    # ndt_omp's step is the Newton step clamped to [epsilon / 2, step_size]: never longer than 0.1 m (translation
    # is part of the 6D step) and every iteration but the last at least 0.01.
    assert steps.max() <= 0.1 + 1e-9
    assert result.converged and result.iterations < 30
    pcl = NdtMatcher(points, NdtConfig(resolution_m=2.0, leaf_m=1.0, threads=1)).align(scan, start)
    assert pcl.transformation_probability < result.transformation_probability  # ndt_omp's wider Gaussians


def test_required_distance_skips_a_small_room(tmp_path: Path) -> None:
    points, scan, truth = _site(tmp_path, ROOM, (300, 250), (3.0, 2.5))
    matcher = NdtMatcher(points, NdtConfig.create(judge="autoware"))
    result, verdict = autoware_align(matcher, scan, truth)
    assert result is None and verdict.skipped and verdict.max_distance_m < 10.0
    assert "required_distance" in verdict.reason
    result, verdict = autoware_align(matcher, scan, truth, AutowareRules(required_distance_m=0.0))
    assert result is not None and not verdict.skipped


def test_count_oscillation_counts_the_longest_run_of_reversals() -> None:
    zigzag = [[0, 0, 0], [1, 0, 0], [0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 1, 0], [0, 2, 0]]
    assert count_oscillation(zigzag) == 3
    assert count_oscillation([[k, 0, 0] for k in range(10)]) == 0
    assert count_oscillation([[0, 0, 0], [0, 0, 0], [0, 0, 0]]) == 0  # no movement is no reversal


def test_preprocessing_crops_voxelizes_and_samples_repeatably() -> None:
    rng = np.random.default_rng(2)
    pts = np.vstack([rng.uniform(-60, 60, (20000, 3)) * [1, 1, 0.2], [[150.0, 0, 0], [0, 0, 80.0]]])
    rules = AutowareRules(voxel_leaf_m=1.0, sample_num=500)
    out = preprocess(pts, rules, seed=5)
    assert len(out) == 500
    assert (np.abs(out[:, :2]) <= 100).all() and (out[:, 2] <= 50).all()
    np.testing.assert_array_equal(out, preprocess(pts, rules, seed=5))
    assert not np.array_equal(out, preprocess(pts, rules, seed=6))
    with pytest.raises(ParameterError, match="crop box"):
        preprocess(np.array([[500.0, 0, 0]]), rules)


def test_covariance_estimates(hall: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
    points, scan, truth = hall
    matcher = NdtMatcher(points, NdtConfig.create(judge="autoware", leaf_m=1.0, threads=1))
    src = matcher.prepare_scan(scan)
    result = matcher.align(src, truth)
    fixed = estimate_covariance(matcher, result, src, AutowareRules())
    np.testing.assert_allclose(fixed, np.eye(2) * 0.0225, atol=1e-8)  # isotropic: the same in any frame
    laplace = estimate_covariance(matcher, result, src, AutowareRules(covariance=CovarianceEstimation.LAPLACE))
    raw = -np.linalg.inv(result.hessian[:2, :2])
    rot = result.T_map_sensor[:2, :2]
    base = rot.T @ laplace @ rot
    assert base[0, 0] >= 0.0225 - 1e-8 and base[1, 1] >= 0.0225 - 1e-8
    if (rot.T @ raw @ rot)[0, 0] > 0.0225:
        assert base[0, 0] == pytest.approx((rot.T @ raw @ rot)[0, 0])
    for kind in (CovarianceEstimation.MULTI_NDT, CovarianceEstimation.MULTI_NDT_SCORE):
        cov = estimate_covariance(matcher, result, src, AutowareRules(covariance=kind))
        assert np.all(np.isfinite(cov)) and np.allclose(cov, cov.T)
        along = rot.T @ cov @ rot  # raised to the fixed variances along the vehicle's axes at least
        assert along[0, 0] >= 0.0225 - 1e-8 and along[1, 1] >= 0.0225 - 1e-8


def test_cli_judges(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                    hall: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:  # fmt: skip
    points, scan, truth = hall
    write_pcd(tmp_path / "map.pcd", points)
    write_pcd(tmp_path / "scan.pcd", scan)
    x, y = truth[0, 3] + 0.2, truth[1, 3] - 0.1
    init = f"{x},{y},{truth[2, 3]},0,0,25"
    pcds = [str(tmp_path / "map.pcd"), str(tmp_path / "scan.pcd")]
    assert main(["match", *pcds, "--init", init, "--deg", "--judge", "autoware", "--preprocess", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["autoware"]["accepted"] and data["scan_points_used"] <= 1500
    assert math.hypot(data["x"] - truth[0, 3], data["y"] - truth[1, 3]) < 0.1
    for args, expected in ((["--judge", "autoware", "--search", "direct7"], "kdtree only"),
                           (["--preprocess"], "expected --judge autoware")):  # fmt: skip
        assert main(["match", *pcds, *args]) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("plan2pcd: error: ") and expected in err[0], err


def test_the_iteration_limit_rejects_unless_the_path_oscillates(
    hall: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> None:
    points, scan, truth = hall
    matcher = NdtMatcher(points, NdtConfig.create(judge="autoware", max_iterations=2))
    start = truth @ matrix_from_xyzrpy(0.5, 0.0, 0, 0, 0, 0)
    result, verdict = autoware_align(matcher, scan, start, seed=0)
    assert result is not None and result.iterations == 2
    assert not verdict.iteration_ok and not verdict.oscillating and not verdict.accepted
    assert "iteration limit (2)" in verdict.reason
    # With a threshold under the path's reversals, the same limit no longer rejects (ndt_scan_matcher's rule).
    _, lenient = autoware_align(matcher, scan, start, AutowareRules(oscillation_threshold=0, nvtl_threshold=0.0),
                                seed=0)  # fmt: skip
    assert lenient.oscillating == (lenient.oscillation > 0)
    assert lenient.accepted == lenient.oscillating
