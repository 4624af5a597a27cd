"""Partial updates of a map, and differences between two maps.

``update_region`` changes a map inside a polygon only: it removes what is there, rebuilds it from an updated
drawing, or inserts a scan. Points outside the polygon are written back bit for bit. ``diff_maps`` tells what
changed between two maps and where.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from plan2pcd.errors import InputError, ParameterError
from plan2pcd.modes import PcdEncoding

FloatArray = npt.NDArray[np.float64]


def parse_polygon(text: str) -> FloatArray:
    """``"x1,y1 x2,y2 x3,y3 ..."`` as an ``(N, 2)`` array."""
    try:
        pts = [tuple(float(v) for v in p.split(",")) for p in text.split()]
    except ValueError:
        pts = []
    if len(pts) < 3 or any(len(p) != 2 for p in pts):
        raise ParameterError(f'expected a polygon as "X1,Y1 X2,Y2 X3,Y3 ..." (three or more corners), got {text!r}')
    return np.array(pts, dtype=np.float64)


def _segments_cross(p1: FloatArray, p2: FloatArray, q1: FloatArray, q2: FloatArray) -> bool:
    def orient(a: FloatArray, b: FloatArray, c: FloatArray) -> float:
        return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    return (d1 * d2 < 0) and (d3 * d4 < 0)


def check_polygon(polygon: npt.ArrayLike) -> FloatArray:
    """A simple polygon (no edge crosses another) with a non-zero area, or a :class:`ParameterError`."""
    poly = np.asarray(polygon, dtype=np.float64).reshape(-1, 2)
    if len(poly) < 3 or not np.isfinite(poly).all():
        raise ParameterError(f"a region needs three or more finite corners, got {len(poly)}")
    n = len(poly)
    for i in range(n):
        for j in range(i + 1, n):
            if j == i + 1 or (i == 0 and j == n - 1):
                continue  # neighbouring edges share a corner
            if _segments_cross(poly[i], poly[(i + 1) % n], poly[j], poly[(j + 1) % n]):
                raise ParameterError(f"the region's edges {i + 1} and {j + 1} cross: expected a simple polygon")
    x, y = poly[:, 0], poly[:, 1]
    if abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))) < 1e-12:
        raise ParameterError("the region has no area")
    return poly


@numba.njit(cache=True)
def _inside_kernel(points: FloatArray, poly: FloatArray, lo: FloatArray, hi: FloatArray) -> npt.NDArray[np.bool_]:
    # One pass: a bounding-box test, then even-odd ray casting for the points in the box.
    n, m = points.shape[0], poly.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        x, y = points[i, 0], points[i, 1]
        if x < lo[0] or x > hi[0] or y < lo[1] or y > hi[1]:
            continue
        c = False
        j = m - 1
        for k in range(m):
            xk, yk, xj, yj = poly[k, 0], poly[k, 1], poly[j, 0], poly[j, 1]
            if (yk > y) != (yj > y) and x < (xj - xk) * (y - yk) / (yj - yk) + xk:
                c = not c
            j = k
        out[i] = c
    return out


def inside(points: FloatArray, polygon: FloatArray) -> npt.NDArray[np.bool_]:
    """Which points have their (x, y) inside the polygon (even-odd rule)."""
    poly = np.ascontiguousarray(polygon, dtype=np.float64)
    pts = np.ascontiguousarray(points, dtype=np.float64)
    return np.asarray(_inside_kernel(pts, poly, poly.min(axis=0), poly.max(axis=0)), dtype=np.bool_)


@dataclass(frozen=True)
class RegionUpdate:
    """The result of a region update: the new points and what changed."""

    points: FloatArray
    removed: int
    added: int
    kept: int


def check_region_overlaps(points: FloatArray, poly: FloatArray) -> None:
    """A :class:`ParameterError` when the region's bounding box misses the map's."""
    from plan2pcd.ndt import _bounds

    lo3, hi3 = _bounds(np.ascontiguousarray(points, dtype=np.float64))
    lo, hi = lo3[:2], hi3[:2]
    plo, phi = poly.min(axis=0), poly.max(axis=0)
    if (phi < lo).any() or (plo > hi).any():
        raise ParameterError(
            f"the region ({plo[0]:g}..{phi[0]:g}, {plo[1]:g}..{phi[1]:g} m) lies outside the map "
            f"({lo[0]:.2f}..{hi[0]:.2f}, {lo[1]:.2f}..{hi[1]:.2f} m)"
        )


def update_points(
    map_points: FloatArray, polygon: npt.ArrayLike, new_points: FloatArray | None = None, check_overlap: bool = True
) -> RegionUpdate:
    """Replace what lies inside the polygon by ``new_points`` (those of them inside it); ``None`` removes.

    Points outside the polygon come out unchanged and in their order, the new ones after them.
    """
    poly = check_polygon(polygon)
    if check_overlap:
        check_region_overlaps(map_points, poly)
    old_in = inside(map_points, poly)
    add = np.empty((0, 3))
    if new_points is not None and len(new_points):
        add = np.ascontiguousarray(new_points[inside(new_points, poly)], dtype=np.float64)
    kept = np.compress(~old_in, map_points, axis=0)  # twice as fast as boolean indexing here
    points = np.concatenate([kept, add]) if len(add) else kept
    removed = int(old_in.sum())
    return RegionUpdate(points, removed, len(add), len(map_points) - removed)


@dataclass(frozen=True)
class MapDiff:
    """What changed between two maps."""

    unchanged: int
    removed: int  # points of the old map with no point of the new one within the tolerance
    added: int
    changed_cells: list[dict[str, float]]  # 1 m cells (x, y) with changes, with counts
    bounds_removed: list[float] | None
    bounds_added: list[float] | None
    removed_points: FloatArray
    added_points: FloatArray

    def to_dict(self) -> dict[str, Any]:
        return {
            "unchanged": self.unchanged, "removed": self.removed, "added": self.added,
            "bounds_removed": self.bounds_removed, "bounds_added": self.bounds_added,
            "changed_cells": self.changed_cells[:100],
        }  # fmt: skip


def diff_points(old: FloatArray, new: FloatArray, tolerance_m: float = 1e-4, cell_m: float = 1.0) -> MapDiff:
    """Points of each map without a counterpart in the other within ``tolerance_m``, and where they are."""
    if tolerance_m < 0:
        raise ParameterError(f"tolerance must be >= 0, got {tolerance_m}")
    if len(old) == 0 or len(new) == 0:
        raise InputError("both maps must have points")
    d_old, _ = cKDTree(new).query(old, distance_upper_bound=tolerance_m + 1e-12)
    d_new, _ = cKDTree(old).query(new, distance_upper_bound=tolerance_m + 1e-12)
    removed, added = old[~np.isfinite(d_old)], new[~np.isfinite(d_new)]
    cells: dict[tuple[int, int], list[int]] = {}
    for k, pts in ((0, removed), (1, added)):
        if len(pts):
            ij, counts = np.unique(np.floor(pts[:, :2] / cell_m).astype(np.int64), axis=0, return_counts=True)
            for (i, j), c in zip(ij.tolist(), counts.tolist(), strict=True):
                cells.setdefault((i, j), [0, 0])[k] = c
    changed = [
        {"x": (i + 0.5) * cell_m, "y": (j + 0.5) * cell_m, "removed": r, "added": a}
        for (i, j), (r, a) in sorted(cells.items(), key=lambda kv: -(kv[1][0] + kv[1][1]))
    ]

    def box(p: FloatArray) -> list[float] | None:
        return None if len(p) == 0 else [*p.min(axis=0).round(3).tolist(), *p.max(axis=0).round(3).tolist()]

    return MapDiff(int(np.isfinite(d_old).sum()), len(removed), len(added), changed, box(removed), box(added),
                   removed, added)  # fmt: skip


def render_diff(old: FloatArray, diff: MapDiff, path: Any, force: bool) -> None:
    """A top view: unchanged points grey, removed red, added green."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from plan2pcd.outputs import write_atomic

    fig, ax = plt.subplots(figsize=(10, 7), constrained_layout=True)
    step = max(1, len(old) // 200_000)
    ax.scatter(old[::step, 0], old[::step, 1], s=0.5, c="0.75", label="map")
    if diff.removed:
        ax.scatter(
            diff.removed_points[:, 0], diff.removed_points[:, 1], s=2, c="tab:red", label=f"removed ({diff.removed:,})"
        )
    if diff.added:
        ax.scatter(
            diff.added_points[:, 0], diff.added_points[:, 1], s=2, c="tab:green", label=f"added ({diff.added:,})"
        )
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("map differences, top view")
    ax.legend(loc="upper right", markerscale=6)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    write_atomic(path, buf.getvalue(), force)


def apply_update(points: FloatArray, step: Any, recipe: Any) -> tuple[FloatArray, dict[str, Any], Any]:
    """Replay one recorded update on map points; returns the points, figures and the step with hashes."""
    from pathlib import Path

    from plan2pcd.build import build_map, placed_scan
    from plan2pcd.imageio import file_sha256
    from plan2pcd.merge import merge_points

    gap = recipe.sampling.gap_m
    if step.action == "merge":
        scan_map, digest = placed_scan(step.scan, recipe)
        out = merge_points(points, scan_map, gap, step.scan.keyframe_radius_m, step.scan.replace_footprint,
                           recipe.extrusion.z_min_m)  # fmt: skip
        step = step.model_copy(update={"scan": step.scan.model_copy(update={"scan_sha256": digest})})
        return out.points, {"action": "merge", "added": out.added, "removed": out.map_removed}, step
    poly = np.asarray(step.region_m, dtype=np.float64)
    if step.action == "remove":
        res = update_points(points, poly, None, check_overlap=False)
    elif step.action == "drawing":
        digest = file_sha256(Path(step.drawing))
        if step.drawing_sha256 is not None and step.drawing_sha256 != digest:
            raise InputError(f"{step.drawing} has changed since the recipe was written (sha256 {digest[:12]}...)")
        sub = recipe.model_copy(update={"drawing": Path(step.drawing), "drawing_sha256": None, "merges": [],
                                        "updates": []})  # fmt: skip
        res = update_points(points, poly, build_map(sub).points, check_overlap=False)
        step = step.model_copy(update={"drawing_sha256": digest})
    else:  # scan: added inside the region, without the points that duplicate the map
        scan_map, digest = placed_scan(step.scan, recipe)
        region = inside(points, poly)
        merged = merge_points(points[region], scan_map[inside(scan_map, poly)], gap, step.scan.keyframe_radius_m,
                              step.scan.replace_footprint, recipe.extrusion.z_min_m)  # fmt: skip
        res = RegionUpdate(np.concatenate([points[~region], merged.points]), merged.map_removed, merged.added,
                           int((~region).sum()))  # fmt: skip
        step = step.model_copy(update={"scan": step.scan.model_copy(update={"scan_sha256": digest})})
    pts = res.points.astype(np.float32).astype(np.float64)
    return pts, {"action": step.action, "removed": res.removed, "added": res.added}, step


def apply_updates(points: FloatArray, recipe: Any) -> tuple[FloatArray, list[dict[str, Any]]]:
    """Replay a recipe's updates in order. Each figure carries its step (with file hashes) under ``step``."""
    figures = []
    for step in recipe.updates:
        points, fig, done = apply_update(points, step, recipe)
        fig["step"] = done
        figures.append(fig)
    return points, figures


@dataclass
class UpdateReport:
    """What ``update_map`` did."""

    action: str
    region_m: FloatArray
    removed: int
    added: int
    kept: int
    output: Any
    recipe_path: Any
    rebuildable: bool
    elapsed_s: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "action": self.action, "region_m": self.region_m.tolist(), "removed": self.removed, "added": self.added,
            "kept": self.kept, "output": str(self.output), "recipe": str(self.recipe_path),
            "rebuildable": self.rebuildable, "elapsed_s": self.elapsed_s,
        }  # fmt: skip


