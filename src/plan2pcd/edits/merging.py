"""Merging a placed scan into a map: scan points that duplicate the map's walls (the key frame) are dropped,
the rest is voxel filtered to the map's gap, and map points under the object's footprint can be replaced. Pure.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from plan2pcd.drawing.extrude import interior_cells
from plan2pcd.geometry.extent import check_extent
from plan2pcd.localization.ndt import voxel_filter

FloatArray = npt.NDArray[np.float64]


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
    check_extent(scan_map, "the scan placed in the map")  # a pose far off (given, not refined) is refused here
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
            lo = obj[:, :2].min(axis=0) - gap_m
            ij = np.floor((obj[:, :2] - lo) / gap_m).astype(np.int64)
            shape = ij.max(axis=0) + 3
            occ = np.zeros((shape[1], shape[0]), dtype=np.uint8)
            occ[ij[:, 1] + 1, ij[:, 0] + 1] = 1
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
