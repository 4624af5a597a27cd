"""``NdtMatcher``: localizing scans on a map by NDT, with PCL's transformation probability and Autoware's NVTL.

Build one matcher per map; ``align`` a scan from an initial pose; ``score`` a scan at a given pose.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from plan2pcd.errors import InputError, ParameterError
from plan2pcd.geometry.transforms import check_transform, xyzrpy_from_matrix
from plan2pcd.io.pcd import read_pcd
from plan2pcd.localization.config import NdtConfig
from plan2pcd.localization.ndt import (
    _SEARCH_CODE,
    PARALLEL_POINTS_PER_THREAD,
    STYLE_NDT_OMP,
    STYLE_PCL,
    VoxelGaussians,
    available_cores,
    busy_cores,
    check_points,
    gauss_constants,
    kernel_threads,
    matrix_from_p,
    newton_align,
    numba_threads,
    score_terms,
    start_threads,
    voxel_filter,
    voxel_gaussians,
)
from plan2pcd.modes import Judge, NeighborSearch

FloatArray = npt.NDArray[np.float64]
Vector6 = npt.NDArray[np.float64]

__all__ = ["NdtMatcher", "NdtResult", "Scores", "match_files"]


@dataclass(frozen=True)
class Scores:
    """How well a scan fits the map at one pose."""

    transformation_probability: float  # PCL: the summed score over all scan points / their number
    nvtl: float  # Autoware: best single-voxel score per point, averaged over points that found a voxel
    score: float
    points: int
    points_with_voxel: int


@dataclass(frozen=True)
class NdtResult:
    """The outcome of one alignment."""

    T_map_sensor: FloatArray  # 4x4
    converged: bool  # the last step was shorter than trans_epsilon (False when max_iterations stopped it)
    iterations: int
    transformation_probability: float
    nvtl: float
    score: float
    covariance: FloatArray  # 6x6 over (x, y, z, roll, pitch, yaw) of PCL's parametrization: inv(-Hessian)
    elapsed_ms: float  # the optimisation alone
    filter_ms: float  # range limits and voxel grid filter of the scan
    scan_points_used: int
    hit_max_iterations: bool = False
    history: list[float] = field(default_factory=list)  # score after each iteration
    points_with_voxel: int = 0  # scan points with a map voxel at the result (0: the scan missed the map)
    threads: int = 1  # threads that evaluated the score (NdtConfig.threads)
    hessian: FloatArray = field(default_factory=lambda: np.zeros((6, 6)))  # of the score at the result
    positions: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))  # the start, then after each iteration

    def to_dict(self) -> dict[str, Any]:

        x, y, z, roll, pitch, yaw = xyzrpy_from_matrix(self.T_map_sensor)
        return {
            "x": x, "y": y, "z": z, "roll": roll, "pitch": pitch, "yaw": yaw,
            "T_map_sensor": self.T_map_sensor.tolist(),
            "converged": self.converged,
            "hit_max_iterations": self.hit_max_iterations,
            "iterations": self.iterations,
            "transformation_probability": self.transformation_probability,
            "nvtl": self.nvtl,
            "score": self.score,
            "covariance": self.covariance.tolist(),
            "elapsed_ms": self.elapsed_ms,
            "filter_ms": self.filter_ms,
            "scan_points_used": self.scan_points_used,
            "points_with_voxel": self.points_with_voxel,
        }  # fmt: skip


def prepare_scan(scan_points: npt.ArrayLike, config: NdtConfig) -> FloatArray:
    """A scan as NDT uses it: range limits (from the sensor origin), then the voxel grid filter."""
    pts = check_points(scan_points, "the scan")
    cfg = config
    if cfg.min_range_m is not None or cfg.max_range_m is not None:
        r = np.linalg.norm(pts, axis=1)
        keep = np.ones(len(pts), dtype=bool)
        if cfg.min_range_m is not None:
            keep &= r >= cfg.min_range_m
        if cfg.max_range_m is not None:
            keep &= r <= cfg.max_range_m
        pts = pts[keep]
        if len(pts) == 0:
            lo, hi = cfg.min_range_m or 0.0, cfg.max_range_m
            limits = f"{lo:g} to {hi:g} m" if hi is not None else f"beyond {lo:g} m"
            raise ParameterError(f"expected scan points {limits} from the sensor (the range limits), got none")
    if cfg.leaf_m > 0:
        pts = voxel_filter(pts, cfg.leaf_m)
    return pts.astype(np.float32).astype(np.float64)


def _p_from_matrix(t: FloatArray) -> Vector6:
    # The parameters PCL and ndt_omp start from: the translation and Eigen's eulerAngles(0, 1, 2) of the
    # guess's rotation (R = Rx(a) Ry(b) Rz(c), with a in [0, pi]), computed in float as they are from a
    # Matrix4f. Written out (Eigen 3.4's EulerAngles.h, Graphics Gems IV) because the angle ranges it picks
    # decide where the small-angle terms of the derivatives apply, and so the path of the iterations.
    m = t[:3, :3].astype(np.float32).astype(np.float64)
    f32 = np.float32
    a = float(f32(math.atan2(m[1, 2], m[2, 2])))
    c2 = float(f32(math.hypot(m[0, 0], m[0, 1])))
    if a > 0:
        a = float(f32(a - math.pi))
        b = math.atan2(-m[0, 2], -c2)
    else:
        b = math.atan2(-m[0, 2], c2)
    s1, c1 = float(f32(math.sin(a))), float(f32(math.cos(a)))
    c = math.atan2(s1 * m[2, 0] - c1 * m[1, 0], c1 * m[1, 1] - s1 * m[2, 1])
    xyz = t[:3, 3].astype(np.float32).astype(np.float64)
    return np.array([xyz[0], xyz[1], xyz[2], -a, -float(f32(b)), -float(f32(c))])


class NdtMatcher:
    """NDT against one map: the map's voxel Gaussians are built once, at construction."""

    def __init__(self, map_points: npt.ArrayLike, config: NdtConfig | None = None) -> None:
        self.config = config or NdtConfig()
        start_threads()
        t0 = time.perf_counter()
        autoware = self.config.judge == Judge.AUTOWARE
        self.voxels: VoxelGaussians = voxel_gaussians(
            map_points, self.config.resolution_m, self.config.min_points_per_voxel, self.config.min_eigen_ratio,
            "ndt_omp" if autoware else "pcl",
        )  # fmt: skip
        self._style = STYLE_NDT_OMP if autoware else STYLE_PCL
        self.build_ms = (time.perf_counter() - t0) * 1e3
        self.d1, self.d2 = gauss_constants(self.config.resolution_m, self.config.outlier_ratio)
        self._mode = _SEARCH_CODE[NeighborSearch(self.config.search)]
        self._grid = self.voxels.grid()

    # ------------------------------------------------------------------------------------------ public

    def prepare_scan(self, scan_points: npt.ArrayLike) -> FloatArray:
        """The scan as NDT uses it: range limits (from the sensor origin), then the voxel grid filter."""
        return prepare_scan(scan_points, self.config)

    def score(self, scan_points: npt.ArrayLike, T_map_sensor: npt.ArrayLike, prepared: bool = False) -> Scores:
        """TP and NVTL of the scan at a pose (the scan is filtered first unless ``prepared``)."""
        t = check_transform(T_map_sensor, "T_map_sensor")
        src = np.ascontiguousarray(scan_points, dtype=np.float64) if prepared else self.prepare_scan(scan_points)
        return self._score(src, t, self.threads_for(len(src)))

    def align(self, scan_points: npt.ArrayLike, T_map_sensor_init: npt.ArrayLike, prepared: bool = False) -> NdtResult:
        """Align a scan to the map from an initial pose, as PCL's ``align`` does (the scan is filtered first unless
        ``prepared``)."""
        T_map_sensor_start = check_transform(T_map_sensor_init, "the initial pose")
        t0 = time.perf_counter()
        src = np.ascontiguousarray(scan_points, dtype=np.float64) if prepared else self.prepare_scan(scan_points)
        t1 = time.perf_counter()
        result = self._newton(src, T_map_sensor_start)
        t2 = time.perf_counter()
        final = self._score(src, result["T"], result["threads"])
        # A scan that meets no voxel has a zero gradient: PCL calls that converged; it is not a match.
        converged = result["converged"] and final.points_with_voxel > 0
        return NdtResult(
            result["T"], converged, result["iterations"], result["score"] / len(src), final.nvtl, result["score"],
            result["covariance"], (t2 - t1) * 1e3, (t1 - t0) * 1e3, len(src), result["hit_max"], result["history"],
            final.points_with_voxel, result["threads"], result["hessian"], result["positions"],
        )  # fmt: skip

    def threads_for(self, points: int) -> int:
        """The threads that evaluate the score of a filtered scan of ``points`` points under this config, now
        (the automatic count looks at the cores other processes keep busy, unless the scan is too small for 2)."""
        requested, cores = self.config.threads, available_cores()
        busy = 0
        if requested == 0 and cores > 1 and points >= 2 * PARALLEL_POINTS_PER_THREAD:
            busy = busy_cores()
            if busy:  # a second look, so that a thread passing by does not count
                busy = min(busy, busy_cores())
        return kernel_threads(points, requested, cores, busy)

    # ------------------------------------------------------------------------------------------ internals

    def _score(self, src: FloatArray, t: FloatArray, threads: int) -> Scores:
        with numba_threads(threads):
            total, _, _, best, found = score_terms(
                src, t, np.zeros(6), 0, self.d1, self.d2, self._mode, self._grid, threads > 1
            )  # fmt: skip
        n = len(src)
        return Scores(total / n, best / found if found else 0.0, total, n, int(found))

    def _newton(self, src: FloatArray, T_map_sensor_start: FloatArray) -> dict[str, Any]:
        cfg = self.config
        threads = self.threads_for(len(src))
        with numba_threads(threads):
            p, score, hess, iterations, converged, hit_max, history, path = newton_align(
                src, _p_from_matrix(T_map_sensor_start), self.d1, self.d2, self._mode, self._grid, cfg.step_size,
                cfg.trans_epsilon, cfg.max_iterations, threads > 1, self._style,
            )  # fmt: skip
        with np.errstate(all="ignore"):
            try:
                cov = np.linalg.inv(-hess)
            except np.linalg.LinAlgError:
                cov = np.full((6, 6), np.nan)
        return {
            "T": matrix_from_p(p), "converged": bool(converged), "iterations": int(iterations), "score": float(score),
            "covariance": cov, "hit_max": bool(hit_max), "history": [float(h) for h in history], "threads": threads,
            "hessian": hess, "positions": np.ascontiguousarray(path[:, :3]),
        }  # fmt: skip


def match_files(
    map_path: str | Path, scan_path: str | Path, T_map_sensor_init: npt.ArrayLike, config: NdtConfig | None = None
) -> NdtResult:
    """Read a map and a scan (PCD files) and align the scan from an initial pose; an :class:`InputError` when
    no scan point comes near a map voxel (the initial pose, or the frames, are wrong)."""

    matcher = NdtMatcher(read_pcd(Path(map_path)).points, config)
    result = matcher.align(read_pcd(Path(scan_path)).points, T_map_sensor_init)
    if result.points_with_voxel == 0:
        raise InputError(
            f"no point of the scan {scan_path} comes within {matcher.config.resolution_m:g} m of a voxel of the map "
            f"{map_path} from the initial pose: expected an initial pose near the scan's true one, in the map's frame"
        )
    return result
