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


def _orient(a: FloatArray, b: FloatArray, c: FloatArray) -> float:
    """Twice the signed area of the triangle a, b, c (positive when anticlockwise)."""
    return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


def _on_segment(a: FloatArray, b: FloatArray, p: FloatArray, eps: float) -> bool:
    """Whether ``p`` lies on the segment a-b (within ``eps``, an area-like tolerance)."""
    if abs(_orient(a, b, p)) > eps:
        return False
    length = float(np.hypot(*(b - a)))
    slack = eps / length if length > 0 else 0.0
    return bool(np.all(p >= np.minimum(a, b) - slack) and np.all(p <= np.maximum(a, b) + slack))


def _edges_meet(p1: FloatArray, p2: FloatArray, q1: FloatArray, q2: FloatArray, eps: float) -> str | None:
    """``"cross"`` when the segments cross, ``"touch"`` when one ends on the other or they run along each
    other, ``None`` when they have no point in common."""
    d1, d2 = _orient(q1, q2, p1), _orient(q1, q2, p2)
    d3, d4 = _orient(p1, p2, q1), _orient(p1, p2, q2)
    if (d1 > eps > -eps > d2 or d2 > eps > -eps > d1) and (d3 > eps > -eps > d4 or d4 > eps > -eps > d3):
        return "cross"  # each segment's ends lie strictly on either side of the other's line
    if (_on_segment(q1, q2, p1, eps) or _on_segment(q1, q2, p2, eps) or _on_segment(p1, p2, q1, eps)
            or _on_segment(p1, p2, q2, eps)):  # fmt: skip
        return "touch"
    return None


def check_polygon(polygon: npt.ArrayLike) -> FloatArray:
    """A simple polygon with a non-zero area, or a :class:`ParameterError` naming what is wrong: corners that
    repeat, no area, edges that cross, or an edge that touches or runs back along another (a polygon that
    retraces its own edge). Neighbouring edges may only share their common corner. A last corner that repeats the
    first (a closed ring) is dropped."""
    poly = np.asarray(polygon, dtype=np.float64).reshape(-1, 2)
    if len(poly) < 3:
        raise ParameterError(f"a region needs three or more corners, got {len(poly)}")
    if not np.isfinite(poly).all():
        k = int(np.argmax(~np.isfinite(poly).all(axis=1)))
        raise ParameterError(f"expected finite corners of the region, got corner {k + 1} at {poly[k].tolist()}")
    if len(poly) > 3 and np.array_equal(poly[0], poly[-1]):
        poly = poly[:-1]  # a closed ring: its last corner repeats the first
    n = len(poly)
    scale = float(np.ptp(poly, axis=0).max())
    eps = 1e-9 * scale * scale  # orientations are areas: the tolerance scales with the polygon's size squared
    for i in range(n):
        if np.array_equal(poly[i], poly[(i + 1) % n]):
            x, y = poly[i]
            raise ParameterError(f"the region's corners {i + 1} and {(i + 1) % n + 1} are the same point "
                                 f"({x:g}, {y:g}): expected distinct neighbouring corners")  # fmt: skip
    edges = [(poly[i], poly[(i + 1) % n]) for i in range(n)]
    others = [(i, j) for i in range(n) for j in range(i + 2, n) if not (i == 0 and j == n - 1)]  # not neighbours
    meet = {(i, j): _edges_meet(*edges[i], *edges[j], eps) for i, j in others}
    for (i, j), how in meet.items():
        if how == "cross":
            raise ParameterError(f"the region's edges {i + 1} and {j + 1} cross: expected a simple polygon")
    x, y = poly[:, 0], poly[:, 1]
    if abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))) <= eps:
        raise ParameterError("the region has no area (its corners lie on one line, or its edges retrace each other)")
    for i in range(n):
        # Neighbours share a corner; they are wrong only when one turns back along the other.
        a, b = edges[i]
        c = edges[(i + 1) % n][1]
        if _on_segment(b, c, a, eps) or _on_segment(a, b, c, eps):
            j = (i + 1) % n
            raise ParameterError(f"the region's edges {min(i, j) + 1} and {max(i, j) + 1} run back along each "
                                 "other: expected a simple polygon")  # fmt: skip
    for (i, j), how in meet.items():
        if how == "touch":
            raise ParameterError(f"the region's edges {i + 1} and {j + 1} touch or overlap (the outline meets "
                                 "itself): expected a simple polygon")  # fmt: skip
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
