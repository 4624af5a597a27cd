"""Placing a tablet scan in a map: what the drawing lacks (machines, shelving, stairways).

The user gives a rough pose (or two point correspondences between scan and map); the scan, with the piece of
wall scanned with it (the key frame), is registered onto the map by Open3D's generalized ICP, coarse to fine,
and the result is judged by its overlap with the map. Pure: arrays in, a :class:`Placement` out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from plan2pcd.errors import InputError, ParameterError
from plan2pcd.geometry.transforms import matrix_from_xyzrpy, pose_error, transform_points
from plan2pcd.modes import Verdict

FloatArray = npt.NDArray[np.float64]

# Coarse to fine: (voxel size, largest correspondence distance) in metres. The first stage's reach of 2.5 m is
# what makes a start 1 m and 15 degrees off recoverable.
STAGES = ((0.5, 2.5), (0.25, 1.0), (0.1, 0.4), (0.05, 0.15))
YAW_STARTS_DEG = (0.0, -10.0, 10.0)


@dataclass(frozen=True)
class Placement:
    """Where a scan goes in the map, and how well it fits there."""

    T_map_scan: FloatArray
    fitness: float  # share of scan points with a map point within `threshold_m` (the overlap)
    rmse_m: float  # RMS distance of those points to their nearest map point
    threshold_m: float
    verdict: Verdict
    reason: str
    alternatives: list[dict[str, float]] = field(default_factory=list)

    @property
    def accepted(self) -> bool:
        return self.verdict in (Verdict.GOOD, Verdict.GIVEN)

    def to_dict(self) -> dict[str, Any]:
        return {
            "T_map_scan": self.T_map_scan.tolist(), "fitness": self.fitness, "rmse_m": self.rmse_m,
            "threshold_m": self.threshold_m, "verdict": self.verdict.value, "reason": self.reason,
            "alternatives": self.alternatives,
        }  # fmt: skip


def pose_from_correspondences(scan_xy: npt.ArrayLike, map_xy: npt.ArrayLike, z: float = 0.0) -> FloatArray:
    """The rigid 2D transform (yaw and translation, least squares) taking scan points onto map points; at
    least two pairs, at distinct places."""
    s = np.asarray(scan_xy, dtype=np.float64).reshape(-1, 2)
    m = np.asarray(map_xy, dtype=np.float64).reshape(-1, 2)
    if len(s) < 2 or len(s) != len(m):
        raise ParameterError(f"expected two or more scan-map point pairs, got {len(s)} scan and {len(m)} map points")
    if np.linalg.norm(s - s.mean(0), axis=1).max() < 1e-6 or np.linalg.norm(m - m.mean(0), axis=1).max() < 1e-6:
        raise ParameterError("the corresponding points must be at distinct places")
    cs, cm = s.mean(0), m.mean(0)
    h = (s - cs).T @ (m - cm)
    yaw = math.atan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
    c, si = math.cos(yaw), math.sin(yaw)
    t = cm - np.array([[c, -si], [si, c]]) @ cs
    return matrix_from_xyzrpy(float(t[0]), float(t[1]), z, 0.0, 0.0, yaw)


def parse_matches(texts: list[str], z: float = 0.0) -> FloatArray:
    """``"SX,SY MX,MY"`` pairs (a scan point and the map point it is) as the pose they give."""
    pairs = []
    for text in texts:
        try:
            v = [float(p) for p in text.replace(",", " ").split()]
        except ValueError:
            v = []
        if len(v) != 4 or not all(math.isfinite(a) for a in v):
            raise ParameterError(f'expected a match as "SX,SY MX,MY" (metres), got {text!r}')
        pairs.append(v)
    return pose_from_correspondences([p[:2] for p in pairs], [p[2:] for p in pairs], z)


def _cloud(points: FloatArray, voxel: float) -> Any:
    import open3d as o3d  # Open3D (a second to import) loads only when a scan is placed

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    return pc.voxel_down_sample(voxel) if voxel > 0 else pc


def fit_of(map_tree: cKDTree, scan_map: FloatArray, threshold: float) -> tuple[float, float]:
    """Overlap (share of points within ``threshold`` of the map) and the RMS distance of those points."""
    d, _ = map_tree.query(scan_map, distance_upper_bound=threshold)
    ok = np.isfinite(d)
    if not ok.any():
        return 0.0, float("inf")
    return float(ok.mean()), float(np.sqrt(np.mean(d[ok] ** 2)))


def register_scan(
    map_points: FloatArray,
    scan_points: FloatArray,
    T_map_scan_init: FloatArray,
    gap_m: float,
    min_fitness: float = 0.2,
) -> Placement:
    """Refine a rough pose of the scan in the map by generalized ICP, from the given start and from starts
    turned 10 degrees either way; judge the result by its overlap with the map."""
    try:
        import open3d as o3d
    except ImportError:  # pragma: no cover - depends on the installation
        raise InputError("placing scans needs Open3D: pip install 'plan2pcd[open3d]'") from None
    reg = o3d.pipelines.registration
    threshold = max(1.5 * gap_m, 0.2)
    tree = cKDTree(map_points)
    fix_z = not _has_horizontal_surfaces(map_points, transform_points(T_map_scan_init, scan_points), gap_m)
    results = []
    for yaw in YAW_STARTS_DEG:
        t = T_map_scan_init @ matrix_from_xyzrpy(0, 0, 0, 0, 0, math.radians(yaw))
        for voxel, reach in STAGES:
            src = _cloud(scan_points, voxel)
            dst = _cloud(map_points, max(voxel, 0.5 * gap_m))
            if len(src.points) < 10 or len(dst.points) < 10:
                continue
            res = reg.registration_generalized_icp(
                src, dst, reach, t, reg.TransformationEstimationForGeneralizedICP(),
                reg.ICPConvergenceCriteria(relative_fitness=1e-7, relative_rmse=1e-7, max_iteration=60),
            )  # fmt: skip
            t = np.array(res.transformation, dtype=np.float64)  # Open3D's own buffer is read-only
            if fix_z:  # walls alone do not tell the height: keep the given one
                t = _keep_level(t)
                t[2, 3] = T_map_scan_init[2, 3]
        t = _keep_level(t)
        fitness, rmse = fit_of(tree, transform_points(t, scan_points), threshold)
        results.append((fitness, rmse, t, yaw))
    results.sort(key=lambda r: (-r[0], r[1]))
    best_fit, best_rmse, best_t, _ = results[0]
    alternatives = []
    ambiguous = False
    for fitness, rmse, t, yaw in results[1:]:
        dt, dr = pose_error(t, best_t)
        alternatives.append(
            {"start_yaw_deg": yaw, "fitness": fitness, "rmse_m": rmse, "offset_m": dt, "offset_deg": dr}
        )
        if fitness >= 0.95 * best_fit and (dt > 0.1 or dr > 2.0):
            ambiguous = True
    if best_fit < min_fitness:
        verdict, reason = (
            Verdict.POOR,
            (
                f"only {best_fit:.0%} of the scan lies within {threshold:.2f} m of the map (at least {min_fitness:.0%} "
                "needed): the scan has too little in common with the map, or the start is too far off"
            ),
        )
    elif ambiguous:
        verdict, reason = (
            Verdict.AMBIGUOUS,
            (
                "starts 10 degrees apart ended at different poses that fit about as well: scan more of the walls "
                "around the object (a corner), or give two point correspondences"
            ),
        )
    else:
        verdict, reason = (
            Verdict.GOOD,
            f"{best_fit:.0%} of the scan within {threshold:.2f} m of the map, RMS {best_rmse:.3f} m",
        )
    return Placement(best_t, best_fit, best_rmse, threshold, verdict, reason, alternatives)


def _has_horizontal_surfaces(map_points: FloatArray, scan_map: FloatArray, gap_m: float) -> bool:
    """Whether the map has floor or other level surfaces (normals within 35 degrees of vertical) around the
    scan: without them a registration cannot find the scan's height."""
    import open3d as o3d

    lo, hi = scan_map[:, :2].min(axis=0) - 1.0, scan_map[:, :2].max(axis=0) + 1.0
    near = map_points[np.all((map_points[:, :2] >= lo) & (map_points[:, :2] <= hi), axis=1)]
    if len(near) < 20:
        return False
    pc = _cloud(near, gap_m)
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(12))
    nz = np.abs(np.asarray(pc.normals)[:, 2])
    return bool((nz > 0.82).mean() > 0.1)


