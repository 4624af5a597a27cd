"""Differences between two maps: the points of each without a counterpart in the other, and where. Pure."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from plan2pcd.errors import InputError, ParameterError

FloatArray = npt.NDArray[np.float64]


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
    if not 0 <= tolerance_m <= 1e3:  # NaN fails this too
        raise ParameterError(f"expected a tolerance of 0 to 1000 m, got {tolerance_m}")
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