def region_from_pixels(polygon_px: FloatArray, recipe: Any) -> FloatArray:
    """A polygon in drawing pixels, in map metres by the recipe's scale and placement."""
    from pathlib import Path

    from plan2pcd.build import resolve_scale
    from plan2pcd.calibration import PixelToMap
    from plan2pcd.imageio import probe

    info = probe(Path(recipe.drawing))
    scale = resolve_scale(recipe.scale, (info.width, info.height))
    crop = recipe.preprocess.crop or (0, 0, info.width, info.height)
    origin = recipe.scale.origin_px if recipe.scale.origin_px is not None else (float(crop[0]), float(crop[3]))
    return PixelToMap(scale.metres_per_pixel, origin, recipe.scale.rotate_deg).apply(polygon_px)


def update_map(
    map_path: Any,
    output: Any,
    polygon: npt.ArrayLike,
    *,
    action: str = "remove",
    pixels: bool = False,
    drawing: Any = None,
    scan: Any = None,
    T_map_scan_init: FloatArray | None = None,
    units: str = "m",
    up: str = "z",
    refine: bool = True,
    accept: bool = False,
    force: bool = False,
) -> UpdateReport:
    """Change a map inside a region only and write the result (points outside it bit for bit as they were).

    ``action``: ``remove`` (everything in the region), ``drawing`` (rebuild the region from an updated
    drawing, with the map's recipe), or ``scan`` (insert a scan, placed from ``T_map_scan_init`` as ``merge``
    places it). The region is a polygon in map metres, or in drawing pixels with ``pixels``. The map's recipe
    is extended with the update when it describes the map, so that the result rebuilds exactly.
    """
    import time
    from pathlib import Path

    from plan2pcd.build import recipe_path_for, recipe_yaml
    from plan2pcd.imageio import file_sha256
    from plan2pcd.merge import median_spacing, recipe_of, register_scan
    from plan2pcd.outputs import check_writable, write_atomic
    from plan2pcd.pcd import encode_pcd, read_pcd
    from plan2pcd.recipe import MergeStep, UpdateStep

    t0 = time.perf_counter()
    map_path, output = Path(map_path), Path(output)
    out_recipe = recipe_path_for(output)
    check_writable([output, out_recipe], force)
    if action not in ("remove", "drawing", "scan"):
        raise ParameterError(f"expected an update action remove, drawing or scan, got {action!r}")
    cloud = read_pcd(map_path)
    recipe = recipe_of(map_path)
    if (pixels or action == "drawing") and recipe is None:
        raise InputError(
            f"{map_path} has no recipe that describes it ({recipe_path_for(map_path).name} missing or for another "
            "file): a region in drawing pixels and a rebuild from a drawing need the map's recipe"
        )
    poly = np.asarray(polygon, dtype=np.float64).reshape(-1, 2)
    if pixels:
        poly = region_from_pixels(check_polygon(poly), recipe)
    poly = check_polygon(poly)
    step: UpdateStep | None = None
    gap = recipe.sampling.gap_m if recipe is not None else median_spacing(cloud.points)
    if action == "remove":
        res = update_points(cloud.points, poly, None)
        step = UpdateStep(action="remove", region_m=_corners(poly))
    elif action == "drawing":
        if drawing is None:
            raise ParameterError("a drawing update needs the updated drawing (--drawing)")
        step = UpdateStep(action="drawing", region_m=_corners(poly), drawing=Path(drawing).resolve(),
                          drawing_sha256=file_sha256(Path(drawing)))  # fmt: skip
        check_region_overlaps(cloud.points, poly)
        pts, fig, step = apply_update(cloud.points, step, recipe)
        res = RegionUpdate(pts, fig["removed"], fig["added"], len(pts) - fig["added"])
    else:
        if scan is None or T_map_scan_init is None:
            raise ParameterError("a scan update needs the scan and its rough pose (--scan, --at)")
        from plan2pcd.scans import read_scan

        check_region_overlaps(cloud.points, poly)
        sc = read_scan(scan, units, up, mesh_spacing_m=gap / 2)
        t = np.asarray(T_map_scan_init, dtype=np.float64)
        if refine:
            placement = register_scan(cloud.points, sc.points, t, gap)
            if not placement.accepted and not accept:
                from plan2pcd.merge import PlacementError

                raise PlacementError(
                    f"{placement.verdict} fit, nothing written: {placement.reason} (--accept merges anyway)"
                )
            t = placement.T_map_scan
        mstep = MergeStep(scan=Path(scan).resolve(), scan_sha256=file_sha256(Path(scan)), units=units, up=up,
                          T_map_scan=t.tolist())  # fmt: skip
        step = UpdateStep(action="scan", region_m=_corners(poly), scan=mstep)
        fake = _RecipeView(gap, recipe.extrusion.z_min_m if recipe is not None else float(cloud.points[:, 2].min()))
        pts, fig, step = apply_update(cloud.points, step, recipe if recipe is not None else fake)
        res = RegionUpdate(pts, fig["removed"], fig["added"], len(pts) - fig["added"])
    fmt = recipe.output.format if recipe is not None else PcdEncoding(cloud.encoding)
    data = encode_pcd(res.points, fmt)
    write_atomic(output, data, force)
    import hashlib

    import yaml

    if recipe is not None:
        new_recipe = recipe.model_copy(update={"updates": [*recipe.updates, step]})
        rep = {"update": {"action": action, "removed": res.removed, "added": res.added},
               "map_sha256": hashlib.sha256(data).hexdigest()}  # fmt: skip
        write_atomic(out_recipe, recipe_yaml(new_recipe, rep, out_recipe).encode("utf-8"), force)
    else:
        doc = {"updated_from": {"map": str(map_path.resolve()), "sha256": file_sha256(map_path)},
               "updates": [step.model_dump(mode="json")]}  # fmt: skip
        text = "# plan2pcd update record (the base map has no recipe, so this map cannot be rebuilt from it)\n"
        write_atomic(out_recipe, (text + yaml.safe_dump(doc, sort_keys=False)).encode("utf-8"), force)
    return UpdateReport(action, poly, res.removed, res.added, res.kept, output, out_recipe, recipe is not None,
                        time.perf_counter() - t0)  # fmt: skip


@dataclass(frozen=True)
class _Sampling:
    gap_m: float


@dataclass(frozen=True)
class _Extrusion:
    z_min_m: float


class _RecipeView:
    """The two recipe values a scan update needs, for a map that has no recipe."""

    def __init__(self, gap_m: float, z_min_m: float) -> None:
        self.sampling = _Sampling(gap_m)
        self.extrusion = _Extrusion(z_min_m)


def _corners(poly: FloatArray) -> list[tuple[float, float]]:
    return [(float(x), float(y)) for x, y in poly]


def diff_maps(old_path: Any, new_path: Any, tolerance_m: float = 1e-4, preview: Any = None,
              force: bool = False) -> MapDiff:  # fmt: skip
    """Compare two PCD maps: points removed, added and unchanged, where, and optionally a picture."""
    from pathlib import Path

    from plan2pcd.pcd import read_pcd

    old, new = read_pcd(Path(old_path)).points, read_pcd(Path(new_path)).points
    diff = diff_points(old, new, tolerance_m)
    if preview is not None:
        render_diff(old, diff, Path(preview), force)
    return diff
