from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from plan2pcd.errors import InputError, ParameterError
from plan2pcd.geometry.transforms import matrix_from_xyzrpy, pose_error, transform_points
from plan2pcd.localization.config import NdtConfig
from plan2pcd.localization.matcher import NdtMatcher, _p_from_matrix
from plan2pcd.localization.ndt import (
    CHUNK,
    PARALLEL_POINTS_PER_THREAD,
    VoxelCentroids,
    available_cores,
    busy_cores,
    gauss_constants,
    kernel_threads,
    matrix_from_p,
    numba_threads,
    score_terms,
    voxel_filter,
    voxel_gaussians,
)
from plan2pcd.modes import NeighborSearch


def _surfaces(rng: np.random.Generator, n: int) -> np.ndarray:
    """Points on a 12 x 9 x 3 m room (floor, four walls) with two boxes and a pillar."""
    parts = []
    areas = []
    planes = [  # (origin, u axis, v axis)
        ((0, 0, 0), (12, 0, 0), (0, 9, 0)),
        ((0, 0, 0), (12, 0, 0), (0, 0, 3)),
        ((0, 9, 0), (12, 0, 0), (0, 0, 3)),
        ((0, 0, 0), (0, 9, 0), (0, 0, 3)),
        ((12, 0, 0), (0, 9, 0), (0, 0, 3)),
        ((3, 2, 0), (2, 0, 0), (0, 0, 1.2)),  # box 1, south and west faces and top
        ((3, 2, 0), (0, 1.5, 0), (0, 0, 1.2)),
        ((3, 2, 1.2), (2, 0, 0), (0, 1.5, 0)),
        ((8, 6, 0), (0.6, 0, 0), (0, 0, 3)),  # pillar faces
        ((8, 6, 0), (0, 0.6, 0), (0, 0, 3)),
        ((7, 2, 0), (1, 0, 0), (0, 0, 2)),  # a cabinet
        ((7, 2, 0), (0, 0.5, 0), (0, 0, 2)),
    ]
    for _, u, v in planes:
        areas.append(np.linalg.norm(np.cross(u, v)))
    areas_arr = np.array(areas) / sum(areas)
    counts = rng.multinomial(n, areas_arr)
    for (o, u, v), k in zip(planes, counts, strict=True):
        a, b = rng.random((2, k))
        parts.append(np.asarray(o) + a[:, None] * np.asarray(u) + b[:, None] * np.asarray(v))
    return np.concatenate(parts)


Scene = tuple[np.ndarray, np.ndarray, np.ndarray]  # map points, scan (sensor frame), T_map_sensor


@pytest.fixture(scope="module")
def scene() -> Scene:
    rng = np.random.default_rng(42)
    map_pts = _surfaces(rng, 120_000)
    T_map_sensor = matrix_from_xyzrpy(5.5, 4.0, 0.8, 0.01, -0.02, math.radians(30))
    scan_map = _surfaces(rng, 40_000) + rng.normal(0, 0.01, (40_000, 3))
    T_sensor_map = np.asarray(np.linalg.inv(T_map_sensor), dtype=np.float64)
    scan = transform_points(T_sensor_map, scan_map)
    return map_pts, scan, T_map_sensor


