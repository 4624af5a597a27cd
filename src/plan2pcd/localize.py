"""``NdtMatcher``: localizing scans on a map by NDT, with PCL's transformation probability and Autoware's NVTL.

Build one matcher per map; ``align`` a scan from an initial pose; ``score`` a scan at a given pose.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from plan2pcd.errors import ParameterError
from plan2pcd.modes import NeighborSearch
from plan2pcd.ndt import (
    _SEARCH_CODE,
    VoxelGaussians,
    _derivatives_kernel,
    _scores_kernel,
    check_points,
    gauss_constants,
    voxel_filter,
    voxel_gaussians,
)
from plan2pcd.transforms import check_transform

FloatArray = npt.NDArray[np.float64]
Vector6 = npt.NDArray[np.float64]

__all__ = ["NdtConfig", "NdtMatcher", "NdtResult", "NeighborSearch", "Scores", "match_files"]


class NdtConfig(BaseModel):
    """NDT parameters; the defaults are Autoware ``ndt_matching``'s."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    resolution_m: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 1.0
    leaf_m: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 2.0  # scan voxel grid filter; 0 = off
    step_size: Annotated[float, Field(gt=0)] = 0.1
    trans_epsilon: Annotated[float, Field(ge=0)] = 0.01
    max_iterations: Annotated[int, Field(ge=1)] = 30
    outlier_ratio: Annotated[float, Field(gt=0, lt=1)] = 0.55
    search: NeighborSearch = NeighborSearch.KDTREE
    min_points_per_voxel: Annotated[int, Field(ge=3)] = 6
    min_eigen_ratio: Annotated[float, Field(gt=0, le=1)] = 0.01
    min_range_m: Annotated[float, Field(ge=0)] | None = None  # scan points nearer than this are dropped
    max_range_m: Annotated[float, Field(gt=0)] | None = None  # ... and farther than this

    @classmethod
    def create(cls, **options: Any) -> NdtConfig:
        """Validated config; a bad value is a :class:`ParameterError` naming it."""
        try:
            return cls(**options)
        except ValidationError as exc:
            err = exc.errors()[0]
            loc = ".".join(str(p) for p in err["loc"])
            raise ParameterError(f"invalid NDT setting {loc}: {err['msg']}, got {err.get('input')!r}") from None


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

    def to_dict(self) -> dict[str, Any]:
        from plan2pcd.transforms import xyzrpy_from_matrix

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
            raise ParameterError(
                f"no scan point lies between the range limits {cfg.min_range_m} and {cfg.max_range_m} m"
            )
    if cfg.leaf_m > 0:
        pts = voxel_filter(pts, cfg.leaf_m)
    return pts.astype(np.float32).astype(np.float64)


def _matrix_from_p(p: Vector6) -> FloatArray:
    # PCL's convertTransform: Translation * AngleAxis(x) * AngleAxis(y) * AngleAxis(z), written out.
    ca, sa = math.cos(p[3]), math.sin(p[3])
    cb, sb = math.cos(p[4]), math.sin(p[4])
    cc, sc = math.cos(p[5]), math.sin(p[5])
    return np.array([
        [cb * cc, -cb * sc, sb, p[0]],
        [ca * sc + sa * sb * cc, ca * cc - sa * sb * sc, -sa * cb, p[1]],
        [sa * sc - ca * sb * cc, sa * cc + ca * sb * sc, ca * cb, p[2]],
        [0.0, 0.0, 0.0, 1.0],
    ])  # fmt: skip


def _p_from_matrix(t: FloatArray) -> Vector6:
    # Angles (a, b, c) with R = Rx(a) Ry(b) Rz(c), b in [-pi/2, pi/2].
    r = t[:3, :3]
    b = math.asin(max(-1.0, min(1.0, r[0, 2])))
    a = math.atan2(-r[1, 2], r[2, 2])
    c = math.atan2(-r[0, 1], r[0, 0])
    return np.array([t[0, 3], t[1, 3], t[2, 3], a, b, c])


