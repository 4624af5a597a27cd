"""Autoware Universe's rules around an NDT alignment, as its ``ndt_scan_matcher`` applies them.

With ``NdtConfig(judge="autoware")`` the alignment itself is tier4 ndt_omp's multigrid NDT (see
:mod:`plan2pcd.localization.ndt`). Around it, ``ndt_scan_matcher`` and autoware_launch's localization launch
files add what this module does, each step named after its source:

- the sensor preprocessing: a crop box (``crop_box_filter_measurement_range``), a voxel grid
  (``voxel_grid_filter``, 3.0 m) and a random downsampling to a fixed count (``random_downsample_filter``,
  1,500 points);
- ``sensor_points.required_distance``: a scan whose farthest point is nearer than 10 m is not matched at all;
- the acceptance of a result (``is_converged``): the score (NVTL by default, ``converged_param_type`` 1) above
  its threshold (2.3), and fewer iterations than the maximum unless the path oscillated (more than 10
  consecutive reversals of direction, ``count_oscillation``);
- ``initial_to_result_distance_tolerance_m``: a warning, not a rejection, when the result lies more than 3 m
  from the initial pose;
- the covariance of the result (``covariance_estimation_type``): fixed, the Laplace approximation, or the spread
  of alignments (multi-NDT) or of NVTL-weighted poses (multi-NDT score) around the result, raised to the fixed
  covariance's variances along the vehicle's axes (``adjust_diagonal_covariance``).

Autoware's own RandomSample is seeded by the clock; here the downsampling takes a seed, so runs repeat.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from plan2pcd.errors import InputError, ParameterError
from plan2pcd.io.pcd import read_pcd
from plan2pcd.localization.config import AutowareRules, NdtConfig
from plan2pcd.localization.matcher import NdtMatcher, NdtResult
from plan2pcd.localization.ndt import check_points, gauss_constants, voxel_filter
from plan2pcd.modes import CovarianceEstimation, Judge

FloatArray = npt.NDArray[np.float64]

__all__ = ["AutowareVerdict", "autoware_align", "autoware_match_files", "check_threshold", "count_oscillation",
           "estimate_covariance", "preprocess"]  # fmt: skip

OSCILLATION_COSINE = -0.9  # ndt_scan_matcher's inversion_vector_threshold


@dataclass(frozen=True)
class AutowareVerdict:
    """What ndt_scan_matcher makes of one scan."""

    skipped: bool  # not matched: the scan's farthest point is nearer than required_distance
    max_distance_m: float
    scan_points: int  # after the preprocessing
    iterations: int = 0
    iteration_ok: bool = False  # fewer iterations than max_iterations
    oscillation: int = 0  # the longest run of reversals of the path
    oscillating: bool = False  # ... longer than the rules' threshold (then the iteration limit does not reject)
    score: float = 0.0  # NVTL or TP, as converged_param says
    score_ok: bool = False
    accepted: bool = False  # is_converged: the pose is published
    distance_initial_to_result_m: float = 0.0
    distance_warning: bool = False
    covariance_xy: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))

    @property
    def reason(self) -> str:
        """Why the pose was not published ('' when it was)."""
        if self.skipped:
            return f"skipped: the farthest scan point is {self.max_distance_m:.2f} m away, under required_distance"
        if self.accepted:
            return ""
        why = []
        if not self.score_ok:
            why.append(f"score {self.score:.3f} not above the threshold")
        if not (self.iteration_ok or self.oscillating):
            why.append(f"reached the iteration limit ({self.iterations})")
        return "; ".join(why)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["covariance_xy"] = [list(r) for r in self.covariance_xy]
        d["reason"] = self.reason
        return d


def preprocess(scan_points: npt.ArrayLike, rules: AutowareRules, seed: int | np.random.Generator = 0) -> FloatArray:
    """autoware_launch's localization preprocessing of a scan (in its own frame): the crop box, the voxel grid
    (centroids) and the random downsampling to ``sample_num`` points (order kept, as PCL's RandomSample)."""
    pts = check_points(scan_points, "the scan")
    lo, hi = np.asarray(rules.crop_min), np.asarray(rules.crop_max)
    pts = pts[((pts >= lo) & (pts <= hi)).all(axis=1)]
    if len(pts) == 0:
        raise ParameterError(f"expected scan points inside the crop box {rules.crop_min} to {rules.crop_max} m, "
                             "got none")  # fmt: skip
    if rules.voxel_leaf_m > 0:
        pts = voxel_filter(pts, rules.voxel_leaf_m)
    if len(pts) > rules.sample_num:
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        pts = pts[np.sort(rng.choice(len(pts), rules.sample_num, replace=False))]
    return np.ascontiguousarray(pts.astype(np.float32).astype(np.float64))


def count_oscillation(positions: npt.ArrayLike) -> int:
    """ndt_scan_matcher's ``count_oscillation``: the longest run of consecutive steps of the path whose
    direction turned back (cosine with the step before below -0.9)."""
    p = np.asarray(positions, dtype=np.float64)
    run = best = 0
    for i in range(2, len(p)):
        a, b = p[i] - p[i - 1], p[i - 1] - p[i - 2]
        na, nb = np.linalg.norm(a), np.linalg.norm(b)
        # Eigen's normalized() leaves a zero vector as it is: its cosine is then 0.
        cos = float(a @ b / (na * nb)) if na > 0 and nb > 0 else 0.0
        run = run + 1 if cos < OSCILLATION_COSINE else 0
        best = max(best, run)
    return best


def _offset_poses(result: NdtResult, rules: AutowareRules) -> list[FloatArray]:
    # propose_poses_to_search: the offsets, turned by the result's rotation, added to its position.
    rot = result.T_map_sensor[:2, :2]
    poses = []
    for ox, oy in zip(rules.offsets_x, rules.offsets_y, strict=True):
        t = result.T_map_sensor.copy()
        t[:2, 3] += rot @ np.array([ox, oy])
        poses.append(t)
    return poses


def _weighted(xy: FloatArray, w: FloatArray) -> FloatArray:
    mean = (w[:, None] * xy).sum(axis=0)
    d = xy - mean
    return np.asarray((w[:, None, None] * d[:, :, None] * d[:, None, :]).sum(axis=0))


def estimate_covariance(matcher: NdtMatcher, result: NdtResult, scan: FloatArray, rules: AutowareRules) -> FloatArray:
    """The x, y covariance of an alignment's result as ndt_scan_matcher reports it (map frame), from the
    prepared ``scan`` the alignment used."""
    rot = result.T_map_sensor[:2, :2]
    kind = CovarianceEstimation(rules.covariance)
    fixed = np.diag([rules.fixed_xx, rules.fixed_yy])
    if kind == CovarianceEstimation.FIXED:
        return np.asarray(rot @ fixed @ rot.T)
    if kind == CovarianceEstimation.LAPLACE:
        with np.errstate(all="ignore"):
            try:
                cov = -np.linalg.inv(result.hessian[:2, :2])
            except np.linalg.LinAlgError:
                cov = np.full((2, 2), np.inf)
    elif kind == CovarianceEstimation.MULTI_NDT:
        found = [result.T_map_sensor[:2, 3]]
        for pose in _offset_poses(result, rules):
            found.append(matcher.align(scan, pose, prepared=True).T_map_sensor[:2, 3])
        n = len(found)
        cov = _weighted(np.array(found), np.full(n, 1.0 / n)) * (n - 1) / n
    else:
        poses = _offset_poses(result, rules)
        at = np.array([result.T_map_sensor[:2, 3]] + [p[:2, 3] for p in poses])
        scores = np.array([result.nvtl] + [matcher.score(scan, p, prepared=True).nvtl for p in poses])
        e = np.exp((scores - scores.max()) / rules.temperature)
        cov = _weighted(at, e / e.sum())
    cov = cov * rules.scale_factor
    base = rot.T @ cov @ rot  # adjust_diagonal_covariance: at least the fixed variances along the vehicle's axes
    if not np.isfinite(base).all():
        return np.full((2, 2), np.inf)
    base[0, 0] = max(base[0, 0], rules.fixed_xx)
    base[1, 1] = max(base[1, 1], rules.fixed_yy)
    return np.asarray(rot @ base @ rot.T)


def check_threshold(config: NdtConfig, rules: AutowareRules) -> None:
    """An error when the NVTL threshold is out of reach at the config's resolution: a point's NVTL is at most
    ``-d1`` (2.22 at 1.0 m, 4.20 at Autoware's 2.0 m), so above it no pose would ever be published."""
    best = -gauss_constants(config.resolution_m, config.outlier_ratio)[0]
    if rules.converged_param == "nvtl" and rules.nvtl_threshold >= best:
        raise ParameterError(
            f"Autoware's NVTL threshold {rules.nvtl_threshold:g} cannot be met at resolution "
            f"{config.resolution_m:g} m: no point scores more than {best:.2f} there; expected resolution 2.0 "
            "(ndt_scan_matcher's) or a lower nvtl_threshold"
        )


def autoware_align(
    matcher: NdtMatcher,
    scan_points: npt.ArrayLike,
    T_map_sensor_init: npt.ArrayLike,
    rules: AutowareRules | None = None,
    preprocessing: bool = True,
    seed: int | np.random.Generator = 0,
) -> tuple[NdtResult | None, AutowareVerdict]:
    """One scan through ndt_scan_matcher: (the alignment, or None when the scan was skipped; the verdict).
    ``preprocessing`` False takes the scan as it is (then only the matcher's own range limits and leaf apply)."""
    if matcher.config.judge != Judge.AUTOWARE:
        raise ParameterError("expected a matcher with judge autoware (NdtConfig(judge='autoware')), got judge "
                             f"{Judge(matcher.config.judge).value}")  # fmt: skip
    rules = rules or AutowareRules()
    check_threshold(matcher.config, rules)
    pts = preprocess(scan_points, rules, seed) if preprocessing else check_points(scan_points, "the scan")
    scan = matcher.prepare_scan(pts)
    far = float(np.sqrt((scan * scan).sum(axis=1)).max())
    if far < rules.required_distance_m:
        return None, AutowareVerdict(True, far, len(scan))
    result = matcher.align(scan, T_map_sensor_init, prepared=True)
    init = np.asarray(T_map_sensor_init, dtype=np.float64)
    iteration_ok = result.iterations < matcher.config.max_iterations
    osc = count_oscillation(result.positions)
    if rules.converged_param == "nvtl":
        score, threshold = result.nvtl, rules.nvtl_threshold
    else:
        score, threshold = result.transformation_probability, rules.tp_threshold
    score_ok = score > threshold
    oscillating = osc > rules.oscillation_threshold
    accepted = (iteration_ok or oscillating) and score_ok
    dist = float(np.linalg.norm(result.T_map_sensor[:3, 3] - init[:3, 3]))
    cov = estimate_covariance(matcher, result, scan, rules)
    verdict = AutowareVerdict(
        False, far, len(scan), result.iterations, bool(iteration_ok), osc, oscillating, float(score), bool(score_ok),
        bool(accepted), dist, dist > rules.initial_to_result_distance_tolerance_m,
        ((float(cov[0, 0]), float(cov[0, 1])), (float(cov[1, 0]), float(cov[1, 1]))),
    )  # fmt: skip
    return result, verdict



def autoware_match_files(
    map_path: str | Path,
    scan_path: str | Path,
    T_map_sensor_init: npt.ArrayLike,
    config: NdtConfig,
    preprocessing: bool = False,
    rules: AutowareRules | None = None,
) -> tuple[NdtResult, AutowareVerdict]:
    """:func:`plan2pcd.localization.matcher.match_files` judged as ndt_scan_matcher judges: an
    :class:`InputError` when the scan is skipped (required_distance) or misses the map."""
    matcher = NdtMatcher(read_pcd(Path(map_path)).points, config)
    result, verdict = autoware_align(matcher, read_pcd(Path(scan_path)).points, T_map_sensor_init, rules,
                                     preprocessing)  # fmt: skip
    if result is None:
        raise InputError(f"the scan {scan_path} is not matched: its farthest point after the preprocessing is "
                         f"{verdict.max_distance_m:.2f} m away, under Autoware's required_distance of "
                         f"{(rules or AutowareRules()).required_distance_m:g} m")  # fmt: skip
    if result.points_with_voxel == 0:
        raise InputError(
            f"no point of the scan {scan_path} comes within {config.resolution_m:g} m of a voxel of the map "
            f"{map_path} from the initial pose: expected an initial pose near the scan's true one, in the map's frame"
        )
    return result, verdict