@pytest.mark.parametrize("search", list(NeighborSearch))
def test_recovers_a_known_transform(scene: Scene, search: NeighborSearch) -> None:
    map_pts, scan, T_true = scene
    m = NdtMatcher(map_pts, NdtConfig(resolution_m=1.0, leaf_m=0.3, trans_epsilon=1e-4, search=search))
    # Radius search has the widest basin and the smoothest score; the direct searches see fewer voxels, start
    # nearer and end less exactly (their score jumps where a point crosses a voxel face).
    kdtree = search is NeighborSearch.KDTREE
    off = {NeighborSearch.KDTREE: 1.0, NeighborSearch.DIRECT7: 0.3, NeighborSearch.DIRECT1: 0.1}[search]
    T_init = T_true @ matrix_from_xyzrpy(0.3 * off, -0.2 * off, 0.05 * off, 0.0, 0.0, math.radians(3 * off))
    r = m.align(scan, T_init)
    dt, dr = pose_error(r.T_map_sensor, T_true)
    assert (dt < 0.01 and dr < 0.1) if kdtree else (dt < 0.03 and dr < 0.3), (dt, dr)
    assert r.converged and not r.hit_max_iterations and 1 < r.iterations < 30
    assert r.transformation_probability > m.score(scan, T_init).transformation_probability
    assert 0 < r.nvtl and r.scan_points_used < len(scan)
    # The covariance is the inverse of minus the Hessian: symmetric, positive definite, millimetres here.
    assert np.allclose(r.covariance, r.covariance.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(r.covariance) > 0) and np.sqrt(r.covariance[0, 0]) < 0.01