class NdtMatcher:
    """NDT against one map: the map's voxel Gaussians are built once, at construction."""

    def __init__(self, map_points: npt.ArrayLike, config: NdtConfig | None = None) -> None:
        self.config = config or NdtConfig()
        t0 = time.perf_counter()
        self.voxels: VoxelGaussians = voxel_gaussians(
            map_points, self.config.resolution_m, self.config.min_points_per_voxel, self.config.min_eigen_ratio
        )
        self.build_ms = (time.perf_counter() - t0) * 1e3
        self.d1, self.d2 = gauss_constants(self.config.resolution_m, self.config.outlier_ratio)
        self._mode = _SEARCH_CODE[NeighborSearch(self.config.search)]

    # ------------------------------------------------------------------------------------------ public

    def prepare_scan(self, scan_points: npt.ArrayLike) -> FloatArray:
        """The scan as NDT uses it: range limits (from the sensor origin), then the voxel grid filter."""
        return prepare_scan(scan_points, self.config)

    def score(self, scan_points: npt.ArrayLike, T_map_sensor: npt.ArrayLike, prepared: bool = False) -> Scores:
        """TP and NVTL of the scan at a pose (the scan is filtered first unless ``prepared``)."""
        t = check_transform(T_map_sensor, "T_map_sensor")
        src = np.asarray(scan_points, dtype=np.float64) if prepared else self.prepare_scan(scan_points)
        v = self.voxels
        total_c, best_c, found_c = _scores_kernel(
            src, t, self.d1, self.d2, self._mode, v.resolution, v.keys, v.table, v.origin, v.dims, v.centroids, v.means,
            v.inv_covs,
        )  # fmt: skip
        total, best, found = float(total_c.sum()), float(best_c.sum()), int(found_c.sum())
        n = len(src)
        return Scores(total / n, best / found if found else 0.0, total, n, int(found))

    def align(self, scan_points: npt.ArrayLike, T_map_sensor_init: npt.ArrayLike) -> NdtResult:
        """Align a scan to the map from an initial pose, as PCL's ``align`` does."""
        t_init = check_transform(T_map_sensor_init, "the initial pose")
        t0 = time.perf_counter()
        src = self.prepare_scan(scan_points)
        t1 = time.perf_counter()
        result = self._newton(src, t_init)
        t2 = time.perf_counter()
        return NdtResult(
            result["T"], result["converged"], result["iterations"], result["score"] / len(src),
            self.score(src, result["T"], prepared=True).nvtl, result["score"], result["covariance"],
            (t2 - t1) * 1e3, (t1 - t0) * 1e3, len(src), result["hit_max"], result["history"],
        )  # fmt: skip

    # ------------------------------------------------------------------------------------------ internals

    def _derivatives(self, src: FloatArray, p: Vector6, want_hessian: bool) -> tuple[float, Vector6, FloatArray]:
        v = self.voxels
        score_c, grad_c, hess_c = _derivatives_kernel(
            src, _matrix_from_p(p), p, self.d1, self.d2, self._mode, want_hessian, v.resolution, v.keys,
            v.table, v.origin, v.dims, v.centroids, v.means, v.inv_covs,
        )  # fmt: skip
        upper = hess_c.sum(axis=0)
        return float(score_c.sum()), grad_c.sum(axis=0), upper + np.triu(upper, 1).T

    def _newton(self, src: FloatArray, t_init: FloatArray) -> dict[str, Any]:
        cfg = self.config
        p = _p_from_matrix(t_init)
        score, grad, hess = self._derivatives(src, p, True)
        iterations, converged, hit_max = 0, False, False
        history: list[float] = []
        while True:
            delta = _newton_step(hess, grad)
            norm = float(np.linalg.norm(delta))
            if norm == 0 or not math.isfinite(norm):
                converged = norm == 0
                break
            direction = np.asarray(delta / norm, dtype=np.float64)
            step, score, grad, hess, direction = self._more_thuente(
                src, p, direction, norm, cfg.step_size, cfg.trans_epsilon / 2, score, grad, hess
            )
            p = p + direction * step
            iterations += 1
            history.append(score)
            if iterations > 1 and abs(step) < cfg.trans_epsilon:
                converged = True
                break
            if iterations >= cfg.max_iterations:
                hit_max = True
                break
        with np.errstate(all="ignore"):
            try:
                cov = np.linalg.inv(-hess)
            except np.linalg.LinAlgError:
                cov = np.full((6, 6), np.nan)
        t = _matrix_from_p(p)
        return {
            "T": t, "converged": converged, "iterations": iterations, "score": score, "covariance": cov,
            "hit_max": hit_max, "history": history,
        }  # fmt: skip

    def _more_thuente(
        self,
        src: FloatArray,
        x: Vector6,
        step_dir: Vector6,
        step_init: float,
        step_max: float,
        step_min: float,
        score: float,
        grad: Vector6,
        hess: FloatArray,
    ) -> tuple[float, float, Vector6, FloatArray, Vector6]:
        """PCL's computeStepLengthMT (More and Thuente 1994), on phi(a) = -score(x + a * step_dir)."""
        phi_0 = -score
        d_phi_0 = -float(grad @ step_dir)
        if d_phi_0 >= 0:
            if d_phi_0 == 0:
                return 0.0, score, grad, hess, step_dir
            d_phi_0 = -d_phi_0
            step_dir = -step_dir
        max_step_iterations, mu, nu = 10, 1e-4, 0.9
        a_l = a_u = 0.0
        f_l = f_u = _psi(0.0, phi_0, phi_0, d_phi_0, mu)
        g_l = g_u = _dpsi(d_phi_0, d_phi_0, mu)
        interval_converged = (step_max - step_min) < 0
        open_interval = True
        a_t = max(min(step_init, step_max), step_min)
        score, grad, hess = self._derivatives(src, x + step_dir * a_t, True)
        phi_t = -score
        d_phi_t = -float(grad @ step_dir)
        psi_t = _psi(a_t, phi_t, phi_0, d_phi_0, mu)
        d_psi_t = _dpsi(d_phi_t, d_phi_0, mu)
        step_iterations = 0
        while (
            not interval_converged and step_iterations < max_step_iterations and (psi_t > 0 or d_phi_t > -nu * d_phi_0)
        ):
            if open_interval:
                a_t = _trial_value(a_l, f_l, g_l, a_u, f_u, g_u, a_t, psi_t, d_psi_t)
            else:
                a_t = _trial_value(a_l, f_l, g_l, a_u, f_u, g_u, a_t, phi_t, d_phi_t)
            a_t = max(min(a_t, step_max), step_min)
            score, grad, _ = self._derivatives(src, x + step_dir * a_t, False)
            phi_t = -score
            d_phi_t = -float(grad @ step_dir)
            psi_t = _psi(a_t, phi_t, phi_0, d_phi_0, mu)
            d_psi_t = _dpsi(d_phi_t, d_phi_0, mu)
            if open_interval and psi_t <= 0 and d_psi_t >= 0:
                open_interval = False
                f_l += phi_0 - mu * d_phi_0 * a_l
                g_l += mu * d_phi_0
                f_u += phi_0 - mu * d_phi_0 * a_u
                g_u += mu * d_phi_0
            if open_interval:
                interval_converged, (a_l, f_l, g_l, a_u, f_u, g_u) = _update_interval(
                    a_l, f_l, g_l, a_u, f_u, g_u, a_t, psi_t, d_psi_t
                )
            else:
                interval_converged, (a_l, f_l, g_l, a_u, f_u, g_u) = _update_interval(
                    a_l, f_l, g_l, a_u, f_u, g_u, a_t, phi_t, d_phi_t
                )
            step_iterations += 1
        if step_iterations:
            _, _, hess = self._derivatives(src, x + step_dir * a_t, True)
        return a_t, score, grad, hess, step_dir


