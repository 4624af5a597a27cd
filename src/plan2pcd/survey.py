"""``--walls survey``: the map a LiDAR would make of the drawing's own extruded model.

A map made the paper's way holds surfaces no LiDAR sees (both faces of every wall, the inside of filled walls)
and lacks the floor, so NDT's voxel Gaussians sit off the surfaces that scans hit. Here the drawing's walls are
extruded to the recipe's height over a floor (and under a ceiling when one is given), a virtual LiDAR is placed
on a grid of poses in the building's free space, and the points its rays hit are voxel filtered to the gap.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from plan2pcd.calibration import PixelToMap
from plan2pcd.errors import DrawingError
from plan2pcd.extrude import interior_cells

FloatArray = npt.NDArray[np.float64]
MODEL_CELL_M = 0.05  # the extruded model's resolution


def wall_model(mask: npt.NDArray[np.uint8], to_map: PixelToMap, offset: tuple[int, int], z0: float, z1: float,
               ceiling: float | None) -> tuple[FloatArray, npt.NDArray[np.int64], FloatArray, float]:  # fmt: skip
    """Triangles of the walls (runs of wall cells along rows, extruded from ``z0`` to ``z1``), the floor and
    the ceiling; also the occupancy grid (cells of ``cell`` pixels) the model was made from."""
    from plan2pcd.sim import _box_mesh

    mpp = to_map.metres_per_pixel
    cell = max(1, round(MODEL_CELL_M / mpp))
    h, w = mask.shape
    gh, gw = -(-h // cell), -(-w // cell)
    padded = np.zeros((gh * cell, gw * cell), dtype=np.uint8)
    padded[:h, :w] = mask
    occ = padded.reshape(gh, cell, gw, cell).max(axis=(1, 3))
    verts, faces = [], []
    n = 0
    for r in range(gh):
        row = np.concatenate([[0], occ[r], [0]]).astype(np.int8)
        edges = np.flatnonzero(np.diff(row))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            v, f = _box_mesh(a * cell, r * cell, z0, b * cell, (r + 1) * cell, z1)
            verts.append(v)
            faces.append(f + n)
            n += len(v)
    if not verts:
        raise DrawingError("no walls to survey")
    v = np.concatenate(verts)
    uv = v[:, :2] + np.asarray(offset, dtype=np.float64)
    v[:, :2] = to_map.apply(uv)
    f = np.concatenate(faces)
    # The floor and the ceiling: one slab each over the drawing's extent (and a margin).
    corners = to_map.apply(np.array([[0, 0], [w, 0], [w, h], [0, h]], dtype=np.float64) + np.asarray(offset))
    lo, hi = corners.min(axis=0) - 5.0, corners.max(axis=0) + 5.0
    slabs = [(z0 - 0.05, z0)] + ([(ceiling, ceiling + 0.05)] if ceiling is not None else [])
    for za, zb in slabs:
        bv, bf = _box_mesh(lo[0], lo[1], za, hi[0], hi[1], zb)
        f = np.concatenate([f, bf + len(v)])
        v = np.concatenate([v, bv])
    return v, f, occ.astype(np.float64), float(cell)


def survey_poses(occ: FloatArray, cell_px: float, to_map: PixelToMap, offset: tuple[int, int], spacing_m: float,
                 clearance_m: float, close_m: float,
                 seeds_m: list[tuple[float, float]] | None = None) -> FloatArray:  # fmt: skip
    """(x, y) of LiDAR poses on a grid in the building's free space, ``clearance_m`` from any wall. With
    ``seeds_m`` (map points), the free space is the parts of the drawing's free space that hold a seed
    (an open plan, or one hall of several); otherwise everything the outside cannot reach."""
    occ8 = (occ > 0).astype(np.uint8)
    cell_m = cell_px * to_map.metres_per_pixel
    dist = cv2.distanceTransform((occ8 == 0).astype(np.uint8), cv2.DIST_L2, 5) * cell_m
    if seeds_m:
        _, labels = cv2.connectedComponents((occ8 == 0).astype(np.uint8), connectivity=4)
        uv = to_map.inverse(np.asarray(seeds_m, dtype=np.float64)) - np.asarray(offset, dtype=np.float64)
        ij = np.floor(uv / cell_px).astype(np.int64)
        ok = (ij[:, 0] >= 0) & (ij[:, 1] >= 0) & (ij[:, 0] < occ8.shape[1]) & (ij[:, 1] < occ8.shape[0])
        if not ok.all():
            bad = np.asarray(seeds_m)[~ok][0]
            raise DrawingError(f"survey seed ({bad[0]:g}, {bad[1]:g}) m lies outside the drawing")
        hit = labels[ij[:, 1], ij[:, 0]]
        if (hit == 0).any() or (occ8[ij[:, 1], ij[:, 0]] > 0).any():
            bad = np.asarray(seeds_m)[(hit == 0) | (occ8[ij[:, 1], ij[:, 0]] > 0)][0]
            raise DrawingError(f"survey seed ({bad[0]:g}, {bad[1]:g}) m lies in a wall")
        inside = np.isin(labels, hit)
    else:
        inside = interior_cells(occ8, max(1, round(close_m / cell_m)))
    free = inside & (dist >= clearance_m)
    step = max(1, round(spacing_m / cell_m))
    rows, cols = np.nonzero(free)
    on_grid = (rows % step == step // 2) & (cols % step == step // 2)
    rows, cols = rows[on_grid], cols[on_grid]
    uv = (np.stack([cols, rows], axis=1) + 0.5) * cell_px + np.asarray(offset, dtype=np.float64)
    return to_map.apply(uv)


def survey_points(
    mask: npt.NDArray[np.uint8], to_map: PixelToMap, offset: tuple[int, int], recipe: Any
) -> tuple[FloatArray, dict[str, Any]]:
    """The survey map's points and what was measured making them."""
    from plan2pcd.ndt import voxel_filter
    from plan2pcd.sim import Raycaster, load_lidar
    from plan2pcd.transforms import matrix_from_xyzrpy, transform_points

    s, e = recipe.sampling, recipe.extrusion
    v, f, occ, cell = wall_model(mask, to_map, offset, e.z_min_m, e.height_m, e.ceiling_m)
    xy = survey_poses(occ, cell, to_map, offset, s.survey_spacing_m, s.survey_clearance_m, s.survey_close_m,
                      s.survey_seeds_m)  # fmt: skip
    if len(xy) == 0:
        raise DrawingError(
            f"no free space {s.survey_clearance_m:g} m from the walls inside the building to survey from "
            "(an open plan? give a point of it with --survey-seed X,Y; or lower the clearance or the spacing)"
        )
    lidar = load_lidar(s.survey_lidar).model_copy(update={"range_noise_m": 0.0})
    rc = Raycaster((v, f), lidar)
    poses = [matrix_from_xyzrpy(x, y, e.z_min_m + s.survey_height_m, 0.0, 0.0, 0.0) for x, y in xy]
    rng = np.random.default_rng(s.seed)
    parts = [
        transform_points(t, pts.astype(np.float64)) for t, (pts, _) in zip(poses, rc.scans(poses, rng), strict=True)
    ]
    pts = np.concatenate(parts)
    keep = pts[:, 2] <= e.height_m + 1e-6  # nothing above the walls (when there is no ceiling: nothing there)
    out = voxel_filter(pts[keep], s.gap_m)
    return out, {"survey_poses": len(poses), "model_triangles": len(f), "rays_hit": int(keep.sum())}
