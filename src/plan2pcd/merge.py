"""Placing a tablet scan into a map and merging it: what the drawing lacks (machines, shelving, stairways).

The user gives a rough pose (or two point correspondences between scan and map); the scan, with the piece of
wall scanned with it (the key frame), is registered onto the map by Open3D's generalized ICP, coarse to fine.
Scan points that duplicate the map's walls are dropped, the rest is voxel filtered to the map's gap, and map
points under the object's footprint can be replaced.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from plan2pcd.errors import InputError, ParameterError
from plan2pcd.modes import PcdEncoding
from plan2pcd.ndt import voxel_filter
from plan2pcd.transforms import matrix_from_xyzrpy, pose_error, transform_points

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
    verdict: str  # "good", "poor" or "ambiguous"
    reason: str
    alternatives: list[dict[str, float]] = field(default_factory=list)

    @property
    def accepted(self) -> bool:
        return self.verdict in ("good", "given")

    def to_dict(self) -> dict[str, Any]:
        return {
            "T_map_scan": self.T_map_scan.tolist(), "fitness": self.fitness, "rmse_m": self.rmse_m,
            "threshold_m": self.threshold_m, "verdict": self.verdict, "reason": self.reason,
            "alternatives": self.alternatives,
        }  # fmt: skip


def pose_from_at(x: float, y: float, yaw_deg: float, z: float = 0.0) -> FloatArray:
    """The scan's pose in the map from a rough position and heading (the scan's origin at x, y, z)."""
    return matrix_from_xyzrpy(x, y, z, 0.0, 0.0, math.radians(yaw_deg))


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


def _cloud(points: FloatArray, voxel: float) -> Any:
    import open3d as o3d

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
    T_init: FloatArray,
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
    fix_z = not _has_horizontal_surfaces(map_points, transform_points(T_init, scan_points), gap_m)
    results = []
    for yaw in YAW_STARTS_DEG:
        t = T_init @ matrix_from_xyzrpy(0, 0, 0, 0, 0, math.radians(yaw))
        for voxel, reach in STAGES:
            src = _cloud(scan_points, voxel)
            dst = _cloud(map_points, max(voxel, 0.5 * gap_m))
            if len(src.points) < 10 or len(dst.points) < 10:
                continue
            res = reg.registration_generalized_icp(
                src, dst, reach, t, reg.TransformationEstimationForGeneralizedICP(),
                reg.ICPConvergenceCriteria(relative_fitness=1e-7, relative_rmse=1e-7, max_iteration=60),
            )  # fmt: skip
            t = np.asarray(res.transformation)
            if fix_z:  # walls alone do not tell the height: keep the given one
                t = _keep_level(t)
                t[2, 3] = T_init[2, 3]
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
            "poor",
            (
                f"only {best_fit:.0%} of the scan lies within {threshold:.2f} m of the map (at least {min_fitness:.0%} "
                "needed): the scan has too little in common with the map, or the start is too far off"
            ),
        )
    elif ambiguous:
        verdict, reason = (
            "ambiguous",
            (
                "starts 10 degrees apart ended at different poses that fit about as well: scan more of the walls "
                "around the object (a corner), or give two point correspondences"
            ),
        )
    else:
        verdict, reason = (
            "good",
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


@dataclass(frozen=True)
class MergeOutcome:
    """The merged points and what happened to each part."""

    points: FloatArray
    added: int  # scan points added (after the voxel filter)
    keyframe_dropped: int  # scan points that duplicated the map's walls
    map_removed: int  # map points removed under the object's footprint
    footprint_cells: int


def merge_points(
    map_points: FloatArray,
    scan_map: FloatArray,
    gap_m: float,
    keyframe_radius_m: float | None = None,
    replace_footprint: bool = False,
    floor_z: float | None = None,
) -> MergeOutcome:
    """Merge scan points (already in the map frame) into the map: voxel filter to the gap, drop scan points
    within ``keyframe_radius_m`` (default: the gap) of a map point, and with ``replace_footprint`` remove the
    map points whose (x, y) falls in the footprint of the object (the scan points above the floor)."""
    radius = gap_m if keyframe_radius_m is None else keyframe_radius_m
    scan_f = voxel_filter(scan_map, gap_m)
    d, _ = cKDTree(map_points).query(scan_f, distance_upper_bound=radius)
    new = scan_f[~np.isfinite(d)]
    keep_map = np.ones(len(map_points), dtype=bool)
    cells = 0
    if replace_footprint and len(new):
        z0 = float(np.min(map_points[:, 2])) if floor_z is None else floor_z
        obj = new[new[:, 2] > z0 + gap_m]
        if len(obj):
            from plan2pcd.extrude import interior_cells

            lo = obj[:, :2].min(axis=0) - gap_m
            ij = np.floor((obj[:, :2] - lo) / gap_m).astype(np.int64)
            shape = ij.max(axis=0) + 3
            occ = np.zeros((shape[1], shape[0]), dtype=np.uint8)
            occ[ij[:, 1] + 1, ij[:, 0] + 1] = 1
            import cv2

            occ = cv2.dilate(occ, np.ones((3, 3), np.uint8))
            footprint = occ.astype(bool) | interior_cells(occ, 1)
            cells = int(footprint.sum())
            mij = np.floor((map_points[:, :2] - lo) / gap_m).astype(np.int64) + 1
            inside = (mij[:, 0] >= 0) & (mij[:, 1] >= 0) & (mij[:, 0] < shape[0]) & (mij[:, 1] < shape[1])
            hit = np.zeros(len(map_points), dtype=bool)
            hit[inside] = footprint[mij[inside, 1], mij[inside, 0]]
            keep_map &= ~hit
    points = np.concatenate([map_points[keep_map], new]).astype(np.float32).astype(np.float64)
    return MergeOutcome(points, len(new), len(scan_f) - len(new), int((~keep_map).sum()), cells)


class PlacementError(InputError):
    """The scan's fit on the map is poor or ambiguous, and merging it anyway was not asked for."""