def _newton_step(hess: FloatArray, grad: Vector6) -> Vector6:
    """The Newton direction for maximisation, ``-H^-1 g``, by the SVD pseudo-inverse as Eigen's JacobiSVD."""
    return np.asarray(np.linalg.lstsq(hess, -grad, rcond=None)[0], dtype=np.float64)


def _psi(a: float, f_a: float, f_0: float, g_0: float, mu: float) -> float:
    return f_a - f_0 - mu * g_0 * a


def _dpsi(g_a: float, g_0: float, mu: float) -> float:
    return g_a - mu * g_0


def _update_interval(
    a_l: float, f_l: float, g_l: float, a_u: float, f_u: float, g_u: float, a_t: float, f_t: float, g_t: float
) -> tuple[bool, tuple[float, float, float, float, float, float]]:
    """PCL's updateIntervalMT: (interval converged, new end points)."""
    if f_t > f_l:
        return False, (a_l, f_l, g_l, a_t, f_t, g_t)
    if g_t * (a_l - a_t) > 0:
        return False, (a_t, f_t, g_t, a_u, f_u, g_u)
    if g_t * (a_l - a_t) < 0:
        return False, (a_t, f_t, g_t, a_l, f_l, g_l)
    return True, (a_l, f_l, g_l, a_u, f_u, g_u)