@pytest.mark.parametrize("search", list(NeighborSearch))
def test_sorted_voxel_lookup_equals_the_dense_table(
    scene: Scene, search: NeighborSearch, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Maps over a grid too large for a dense table look voxels up by binary search: the same voxels.
    import plan2pcd.localization.ndt as ndt

    map_pts, scan, T_true = scene
    cfg = NdtConfig(leaf_m=0.5, search=search)
    dense = NdtMatcher(map_pts, cfg)
    monkeypatch.setattr(ndt, "DENSE_LIMIT", 0)
    sparse = NdtMatcher(map_pts, cfg)
    assert dense.voxels.table.size > 0 and sparse.voxels.table.size == 0
    np.testing.assert_array_equal(dense.voxels.keys, sparse.voxels.keys)
    T = T_true @ matrix_from_xyzrpy(0.1, -0.1, 0.0, 0.0, 0.0, 0.02)
    assert dense.score(scan, T) == sparse.score(scan, T)
    a, b = dense.align(scan, T), sparse.align(scan, T)
    np.testing.assert_array_equal(a.T_map_sensor, b.T_map_sensor)
    assert a.iterations == b.iterations and a.transformation_probability == b.transformation_probability


def test_gradient_and_hessian_are_the_derivatives_of_the_score(scene: Scene) -> None:
    map_pts, scan, T_true = scene
    m = NdtMatcher(map_pts, NdtConfig(leaf_m=0.5))
    src = m.prepare_scan(scan)
    p = _p_from_matrix(T_true @ matrix_from_xyzrpy(0.15, -0.1, 0.05, 0.02, -0.01, 0.05))

    def at(q: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        score, grad, hess, _, _ = score_terms(src, matrix_from_p(q), q, 1, m.d1, m.d2, 0, m.voxels.grid(), False)
        return score, grad, hess

    _, grad, hess = at(p)
    h = 1e-6
    fd_grad, fd_hess = np.empty(6), np.empty((6, 6))
    for k in range(6):
        e = np.zeros(6)
        e[k] = h
        (s_plus, g_plus, _), (s_minus, g_minus, _) = at(p + e), at(p - e)
        fd_grad[k] = (s_plus - s_minus) / (2 * h)
        fd_hess[:, k] = (g_plus - g_minus) / (2 * h)
    np.testing.assert_allclose(grad, fd_grad, rtol=1e-5, atol=1e-4 * np.abs(grad).max())
    np.testing.assert_allclose(hess, fd_hess, rtol=1e-4, atol=1e-4 * np.abs(hess).max())
    np.testing.assert_array_equal(hess, hess.T)


def test_gauss_constants_by_hand() -> None:
    d1, d2 = gauss_constants(1.0, 0.55)
    c1, c2 = 10 * 0.45, 0.55
    d3 = -math.log(c2)
    e_d1 = -math.log(c1 + c2) - d3
    e_d2 = -2 * math.log((-math.log(c1 * math.exp(-0.5) + c2) - d3) / e_d1)
    assert d1 == pytest.approx(e_d1) and d2 == pytest.approx(e_d2)
    assert d1 == pytest.approx(-2.2172, abs=1e-4) and d2 == pytest.approx(0.4331, abs=1e-4)


def test_one_voxel_score_by_hand() -> None:
    pts = np.array(
        [[0.1, 0.2, 0.3], [0.8, 0.1, 0.2], [0.5, 0.9, 0.4], [0.3, 0.6, 0.9], [0.7, 0.7, 0.1], [0.2, 0.4, 0.6],
         [0.6, 0.3, 0.8]]
    )  # fmt: skip
    pts = pts.astype(np.float32).astype(np.float64)
    v = voxel_gaussians(pts, 1.0)
    assert len(v) == 1
    mean = pts.mean(axis=0)
    cov = np.cov(pts.T, ddof=1)
    evals = np.linalg.eigvalsh(cov)
    assert evals[0] > 0.01 * evals[2]  # no eigenvalue raised here
    np.testing.assert_allclose(v.means[0], mean, atol=1e-12)
    np.testing.assert_allclose(v.covs[0], cov, atol=1e-12)
    m = NdtMatcher(pts, NdtConfig(leaf_m=0))
    q = np.array([[0.5, 0.375, 0.5]])  # exact in float32, as scans are
    d = q[0] - mean
    d1, d2 = gauss_constants(1.0, 0.55)
    expected = -d1 * math.exp(-d2 / 2 * d @ np.linalg.inv(cov) @ d)
    s = m.score(q, np.eye(4))
    assert s.transformation_probability == pytest.approx(expected, rel=1e-9)
    assert s.nvtl == pytest.approx(expected, rel=1e-9)
    # A point beyond the radius from the centroid scores nothing and has no voxel.
    far = m.score(np.array([[3.0, 3.0, 3.0]]), np.eye(4))
    assert far.transformation_probability == 0 and far.points_with_voxel == 0 and far.nvtl == 0


def test_small_eigenvalues_are_raised_and_sparse_voxels_dropped() -> None:
    rng = np.random.default_rng(1)
    plane = np.c_[rng.random((50, 2)), np.zeros(50)]  # flat: smallest eigenvalue 0
    sparse = rng.random((5, 3)) + np.array([3.0, 0.0, 0.0])  # 5 points: below the 6 PCL needs
    v = voxel_gaussians(np.vstack([plane, sparse]), 1.0)
    assert len(v) == 1
    ev = np.linalg.eigvalsh(v.covs[0])
    assert ev[0] == pytest.approx(0.01 * ev[2], rel=1e-9)
    np.testing.assert_allclose(v.inv_covs[0] @ v.covs[0], np.eye(3), atol=1e-8)


def test_voxel_eigen_decomposition_matches_lapack() -> None:
    from plan2pcd.localization.ndt import _eigh3

    rng = np.random.default_rng(3)
    rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    flat = np.c_[rng.random((40, 2)), np.zeros(40)]
    line = rng.random((40, 1)) * np.array([1.0, 2.0, 3.0])
    cases = [
        np.cov(rng.random((30, 3)).T),  # general
        np.cov(flat.T),  # a wall: one eigenvalue zero
        np.cov(line.T),  # a pole: two eigenvalues zero
        rot @ np.diag([0.5, 0.5, 2.0]) @ rot.T,  # a repeated eigenvalue, rotated
        np.diag([3.0, 1.0, 2.0]),  # already diagonal, unsorted
    ]
    for c in cases:
        c = (c + c.T) / 2
        evals, evecs = np.empty(3), np.empty((3, 3))
        _eigh3(c, evals, evecs)
        ref = np.linalg.eigvalsh(c)
        np.testing.assert_allclose(evals, ref, atol=1e-14 * ref[2])
        assert (np.diff(evals) >= 0).all()
        np.testing.assert_allclose(evecs.T @ evecs, np.eye(3), atol=1e-13)
        np.testing.assert_allclose(evecs @ np.diag(evals) @ evecs.T, c, atol=1e-14 * ref[2])


def test_voxel_filter_is_pcl_voxel_grid() -> None:
    pts = np.array([[0.1, 0.1, 0.1], [0.3, 0.3, 0.3], [1.5, 0.2, 0.2], [-0.5, 0.0, 0.0]])
    out = voxel_filter(pts, 1.0)
    np.testing.assert_allclose(out, [[-0.5, 0, 0], [0.2, 0.2, 0.2], [1.5, 0.2, 0.2]], atol=1e-7)


def test_voxel_centroids_in_parts_are_the_voxel_filter_of_the_whole() -> None:
    rng = np.random.default_rng(5)
    pts = np.concatenate([rng.normal(size=(200_000, 3)) * [30, 20, 2], [[-1e3, 5e2, -3.0]]])
    acc = VoxelCentroids(0.2)
    for part in np.array_split(pts, 23):
        acc.add(part)
        acc._fold()  # fold each part: the merge of held voxels with new points is what is tested
    np.testing.assert_array_equal(acc.centroids(), voxel_filter(pts, 0.2))
    assert len(acc) == len(voxel_filter(pts, 0.2))
    with pytest.raises(ParameterError, match="more than 2,097,152 voxels"):
        far = VoxelCentroids(0.01)
        far.add(np.array([[0.0, 0.0, 0.0], [1e5, 0.0, 0.0]]))
        far.centroids()


def test_parametrization_round_trip() -> None:
    for p in ([1, 2, 3, 0.1, -0.2, 0.3], [0, 0, 0, 0, 0, 0], [-4, 1, 0, 3.0, 0.5, -2.5]):
        t = matrix_from_p(np.array(p, dtype=float))
        np.testing.assert_allclose(matrix_from_p(_p_from_matrix(t)), t, atol=1e-12)


@pytest.mark.skipif(available_cores() < 2, reason="needs 2 cores for numba's threads")
@pytest.mark.parametrize("search", list(NeighborSearch))
def test_one_or_two_threads_give_the_same_alignment_to_the_bit(scene: Scene, search: NeighborSearch) -> None:
    import numba

    map_pts, scan, T_true = scene
    one = NdtMatcher(map_pts, NdtConfig(leaf_m=0.5, search=search, threads=1))
    two = NdtMatcher(map_pts, NdtConfig(leaf_m=0.5, search=search, threads=2))
    init = T_true @ matrix_from_xyzrpy(0.2, 0.1, 0, 0, 0, 0.02)
    n = len(one.prepare_scan(scan))
    assert n > 4 * CHUNK and one.threads_for(n) == 1 and two.threads_for(n) == 2
    before = numba.get_num_threads()
    a, b = one.align(scan, init), two.align(scan, init)
    assert numba.get_num_threads() == before  # the count is put back after the call
    np.testing.assert_array_equal(a.T_map_sensor, b.T_map_sensor)
    np.testing.assert_array_equal(a.covariance, b.covariance)
    assert a.history == b.history and a.iterations == b.iterations
    assert (a.transformation_probability, a.nvtl) == (b.transformation_probability, b.nvtl)
    assert one.score(scan, init) == two.score(scan, init)
    # The parallel kernel itself, at 1 and at 2 threads, and the serial one: the same sums.
    src = one.prepare_scan(scan)
    p = _p_from_matrix(init)
    args = (src, matrix_from_p(p), p, 1, one.d1, one.d2, one._mode, one._grid)
    serial = score_terms(*args, False)
    with numba_threads(2):
        parallel2 = score_terms(*args, True)
    numba.set_num_threads(1)
    try:
        parallel1 = score_terms(*args, True)
    finally:
        numba.set_num_threads(before)
    for other in (parallel1, parallel2):
        for x, y in zip(serial, other, strict=True):
            np.testing.assert_array_equal(x, y)


def test_automatic_threads_by_scan_size() -> None:
    per = PARALLEL_POINTS_PER_THREAD
    # Below two threads' worth of points: the calling thread alone, whatever the cores.
    assert kernel_threads(1, 0, 8) == 1
    assert kernel_threads(2 * per - 1, 0, 2) == 1
    assert kernel_threads(2 * per - 1, 0, 64) == 1
    # From there one thread per PARALLEL_POINTS_PER_THREAD points, at most the cores.
    assert kernel_threads(2 * per, 0, 2) == 2
    assert kernel_threads(3 * per, 0, 8) == 3
    assert kernel_threads(100 * per, 0, 2) == 2
    assert kernel_threads(100 * per, 0, 1) == 1
    # An explicit count is kept whatever the scan's size, capped at the cores.
    assert kernel_threads(10, 1, 8) == 1
    assert kernel_threads(10, 2, 8) == 2
    assert kernel_threads(100 * per, 1, 8) == 1
    assert kernel_threads(10, 16, 4) == 4
    # The automatic count leaves the cores that other processes keep busy; an explicit one does not.
    assert kernel_threads(100 * per, 0, 2, busy=1) == 1
    assert kernel_threads(100 * per, 0, 2, busy=5) == 1
    assert kernel_threads(100 * per, 0, 8, busy=3) == 5
    assert kernel_threads(2 * per - 1, 0, 8, busy=0) == 1
    assert kernel_threads(100 * per, 2, 2, busy=1) == 2
    with pytest.raises(ParameterError, match=r"0 \(automatic\) or more, got -1"):
        kernel_threads(10, -1, 2)
    assert busy_cores() >= 0
    assert 1 <= available_cores() <= (os.cpu_count() or 1)


def test_range_limits(scene: Scene) -> None:
    map_pts, scan, _ = scene
    m = NdtMatcher(map_pts, NdtConfig(leaf_m=0, min_range_m=1.0, max_range_m=4.0))
    kept = m.prepare_scan(scan)
    r = np.linalg.norm(kept, axis=1)
    assert r.min() >= 1.0 - 1e-6 and r.max() <= 4.0 + 1e-6 and 0 < len(kept) < len(scan)
    with pytest.raises(ParameterError, match="range limits"):
        NdtMatcher(map_pts, NdtConfig(min_range_m=100)).prepare_scan(scan)


def test_bad_input(scene: Scene) -> None:
    map_pts, scan, _ = scene
    with pytest.raises(InputError, match="empty"):
        NdtMatcher(np.empty((0, 3)))
    m = NdtMatcher(map_pts)
    with pytest.raises(InputError, match="empty"):
        m.align(np.empty((0, 3)), np.eye(4))
    bad = scan.copy()
    bad[3, 1] = np.nan
    with pytest.raises(InputError, match="NaN or infinite"):
        m.align(bad, np.eye(4))
    with pytest.raises(InputError, match="no voxel of the map holds 6 points"):
        NdtMatcher(np.random.default_rng(0).random((5, 3)) * 100)
    with pytest.raises(ParameterError, match="resolution_m"):
        NdtConfig.create(resolution_m=0)
    with pytest.raises(ParameterError, match="leaf_m"):
        NdtConfig.create(leaf_m=-1)
    with pytest.raises(ParameterError, match="threads: Input should be greater than or equal to 0, got -1"):
        NdtConfig.create(threads=-1)
    assert NdtConfig.create(threads=0).threads == 0 and NdtConfig().threads == 0
    skew = np.eye(4)
    skew[0, 1] = 0.5
    with pytest.raises(ParameterError, match="not a rigid transform"):
        m.align(scan, skew)
    with pytest.raises(ParameterError, match="4x4"):
        m.score(scan, np.eye(3))


def test_real_scan_pair_matches_ground_truth(shared_data: Path) -> None:
    from plan2pcd.io.pcd import read_pcd

    d = shared_data / "lidar_scan_pair"
    target = read_pcd(d / "251370668.pcd").points
    source = read_pcd(d / "251371071.pcd").points
    T_true = np.loadtxt(d / "T_target_source.txt")
    m = NdtMatcher(target, NdtConfig(resolution_m=2.0, leaf_m=0.25, trans_epsilon=1e-4, max_iterations=100))
    r = m.align(source, np.eye(4))
    dt, dr = pose_error(r.T_map_sensor, T_true)
    assert dt < 0.03 and dr < 0.2, (dt, dr)


def test_match_command(scene: Scene, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from plan2pcd.cli import main
    from plan2pcd.geometry.transforms import xyzrpy_from_matrix
    from plan2pcd.io.pcd import write_pcd

    map_pts, scan, T_true = scene
    write_pcd(tmp_path / "map.pcd", map_pts)
    write_pcd(tmp_path / "scan.pcd", scan)
    x, y, z, roll, pitch, yaw = xyzrpy_from_matrix(T_true)
    init = f"{x + 0.2},{y - 0.1},{z},{math.degrees(roll)},{math.degrees(pitch)},{math.degrees(yaw) + 2}"
    code = main(["match", str(tmp_path / "map.pcd"), str(tmp_path / "scan.pcd"), "--init", init, "--deg",
                 "--leaf", "0.3", "--trans-epsilon", "1e-4", "--json"])  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    dt, dr = pose_error(np.array(out["T_map_sensor"]), T_true)
    assert dt < 0.02 and dr < 0.2
    assert {"transformation_probability", "nvtl", "iterations", "converged", "elapsed_ms"} <= set(out)
    code = main(["match", str(tmp_path / "map.pcd"), str(tmp_path / "scan.pcd"), "--init", "1,2"])
    assert code == 1 and "expected a pose" in capsys.readouterr().err
    # An initial pose 500 m off: no scan point meets the map, which is an error, not a converged identity.
    code = main(["match", str(tmp_path / "map.pcd"), str(tmp_path / "scan.pcd"), "--init", "500,0,0,0,0,0"])
    err = capsys.readouterr().err
    assert code == 1 and "comes within 1 m of a voxel" in err and len(err.strip().splitlines()) == 1
    r = NdtMatcher(map_pts).align(scan, matrix_from_xyzrpy(500, 0, 0, 0, 0, 0))
    assert not r.converged and r.points_with_voxel == 0 and r.transformation_probability == 0


def test_a_map_point_far_away_is_refused_before_any_kernel(tmp_path: Path) -> None:
    # One point at 1e19 m (a corrupt or foreign PCD) overflowed the compiled kernels' voxel indices: a
    # segmentation fault in match and evaluate. Run in a subprocess, so that a crash cannot take the tests along.
    import subprocess
    import sys

    from plan2pcd.io.pcd import write_pcd

    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 10, (2000, 3))
    write_pcd(tmp_path / "scan.pcd", pts)
    pts[0] = (1e19, 0.0, 0.0)
    write_pcd(tmp_path / "map.pcd", pts)
    proc = subprocess.run([sys.executable, "-m", "plan2pcd", "match", str(tmp_path / "map.pcd"),
                           str(tmp_path / "scan.pcd")], capture_output=True, text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 1, proc.stderr[-500:]
    assert proc.stderr.count("\n") == 1 and "got one of 1e+19 m" in proc.stderr
    with pytest.raises(InputError, match="within 1e"):
        NdtMatcher(pts)


def test_range_limits_that_keep_nothing_are_refused() -> None:
    with pytest.raises(ParameterError, match="expected min_range_m below max_range_m, got 10 m and 5 m"):
        NdtConfig.create(min_range_m=10.0, max_range_m=5.0)
    from plan2pcd.localization.matcher import prepare_scan

    with pytest.raises(ParameterError, match=r"expected scan points 0 to 0\.01 m from the sensor"):
        prepare_scan(np.ones((10, 3)), NdtConfig(max_range_m=0.01))
