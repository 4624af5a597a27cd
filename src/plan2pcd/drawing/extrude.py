"""From 2D wall points to a 3D cloud: points repeated in height, and optional floor points.

Pure functions over numpy arrays.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
import numpy.typing as npt

from plan2pcd.errors import ParameterError

FloatArray = npt.NDArray[np.float64]
_SAME_M = 1e-9  # heights closer than this are one level


def z_levels(z_min: float, z_max: float, z_gap: float) -> FloatArray:
    """Heights from ``z_min`` to ``z_max`` (both included when ``z_max - z_min`` is a multiple of ``z_gap``)."""
    if not z_gap > 0:
        raise ParameterError(f"z gap must be positive, got {z_gap}")
    if not z_max > z_min:
        raise ParameterError(f"wall height must be above z-min ({z_min:g} m), got {z_max:g} m")
    n = int(np.floor((z_max - z_min) / z_gap + 1e-9)) + 1
    return z_min + z_gap * np.arange(n, dtype=np.float64)


def levels_in(levels: FloatArray, spans: Sequence[tuple[float, float]]) -> FloatArray:
    """The heights of a class that fills ``spans`` (z ranges, metres): both ends of each span and the ``levels``
    between them, ascending, each once. Spans whose ends are levels (as z-min to the top wall level) give those
    levels exactly; a span of one height gives that height."""
    out: list[float] = []
    for lo, hi in spans:
        if hi < lo:
            raise ParameterError(f"a height range must run upwards, got {lo:g} to {hi:g} m")
        inner = levels[(levels > lo + _SAME_M) & (levels < hi - _SAME_M)]
        out += [lo, *inner.tolist()] + ([hi] if hi - lo > _SAME_M else [])
    return np.unique(np.asarray(out, dtype=np.float64))


def extrude(points_xy: FloatArray, levels: FloatArray) -> FloatArray:
    """Every 2D point repeated at every height: ``(N * len(levels), 3)``, level by level."""
    n = len(points_xy)
    out = np.empty((n * len(levels), 3), dtype=np.float64)
    for i, z in enumerate(levels):
        out[i * n : (i + 1) * n, :2] = points_xy
        out[i * n : (i + 1) * n, 2] = z
    return out


def outside_cells(occupied: npt.NDArray[np.uint8], close_cells: int) -> npt.NDArray[np.bool_]:
    """The cells outside the building on a grid of cells (1 = wall in ``occupied``): those the grid's edge
    reaches once openings in the outer walls narrower than ``close_cells`` (doors, gates) are closed."""
    occ = (occupied > 0).astype(np.uint8)
    if close_cells > 1:
        k = close_cells | 1  # odd, so the closing has a centre and does not shift the walls
        kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
        # Free space around the grid, so that walls near its edge are not closed against the edge.
        wide = cv2.copyMakeBorder(occ, k, k, k, k, cv2.BORDER_CONSTANT, value=0)
        closed = cv2.morphologyEx(wide, cv2.MORPH_CLOSE, kernel)[k:-k, k:-k]
    else:
        closed = occ
    padded = cv2.copyMakeBorder(closed, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
    flood = padded.copy()
    ff_mask = np.zeros((padded.shape[0] + 2, padded.shape[1] + 2), dtype=np.uint8)
    cv2.floodFill(flood, ff_mask, (0, 0), 2)
    return np.asarray(flood[1:-1, 1:-1] == 2, dtype=np.bool_)


def interior_cells(occupied: npt.NDArray[np.uint8], close_cells: int) -> npt.NDArray[np.bool_]:
    """Free cells inside the building on a grid of cells (1 = wall in ``occupied``).

    Openings in the outer walls narrower than ``close_cells`` (doors, gates) are closed first; then every free
    cell that the outside cannot reach is inside.
    """
    return np.asarray(~outside_cells(occupied, close_cells) & (occupied == 0), dtype=np.bool_)


def outer_walls(occupied: npt.NDArray[np.uint8], close_cells: int, depth_cells: float) -> npt.NDArray[np.uint8]:
    """The occupied cells of the building's outer walls (1 = occupied in ``occupied``): those within
    ``depth_cells`` of the outside (:func:`outside_cells`, openings up to ``close_cells`` closed), a cell beside
    it at 1. The other occupied cells stand inside the building: racks, machines, stacks, inner walls. Where
    the occupied cells enclose nothing, every one is an outer wall."""
    occ = (occupied > 0).astype(np.uint8)
    outside = outside_cells(occ, close_cells)
    if not np.any(~outside & (occ == 0)):  # nothing enclosed: no inside to stand in
        return occ
    # beyond the grid's edge is outside too: a wall along the edge is an outer wall
    within = cv2.copyMakeBorder((~outside).astype(np.uint8), 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
    depth = cv2.distanceTransform(within, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    return np.asarray(occ & (depth <= depth_cells), dtype=np.uint8)


def without_pockets(free: npt.NDArray[np.bool_], min_cells: float,
                    min_width_cells: float = 0.0) -> npt.NDArray[np.bool_]:  # fmt: skip
    """``free`` without its 4-connected parts of fewer than ``min_cells`` cells, or (with ``min_width_cells``)
    nowhere wider than that: twice the distance from the part's deepest cell to the nearest cell not in it."""
    count, labels, stats, _ = cv2.connectedComponentsWithStats(free.astype(np.uint8), connectivity=4)
    keep = stats[:, cv2.CC_STAT_AREA] >= min_cells
    if min_width_cells > 0 and count > 1:
        width = 2.0 * cv2.distanceTransform(free.astype(np.uint8), cv2.DIST_L2, 5)
        widest = np.zeros(count, dtype=np.float64)
        np.maximum.at(widest, labels.ravel(), width.ravel())
        keep &= widest > min_width_cells
    keep[0] = False
    return np.asarray(keep[labels], dtype=np.bool_)


def building_inside(occupied: npt.NDArray[np.uint8], close_cells: int, min_cells: float,
                    min_width_cells: float) -> npt.NDArray[np.bool_]:  # fmt: skip
    """The free space a robot inside the building moves in (cells, 1 = wall in ``occupied``): the interior of
    :func:`interior_cells`, without its parts smaller than ``min_cells`` or nowhere wider than
    ``min_width_cells`` (the gap between a wall's two lines, the inside of a symbol or a letter)."""
    return without_pockets(interior_cells(occupied, close_cells), min_cells, min_width_cells)


def facing_inside(cells: npt.NDArray[np.int64], inside: npt.NDArray[np.bool_],
                  back_cells: float) -> npt.NDArray[np.bool_]:  # fmt: skip
    """Which wall points a robot inside can see, by their cells ((N, 2): column, row on the grid of
    ``inside``): those in a cell beside one of the inside (8 neighbours), and those with no cell of the inside
    within ``back_cells`` (ink the building's inside tells nothing about: kept). The others are the back faces
    of walls whose front faces the inside: the outer face of an outer wall, the far line of a double line."""
    h, w = inside.shape
    grid = inside.astype(np.uint8)
    near = cv2.dilate(grid, np.ones((3, 3), np.uint8)) > 0
    dist = cv2.distanceTransform((grid == 0).astype(np.uint8), cv2.DIST_L2, 5)
    col, row = cells[:, 0], cells[:, 1]
    on = (col >= 0) & (row >= 0) & (col < w) & (row < h)
    c, r = np.clip(col, 0, w - 1), np.clip(row, 0, h - 1)
    seen = near[r, c] | (dist[r, c] > back_cells)
    return np.asarray(~on | seen, dtype=np.bool_)