def _keep_level(t: FloatArray) -> FloatArray:
    # A tablet scan is placed on the map's floor: keep only yaw of the rotation if roll and pitch are tiny
    # corrections (< 3 degrees); a scan that really is tilted keeps its full rotation.
    r = t[:3, :3]
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, r[2, 2]))))
    if tilt >= 3.0:
        return t
    yaw = math.atan2(r[1, 0], r[0, 0])
    return matrix_from_xyzrpy(t[0, 3], t[1, 3], t[2, 3], 0.0, 0.0, yaw)


def given_placement(map_points: FloatArray, scan_points: FloatArray, T_map_scan: FloatArray, gap_m: float) -> Placement:
    """A pose taken as it is (no registration), with its fit on the map."""
    threshold = max(1.5 * gap_m, 0.2)
    fitness, rmse = fit_of(cKDTree(map_points), transform_points(T_map_scan, scan_points), threshold)
    return Placement(T_map_scan, fitness, rmse, threshold, Verdict.GIVEN, "the pose was given and not refined")


def median_spacing(points: FloatArray) -> float:
    """The median nearest-neighbour distance of a map's points (of a sample of them on large maps)."""
    sample = points[:: max(1, len(points) // 20000)]
    d, _ = cKDTree(points).query(sample, k=2)
    return float(np.median(d[:, 1]))