def _trial_value(
    a_l: float, f_l: float, g_l: float, a_u: float, f_u: float, g_u: float, a_t: float, f_t: float, g_t: float
) -> float:
    """PCL's trialValueSelectionMT (More and Thuente 1994, with Sun and Yuan 2006's interpolants)."""
    if a_t == a_l and a_t == a_u:
        return a_t
    if a_t == a_l:
        case = 4
    elif f_t > f_l:
        case = 1
    elif g_t * g_l < 0:
        case = 2
    elif abs(g_t) <= abs(g_l):
        case = 3
    else:
        case = 4
    if case == 4:
        z = 3 * (f_t - f_u) / (a_t - a_u) - g_t - g_u
        w = math.sqrt(z * z - g_t * g_u)
        return a_u + (a_t - a_u) * (w - g_u - z) / (g_t - g_u + 2 * w)
    z = 3 * (f_t - f_l) / (a_t - a_l) - g_t - g_l
    w = math.sqrt(z * z - g_t * g_l)
    a_c = a_l + (a_t - a_l) * (w - g_l - z) / (g_t - g_l + 2 * w)
    if case == 1:
        a_q = a_l - 0.5 * (a_l - a_t) * g_l / (g_l - (f_l - f_t) / (a_l - a_t))
        return a_c if abs(a_c - a_l) < abs(a_q - a_l) else 0.5 * (a_q + a_c)
    a_s = a_l - (a_l - a_t) / (g_l - g_t) * g_l
    if case == 2:
        return a_c if abs(a_c - a_t) >= abs(a_s - a_t) else a_s
    a_next = a_c if abs(a_c - a_t) < abs(a_s - a_t) else a_s
    if a_t > a_l:
        return min(a_t + 0.66 * (a_u - a_t), a_next)
    return max(a_t + 0.66 * (a_u - a_t), a_next)


def match_files(
    map_path: str | Path, scan_path: str | Path, T_map_sensor_init: npt.ArrayLike, config: NdtConfig | None = None
) -> NdtResult:
    """Read a map and a scan (PCD files) and align the scan from an initial pose."""
    from plan2pcd.pcd import read_pcd

    matcher = NdtMatcher(read_pcd(Path(map_path)).points, config)
    return matcher.align(read_pcd(Path(scan_path)).points, T_map_sensor_init)
