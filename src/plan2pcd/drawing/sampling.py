"""Sampling wall ink into evenly spaced points: the 2D voxel grid filter and upsampling along walls.

Pixel coordinates: ``u`` to the right, ``v`` down; pixel (col, row) has its centre at (col + 0.5, row + 0.5).
A cell of side ``cell_px`` holds pixel (col, row) when ``floor((col + 0.5) / cell_px)`` and
``floor((row + 0.5) / cell_px)`` are its column and row in the cell grid.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

from plan2pcd.errors import ParameterError

if "NUMBA_THREADING_LAYER" not in os.environ and "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
    # Open3D's wheel brings an older TBB than numba accepts; prefer OpenMP and skip the warning.
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class CellSamples:
    """The result of the 2D voxel grid filter.

    ``centroids_px``: ``(N, 2)`` centroid (u, v) of the ink pixels of each occupied cell, in pixel units;
    ``cells``: ``(N, 2)`` (cell column, cell row) of each; ``counts``: ink pixels per cell;
    ``grid_shape``: (cell rows, cell columns); ``cell_px``: the cell side.
    Cells are ordered row by row, then column by column.
    """

    centroids_px: FloatArray
    cells: IntArray
    counts: IntArray
    grid_shape: tuple[int, int]
    cell_px: float

    def index_grid(self) -> npt.NDArray[np.int64]:
        """``(rows, cols)`` array: the sample index of each cell, -1 where the cell is empty."""
        grid = np.full(self.grid_shape, -1, dtype=np.int64)
        grid[self.cells[:, 1], self.cells[:, 0]] = np.arange(len(self.cells))
        return grid


def _cell_of(n: int, cell_px: float) -> IntArray:
    return np.floor((np.arange(n, dtype=np.float64) + 0.5) / cell_px).astype(np.int64)


@numba.njit(parallel=True, cache=True, nogil=True)
def _accumulate_cells(
    mask: npt.NDArray[np.uint8],
    row_start: IntArray,
    col_cell: IntArray,
    ncols: int,
) -> tuple[IntArray, IntArray, IntArray]:
    # One pass over the image; each cell row is summed by one thread into its own slice, so the result
    # is the same whatever the number of threads. Sums are integers: exact and order-independent.
    nrows = row_start.size - 1
    count = np.zeros((nrows, ncols), dtype=np.int64)
    sum_u = np.zeros((nrows, ncols), dtype=np.int64)
    sum_v = np.zeros((nrows, ncols), dtype=np.int64)
    width = mask.shape[1]
    for cy in numba.prange(nrows):
        for r in range(row_start[cy], row_start[cy + 1]):
            row = mask[r]
            for c in range(width):
                if row[c] != 0:
                    k = col_cell[c]
                    count[cy, k] += 1
                    sum_u[cy, k] += c
                    sum_v[cy, k] += r
    return count, sum_u, sum_v


def voxel_grid_2d(mask: npt.NDArray[np.uint8], cell_px: float) -> CellSamples:
    """One point per occupied cell of side ``cell_px`` pixels, at the centroid of its ink pixels.

    This is PCL's VoxelGrid in two dimensions, applied to the pixels of the drawing (the paper's 2.4.1).
    Written as a numba kernel: it reads the mask once, in place, where a numpy version would first have to
    list every ink pixel (``np.nonzero``), which costs more than the whole filter on an A0 scan.
    """
    if mask.ndim != 2:
        raise ParameterError(f"voxel_grid_2d expects a (H, W) mask, got shape {mask.shape}")
    if not cell_px > 0 or not math.isfinite(cell_px):
        raise ParameterError(f"cell side must be a positive number of pixels, got {cell_px}")
    h, w = mask.shape
    row_cell = _cell_of(h, cell_px)
    col_cell = _cell_of(w, cell_px)
    nrows = int(row_cell[-1]) + 1 if h else 0
    ncols = int(col_cell[-1]) + 1 if w else 0
    row_start = np.searchsorted(row_cell, np.arange(nrows + 1), side="left").astype(np.int64)
    mask_c = np.ascontiguousarray(mask, dtype=np.uint8)
    count, sum_u, sum_v = _accumulate_cells(mask_c, row_start, col_cell, ncols)
    cy, cx = np.nonzero(count)
    n = count[cy, cx]
    centroids = np.empty((cy.size, 2), dtype=np.float64)
    centroids[:, 0] = sum_u[cy, cx] / n + 0.5
    centroids[:, 1] = sum_v[cy, cx] / n + 0.5
    cells = np.stack([cx, cy], axis=1).astype(np.int64)
    return CellSamples(centroids, cells, n.astype(np.int64), (nrows, ncols), float(cell_px))


# Directions of a link from a cell to a later one (row-major order): east, south-west, south, south-east.
_FORWARD = ((1, 0), (-1, 1), (0, 1), (1, 1))


@numba.njit(cache=True, nogil=True)
def _link_flags(
    mask: npt.NDArray[np.uint8],
    row_cell: IntArray,
    col_cell: IntArray,
    first_cols: IntArray,
    first_rows: IntArray,
    flags: npt.NDArray[np.uint8],
) -> None:
    # flags[cy, cx] gets bit k when the cell is joined to its neighbour in direction _FORWARD[k].
    h, w = mask.shape
    for c in first_cols:
        for r in range(h):
            if mask[r, c - 1] == 0:
                continue
            for dr in (-1, 0, 1):
                r2 = r + dr
                if 0 <= r2 < h and mask[r2, c] != 0:
                    _set_link(flags, row_cell[r], col_cell[c - 1], row_cell[r2], col_cell[c])
    for r in first_rows:
        for c in range(w):
            if mask[r - 1, c] == 0:
                continue
            for dc in (-1, 0, 1):
                c2 = c + dc
                if 0 <= c2 < w and mask[r, c2] != 0:
                    _set_link(flags, row_cell[r - 1], col_cell[c], row_cell[r], col_cell[c2])


@numba.njit(cache=True, inline="always")
def _set_link(flags: npt.NDArray[np.uint8], ay: int, ax: int, by: int, bx: int) -> None:
    if by < ay or (by == ay and bx < ax):
        ay, ax, by, bx = by, bx, ay, ax
    dx, dy = bx - ax, by - ay
    if dy == 0:
        bit = 0
    elif dx == -1:
        bit = 1
    elif dx == 0:
        bit = 2
    else:
        bit = 3
    flags[ay, ax] |= np.uint8(1 << bit)


def cell_links(mask: npt.NDArray[np.uint8], samples: CellSamples) -> IntArray:
    """Pairs of samples whose cells are joined by ink: ``(E, 2)`` sample indices, ``i < j``, sorted.

    Two cells are joined when an ink pixel of one is 8-connected to an ink pixel of the other. Only pixel
    pairs that straddle a cell boundary can do that, so a numba kernel reads only the rows and columns on
    either side of the boundaries. Cells that merely lie side by side, as on the two sides of a door opening,
    are not joined.
    """
    h, w = mask.shape
    row_cell = _cell_of(h, samples.cell_px)
    col_cell = _cell_of(w, samples.cell_px)
    first_cols = (np.nonzero(np.diff(col_cell))[0] + 1).astype(np.int64)
    first_rows = (np.nonzero(np.diff(row_cell))[0] + 1).astype(np.int64)
    flags = np.zeros(samples.grid_shape, dtype=np.uint8)
    _link_flags(np.ascontiguousarray(mask, dtype=np.uint8), row_cell, col_cell, first_cols, first_rows, flags)
    grid = samples.index_grid()
    pairs = []
    for bit, (dx, dy) in enumerate(_FORWARD):
        cy, cx = np.nonzero(flags & (1 << bit))
        pairs.append(np.stack([grid[cy, cx], grid[cy + dy, cx + dx]], axis=1))
    links = np.sort(np.concatenate(pairs), axis=1)
    return links[np.lexsort((links[:, 1], links[:, 0]))].astype(np.int64)


def upsample_links(points: FloatArray, links: IntArray, gap: float, tolerance: float = 0.05) -> FloatArray:
    """Points added along links so that neighbours along a wall are at most ``gap * (1 + tolerance)`` apart.

    ``points``: ``(N, 2)`` samples (metres, after scaling); ``links``: ``(E, 2)`` pairs joined by ink (from
    :func:`cell_links`). A link is filled only when it is an edge of the relative neighbourhood graph of the
    linked samples (no third sample linked to both is nearer to both), so the diagonals of a block of full
    cells, inside a filled wall, get no extra points. Returns the ``(M, 2)`` added points only, in a fixed order.
    """
    if gap <= 0:
        raise ParameterError(f"gap must be positive, got {gap}")
    if links.size == 0:
        return np.empty((0, 2), dtype=np.float64)
    n = len(points)
    a, b = links[:, 0], links[:, 1]
    length = np.hypot(*(points[b] - points[a]).T)
    long = length > gap * (1.0 + tolerance)
    if not long.any():
        return np.empty((0, 2), dtype=np.float64)
    # Neighbour table: every sample has at most 8 linked cells around it.
    both = np.concatenate([links, links[:, ::-1]])
    order = np.lexsort((both[:, 1], both[:, 0]))
    both = both[order]
    degree = np.bincount(both[:, 0], minlength=n)
    width = max(int(degree.max()), 1)
    start = np.concatenate([[0], np.cumsum(degree)[:-1]])
    slot = np.arange(len(both)) - start[both[:, 0]]
    neighbours = np.full((n, width), -1, dtype=np.int64)
    neighbours[both[:, 0], slot] = both[:, 1]
    link_keys = np.sort(links[:, 0] * n + links[:, 1])

    la, lb, ll = a[long], b[long], length[long]
    cand = neighbours[la]  # (L, width) samples linked to a
    valid = (cand >= 0) & (cand != lb[:, None])
    cs = np.where(valid, cand, 0)
    lo = np.minimum(cs, lb[:, None])
    hi = np.maximum(cs, lb[:, None])
    key = lo * n + hi
    pos = np.searchsorted(link_keys, key).clip(max=len(link_keys) - 1)
    linked_to_b = link_keys[pos] == key
    d_ac = np.hypot(*(points[cs] - points[la][:, None, :]).transpose(2, 0, 1))
    d_bc = np.hypot(*(points[cs] - points[lb][:, None, :]).transpose(2, 0, 1))
    blocks = valid & linked_to_b & (np.maximum(d_ac, d_bc) < ll[:, None])
    keep = ~blocks.any(axis=1)
    la, lb, ll = la[keep], lb[keep], ll[keep]
    inserts = np.ceil(ll / (gap * (1.0 + tolerance))).astype(np.int64) - 1
    inserts = np.maximum(inserts, 1)
    which = np.repeat(np.arange(len(la)), inserts)
    k = np.arange(len(which)) - np.repeat(np.cumsum(inserts) - inserts, inserts) + 1
    t = (k / (inserts[which] + 1))[:, None]
    return np.asarray(points[la[which]] * (1.0 - t) + points[lb[which]] * t, dtype=np.float64)


def jitter(points: FloatArray, sigma: float, seed: int) -> FloatArray:
    """Points moved by a seeded Gaussian offset of standard deviation ``sigma`` in x and y.

    The paper's random alignment (Fig. 11): walls drawn as straight lines give NDT voxels with zero variance
    across the wall; a small random offset gives them thickness. z is left as it is.
    """
    if sigma < 0:
        raise ParameterError(f"jitter must be >= 0, got {sigma}")
    if sigma == 0:
        return points
    rng = np.random.default_rng(seed)
    out = points.copy()
    out[:, :2] += rng.normal(0.0, sigma, size=(len(points), 2))
    return out