@dataclass
class MergeReport:
    """What ``merge_scan`` did."""

    placement: Placement
    T_map_scan_init: FloatArray
    outcome: MergeOutcome
    output: Any
    recipe_path: Any
    rebuildable: bool
    preview_path: Any = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "placement": self.placement.to_dict(), "T_map_scan_init": self.T_map_scan_init.tolist(),
            "added": self.outcome.added, "keyframe_dropped": self.outcome.keyframe_dropped,
            "map_removed": self.outcome.map_removed, "points": len(self.outcome.points), "output": str(self.output),
            "recipe": str(self.recipe_path), "rebuildable": self.rebuildable,
        }  # fmt: skip


def merge_scan(
    map_path: Any,
    scan_path: Any,
    output: Any,
    *,
    T_map_scan_init: FloatArray,
    units: str = "m",
    up: str = "z",
    gap_m: float | None = None,
    replace_footprint: bool = False,
    keyframe_radius_m: float | None = None,
    min_fitness: float = 0.2,
    accept: bool = False,
    refine: bool = True,
    force: bool = False,
    preview: Any = None,
) -> MergeReport:
    """Place a scan file into a map file and write the merged map, with its recipe beside it.

    The map's own recipe (``MAP.yaml`` from ``plan2pcd build``) is extended with the merge, so that
    ``plan2pcd build --recipe OUT.yaml`` rebuilds the merged map exactly; a map without a recipe gets a record
    of the merge instead. A poor or ambiguous fit raises :class:`PlacementError` unless ``accept``; with
    ``refine=False`` the initial pose is used as it is.
    """
    from pathlib import Path

    import yaml

    from plan2pcd.build import recipe_path_for, recipe_yaml
    from plan2pcd.imageio import file_sha256
    from plan2pcd.outputs import check_writable, write_atomic
    from plan2pcd.pcd import encode_pcd, read_pcd
    from plan2pcd.recipe import MergeStep
    from plan2pcd.scans import read_scan
    from plan2pcd.transforms import check_transform

    map_path, scan_path, output = Path(map_path), Path(scan_path), Path(output)
    out_recipe = recipe_path_for(output)
    targets = [output, out_recipe] + ([Path(preview)] if preview is not None else [])
    check_writable(targets, force)
    t_init = check_transform(T_map_scan_init, "the initial pose of the scan")
    cloud = read_pcd(map_path)
    recipe = recipe_of(map_path)
    gap = gap_m or (recipe.sampling.gap_m if recipe is not None else median_spacing(cloud.points))
    scan = read_scan(scan_path, units, up, mesh_spacing_m=gap / 2, seed=0)
    if refine:
        placement = register_scan(cloud.points, scan.points, t_init, gap, min_fitness)
    else:
        threshold = max(1.5 * gap, 0.2)
        fitness, rmse = fit_of(cKDTree(cloud.points), transform_points(t_init, scan.points), threshold)
        placement = Placement(t_init, fitness, rmse, threshold, "given", "the pose was given and not refined")
    if preview is not None and (placement.accepted or accept):
        _write_preview(Path(preview), cloud.points, scan.points, t_init, placement.T_map_scan, force)
    if not placement.accepted and not accept:
        raise PlacementError(f"{placement.verdict} fit, nothing written: {placement.reason} (--accept merges anyway)")
    z_floor = recipe.extrusion.z_min_m if recipe is not None else None
    outcome = merge_points(cloud.points, transform_points(placement.T_map_scan, scan.points), gap,
                           keyframe_radius_m, replace_footprint, z_floor)  # fmt: skip
    step = MergeStep(
        scan=scan_path.resolve(), scan_sha256=file_sha256(scan_path), units=units, up=up,
        T_map_scan=placement.T_map_scan.tolist(), replace_footprint=replace_footprint,
        keyframe_radius_m=keyframe_radius_m,
    )  # fmt: skip
    fmt = recipe.output.format if recipe is not None else PcdEncoding(cloud.encoding)
    inten = None
    if recipe is not None and recipe.output.intensity is not None:
        inten = np.full(len(outcome.points), recipe.output.intensity, dtype=np.float32)
    data = encode_pcd(outcome.points, fmt, inten)
    write_atomic(output, data, force)
    record: dict[str, Any] = {"placement": placement.to_dict(), "added": outcome.added,
                              "keyframe_dropped": outcome.keyframe_dropped,
                              "map_removed": outcome.map_removed}  # fmt: skip
    if recipe is not None:
        import hashlib

        if recipe.updates:  # keep the order of edits: a merge after an update is replayed after it
            from plan2pcd.recipe import UpdateStep

            new_recipe = recipe.model_copy(update={"updates": [*recipe.updates, UpdateStep(action="merge", scan=step)]})
        else:
            new_recipe = recipe.model_copy(update={"merges": [*recipe.merges, step]})
        rep = {"merge": record, "map_sha256": hashlib.sha256(data).hexdigest()}
        write_atomic(out_recipe, recipe_yaml(new_recipe, rep, out_recipe).encode("utf-8"), force)
    else:
        doc = {"merged_into": {"map": str(map_path.resolve()), "sha256": file_sha256(map_path)},
               "merges": [step.model_dump(mode="json")], "report": {"merge": record}}  # fmt: skip
        text = "# plan2pcd merge record (the base map has no recipe, so this map cannot be rebuilt from it)\n"
        write_atomic(out_recipe, (text + yaml.safe_dump(doc, sort_keys=False)).encode("utf-8"), force)
    return MergeReport(placement, t_init, outcome, output, out_recipe, recipe is not None, preview)


