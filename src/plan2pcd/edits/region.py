"""Regions of a map: polygons in map metres, the points inside them, and replacing what lies inside one.

``update_points`` changes a map inside a polygon only; points outside it come out bit for bit as they were. Pure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

from plan2pcd.errors import ParameterError
from plan2pcd.localization.ndt import _bounds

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