def write_edit_recipe(path: Any, data: bytes, new_recipe: Any, base_map: Any, kind: str, record: dict[str, Any],
                      step: dict[str, Any], force: bool) -> None:  # fmt: skip
    """The YAML beside an edited map: the base recipe with the edit added (``new_recipe``), so that the map
    rebuilds exactly; or, for a base map without a recipe that describes it, a record of the edit."""
    import hashlib
    from pathlib import Path

    import yaml

    from plan2pcd.build import recipe_yaml
    from plan2pcd.imageio import file_sha256
    from plan2pcd.outputs import write_atomic

    path = Path(path)
    if new_recipe is not None:
        rep = {kind: record, "map_sha256": hashlib.sha256(data).hexdigest()}
        write_atomic(path, recipe_yaml(new_recipe, rep, path).encode("utf-8"), force)
        return
    base = Path(base_map)
    key = {"merge": ("merged_into", "merges"), "update": ("updated_from", "updates")}[kind]
    doc = {key[0]: {"map": str(base.resolve()), "sha256": file_sha256(base)}, key[1]: [step],
           "report": {kind: record}}  # fmt: skip
    text = f"# plan2pcd {kind} record (the base map has no recipe, so this map cannot be rebuilt from it)\n"
    write_atomic(path, (text + yaml.safe_dump(doc, sort_keys=False)).encode("utf-8"), force)


def recipe_of(map_path: Any) -> Any:
    """The recipe beside a map (``MAP.yaml``) if it describes this very file (by its hash), else None."""
    from pathlib import Path

    import yaml

    from plan2pcd.build import recipe_path_for
    from plan2pcd.imageio import file_sha256
    from plan2pcd.recipe import load_recipe

    path = recipe_path_for(Path(map_path))
    if not path.is_file():
        return None
    doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    if not isinstance(doc, dict) or "recipe" not in doc:
        return None
    if (doc.get("report") or {}).get("map_sha256") != file_sha256(Path(map_path)):
        return None
    return load_recipe(path)


def median_spacing(points: FloatArray) -> float:
    """The median nearest-neighbour distance of a map's points (of a sample of them on large maps)."""
    sample = points[:: max(1, len(points) // 20000)]
    d, _ = cKDTree(points).query(sample, k=2)
    return float(np.median(d[:, 1]))


def _write_preview(path: Any, map_points: FloatArray, scan: FloatArray, t0: FloatArray, t1: FloatArray,
                   force: bool) -> None:  # fmt: skip
    """Top and side views of the scan (red) over the map (grey), before and after refinement."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from plan2pcd.outputs import write_atomic

    before, after = transform_points(t0, scan), transform_points(t1, scan)
    lo = np.minimum(before.min(axis=0), after.min(axis=0)) - 2.0
    hi = np.maximum(before.max(axis=0), after.max(axis=0)) + 2.0
    near = map_points[np.all((map_points[:, :2] >= lo[:2]) & (map_points[:, :2] <= hi[:2]), axis=1)]
    fig, axes = plt.subplots(2, 2, figsize=(12, 9), constrained_layout=True)
    for col, (pts, title) in enumerate(((before, "before refinement"), (after, "after refinement"))):
        for row, (i, j, label) in enumerate(((0, 1, "top view (x, y)"), (0, 2, "side view (x, z)"))):
            ax = axes[row, col]
            ax.scatter(near[:, i], near[:, j], s=1, c="0.6", label="map")
            ax.scatter(pts[:, i], pts[:, j], s=1, c="tab:red", label="scan")
            ax.set_title(f"{label}, {title}")
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]" if j == 1 else "z [m]")
            ax.set_aspect("equal")
    axes[0, 0].legend(loc="upper right", markerscale=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    write_atomic(path, buf.getvalue(), force)
