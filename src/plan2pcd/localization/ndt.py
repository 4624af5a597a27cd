"""NDT scan matching, as PCL's ``NormalDistributionsTransform`` computes it (Magnusson 2009).

Pure numpy/numba core: voxel Gaussians of a map (PCL's ``VoxelGridCovariance``), the scan's voxel grid filter
(PCL's ``VoxelGrid``), the score with its gradient and Hessian, Newton steps with the More-Thuente line search,
and the two figures Autoware reads: the transformation probability (PCL) and the nearest voxel transformation
likelihood (Autoware Universe).

Written here rather than taken from a library because no Python package computes PCL's NDT: Open3D and the
others offer Gauss-Newton variants without PCL's score, line search, TP or NVTL. The formulas, constants and
control flow follow PCL's ``ndt.hpp`` and ``voxel_grid_covariance.hpp``; the stopping rule follows ndt_omp and
Autoware (the parameter step shorter than ``trans_epsilon``); the direct neighbour searches follow ndt_omp.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

from plan2pcd.errors import InputError, ParameterError
from plan2pcd.geometry.extent import check_extent
from plan2pcd.modes import NeighborSearch

if "NUMBA_THREADING_LAYER" not in os.environ and "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]

FloatArray = npt.NDArray[np.float64]
DENSE_LIMIT = 1 << 24  # grid cells for which a dense lookup table (4 bytes a cell) replaces binary search
CHUNK = 128  # points per work item: fixed, so sums do not depend on the number of threads
# Scan points per thread of the automatic thread count (two chunks each). On an idle 2-core machine two
# threads shortened an evaluation of the score from 256 points on (1.2 times as fast at 256 and 384, 1.5 to
# 1.8 from 512) and a whole alignment from about 400 (1.05 at 409, 1.1 at 617, 1.25 at 1,081, 1.5 at 2,654).
PARALLEL_POINTS_PER_THREAD = 256


_SEARCH_CODE = {NeighborSearch.KDTREE: 0, NeighborSearch.DIRECT7: 1, NeighborSearch.DIRECT1: 2}


@dataclass(frozen=True)
class VoxelGaussians:
    """The map's normal distributions: one per voxel of side ``resolution`` with at least ``min_points``.

    Voxels are sorted by ``keys``, the voxel index ``(ix - x0) + (iy - y0) * nx + (iz - z0) * nx * ny`` over
    the grid ``origin`` (x0, y0, z0) and ``dims`` (nx, ny, nz), as PCL numbers its leaves.
    """

    resolution: float
    means: FloatArray  # (V, 3)
    inv_covs: FloatArray  # (V, 3, 3)
    covs: FloatArray  # (V, 3, 3), after the small eigenvalues were raised
    centroids: FloatArray  # (V, 3) float32 centroids, as PCL's radius search sees them
    counts: npt.NDArray[np.int64]
    keys: npt.NDArray[np.int64]
    table: npt.NDArray[np.int32]  # dense voxel lookup by key (-1: none) for grids up to DENSE_LIMIT; else empty
    origin: npt.NDArray[np.int64]
    dims: npt.NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.keys)

    def grid(self) -> tuple:  # type: ignore[type-arg]
        """The arrays the kernels read, in their order."""
        return (self.resolution, self.keys, self.table, self.origin, self.dims, self.centroids, self.means,
                self.inv_covs)  # fmt: skip


def check_points(points: npt.ArrayLike, what: str) -> FloatArray:
    """``(N, 3)`` finite float64 points, or an error naming ``what`` and the problem."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] < 3:
        raise InputError(f"{what} must be (N, 3) points, got shape {p.shape}")
    p = np.ascontiguousarray(p[:, :3])
    if len(p) == 0:
        raise InputError(f"{what} is empty: no points")
    if not np.isfinite(p).all():
        bad = ~np.isfinite(p).all(axis=1)
        raise InputError(f"{what} has {int(bad.sum())} points with NaN or infinite coordinates")
    check_extent(p, what)  # before any kernel: voxel indices of far points overflow (a crash, not an error)
    return p


def _voxel_index(
    points: FloatArray, size: float
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    # PCL: ijk = floor(p * (1 / leaf)) in float; min_b from the minimum point; idx = ijk - min_b dotted with
    # (1, nx, nx * ny).
    inv = np.float32(1.0 / size)
    if not np.isfinite(inv):
        raise ParameterError(f"a voxel size of {size:g} m is too small: expected at least 1e-30 m")
    ijk = np.floor(points.astype(np.float32) * inv).astype(np.int64)
    lo = ijk.min(axis=0)
    dims = ijk.max(axis=0) - lo + 1
    if float(dims[0]) * float(dims[1]) * float(dims[2]) > 2**62:
        raise ParameterError(f"a voxel size of {size:g} m is too small for points spanning {dims} voxels")
    rel = ijk - lo
    key = rel[:, 0] + rel[:, 1] * dims[0] + rel[:, 2] * dims[0] * dims[1]
    return key, lo, dims


def voxel_filter(points: FloatArray, leaf: float) -> FloatArray:
    """PCL's ``VoxelGrid``: the centroid of the points of each voxel of side ``leaf``, in voxel order."""
    if not leaf > 0:
        raise ParameterError(f"leaf size must be positive, got {leaf}")
    key, _, _ = _voxel_index(points, leaf)
    uniq, inverse = np.unique(key, return_inverse=True)
    n = np.bincount(inverse, minlength=len(uniq)).astype(np.float64)
    out = np.empty((len(uniq), 3))
    for k in range(3):
        out[:, k] = np.bincount(inverse, weights=points[:, k].astype(np.float32), minlength=len(uniq)) / n
    return out


class VoxelCentroids:
    """:func:`voxel_filter` of a cloud that arrives in parts (the scans of a drive): the same voxels, in the
    same order, with centroids equal to within float rounding. It holds one sum per occupied voxel, not the
    points, so its memory grows with the area covered, not with the number of points added."""

    _BITS = 21  # bits of each packed voxel index: +-2^20 voxels an axis (210 km at 0.2 m)

    def __init__(self, leaf: float) -> None:
        if not leaf > 0:
            raise ParameterError(f"leaf size must be positive, got {leaf}")
        self.leaf = leaf
        self._inv = np.float32(1.0 / leaf)
        if not np.isfinite(self._inv):
            raise ParameterError(f"a voxel size of {leaf:g} m is too small: expected at least 1e-30 m")
        self._keys = np.empty(0, dtype=np.int64)
        self._sums = np.empty((0, 3))
        self._counts = np.empty(0, dtype=np.int64)
        self._pending: list[FloatArray] = []
        self._pending_points = 0

    FOLD_POINTS = 1 << 18  # points held before they are folded into the sums (a fold needs ~120 bytes a point)

    def add(self, points: FloatArray) -> None:
        """Add points (``(N, 3)``). They are folded into the sums once more are held than ``FOLD_POINTS`` or
        the voxels so far, whichever is more: the work stays proportional to the points added, and the memory
        to the voxels."""
        if len(points):
            self._pending.append(np.asarray(points[:, :3], dtype=np.float32))
            self._pending_points += len(points)
        if self._pending_points >= max(self.FOLD_POINTS, len(self._keys)):
            self._fold()

    def _fold(self) -> None:
        if not self._pending:
            return
        pts = np.concatenate(self._pending)
        self._pending, self._pending_points = [], 0
        ijk = np.floor(pts * self._inv).astype(np.int64)  # PCL's index: floor(p * (1 / leaf)) in float
        half = 1 << (self._BITS - 1)
        if ijk.size and (ijk.min() < -half or ijk.max() >= half):
            raise ParameterError(f"points span more than {2 * half:,} voxels of {self.leaf:g} m an axis")
        b = ijk + half
        # z in the high bits, then y, then x: the packed order is PCL's voxel order (x fastest).
        key = b[:, 0] | (b[:, 1] << self._BITS) | (b[:, 2] << (2 * self._BITS))
        keys = np.concatenate([self._keys, key])
        uniq, inverse = np.unique(keys, return_inverse=True)
        old = len(self._keys)
        sums = np.zeros((len(uniq), 3))
        sums[inverse[:old]] = self._sums  # the voxels held so far: one key each, so no index repeats
        for k in range(3):
            sums[:, k] += np.bincount(inverse[old:], weights=pts[:, k], minlength=len(uniq))
        counts = np.bincount(inverse[old:], minlength=len(uniq))
        counts[inverse[:old]] += self._counts
        self._keys, self._sums, self._counts = uniq, sums, counts

    def centroids(self) -> FloatArray:
        """The centroid of each occupied voxel, in voxel order."""
        self._fold()
        return self._sums / self._counts[:, None]

    def __len__(self) -> int:
        self._fold()
        return len(self._keys)


@numba.njit(cache=True, inline="always")
def _cell(x: float, inv: np.float32) -> int:
    # PCL's voxel index of a coordinate: floor(x * (1 / leaf)) in float. (np.floor: numba's math.floor took
    # four times as long.)
    return int(np.floor(np.float32(x) * inv))


@numba.njit(cache=True)
def _bounds(pts: FloatArray) -> tuple[FloatArray, FloatArray]:
    # numpy's min and max over axis 0 of an (N, 3) array take ten times as long.
    lo = pts[0].copy()
    hi = pts[0].copy()
    for i in range(1, pts.shape[0]):
        for k in range(3):
            v = pts[i, k]
            if v < lo[k]:
                lo[k] = v
            elif v > hi[k]:
                hi[k] = v
    return lo, hi


@numba.njit(cache=True)
def _voxel_sums(
    pts: FloatArray,
    inv: np.float32,
    lo: npt.NDArray[np.int64],
    dims: npt.NDArray[np.int64],
    slot: npt.NDArray[np.int32],
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], FloatArray, FloatArray, npt.NDArray[np.float32]]:
    # Per voxel, in point order as PCL's applyFilter: the count, the sum and the sum of outer products in
    # double, and the float centroid sum. `slot` is a dense table over the grid, -1 where there is no voxel yet.
    n = pts.shape[0]
    which = np.empty(n, dtype=np.int32)
    keys = np.empty(n, dtype=np.int64)
    used = 0
    nx, nxy = dims[0], dims[0] * dims[1]
    for i in range(n):
        rx = _cell(pts[i, 0], inv) - lo[0]
        ry = _cell(pts[i, 1], inv) - lo[1]
        rz = _cell(pts[i, 2], inv) - lo[2]
        key = rx + ry * nx + rz * nxy
        k = slot[key]
        if k < 0:
            k = used
            slot[key] = used
            keys[used] = key
            used += 1
        which[i] = k
    count = np.zeros(used, dtype=np.int64)
    sums = np.zeros((used, 3))
    outer = np.zeros((used, 6))
    c32 = np.zeros((used, 3), dtype=np.float32)
    for i in range(n):
        k = which[i]
        x32, y32, z32 = np.float32(pts[i, 0]), np.float32(pts[i, 1]), np.float32(pts[i, 2])
        x, y, z = np.float64(x32), np.float64(y32), np.float64(z32)
        count[k] += 1
        sums[k, 0] += x
        sums[k, 1] += y
        sums[k, 2] += z
        outer[k, 0] += x * x
        outer[k, 1] += x * y
        outer[k, 2] += x * z
        outer[k, 3] += y * y
        outer[k, 4] += y * z
        outer[k, 5] += z * z
        c32[k, 0] += x32
        c32[k, 1] += y32
        c32[k, 2] += z32
    return keys[:used].copy(), count, sums, outer, c32


VOXEL_STYLES = ("pcl", "ndt_omp")


def voxel_gaussians(
    points: npt.ArrayLike,
    resolution: float,
    min_points: int = 6,
    min_eigen_ratio: float = 0.01,
    style: str = "pcl",
) -> VoxelGaussians:
    """The map's voxel Gaussians: mean and covariance of each voxel with at least ``min_points`` points;
    eigenvalues below ``min_eigen_ratio`` times the largest are raised to it.

    ``style`` ``"pcl"``: PCL 1.13's ``VoxelGridCovariance``, the sample covariance ``(sum x x^T - sum x
    mean^T) / (n - 1)``. ``"ndt_omp"``: tier4 ndt_omp's ``MultiVoxelGridCovariance`` (Autoware Universe),
    whose sum of outer products starts from the identity instead of zero (its ``Leaf`` is built so), giving
    ``((I + sum x x^T - 2 sum x mean^T) / n + mean mean^T) (n - 1) / n``: wider Gaussians than PCL's, the
    more so the fewer the points. Either way a voxel whose covariance is invalid (PCL: an eigenvalue below
    -1e-12, or the largest not positive; ndt_omp: below 0) stays searchable with a zero inverse covariance,
    as both keep it: a point near it scores ``-d1`` there, with no gradient."""
    if style not in VOXEL_STYLES:
        raise ParameterError(f"voxel style must be one of {', '.join(VOXEL_STYLES)}, got {style!r}")
    if not resolution > 0 or not math.isfinite(resolution):
        raise ParameterError(f"NDT resolution must be a positive number of metres, got {resolution}")
    pts = check_points(points, "the map")
    inv = np.float32(1.0 / np.float32(resolution))
    lo, hi = _bounds(pts)
    ijk_lo = np.floor(lo.astype(np.float32) * inv).astype(np.int64)
    ijk_hi = np.floor(hi.astype(np.float32) * inv).astype(np.int64)
    dims = ijk_hi - ijk_lo + 1
    cells = float(dims[0]) * float(dims[1]) * float(dims[2])
    if cells <= DENSE_LIMIT:
        slot = np.full(int(cells), -1, dtype=np.int32)
        keys, count, sums, outer6, c32 = _voxel_sums(pts, inv, ijk_lo, dims, slot)
        order = np.argsort(keys)
    else:  # a sparse map over a large extent: sort the points by voxel instead of a dense table
        slot = np.empty(0, dtype=np.int32)
        keys, count, sums, outer6, c32 = _sorted_sums(pts, inv, ijk_lo, dims)
        order = np.arange(len(keys))
    if not int(count.max()) >= min_points:
        raise InputError(
            f"no voxel of the map holds {min_points} points at resolution {resolution:g} m "
            f"(the map has {len(pts)} points): use a coarser resolution or a denser map"
        )
    which, means, covs, icovs, centroids = _finalize_voxels(
        order, count, sums, outer6, c32, min_points, float(min_eigen_ratio), VOXEL_STYLES.index(style)
    )
    if len(which) == 0 or not np.any(icovs.reshape(len(icovs), -1).any(axis=1)):
        raise InputError(f"every voxel of the map is degenerate at resolution {resolution:g} m (all points equal)")
    keys = keys[which]
    if slot.size:  # the table of the grid again, now to the voxels kept
        slot.fill(-1)
        slot[keys] = np.arange(len(keys), dtype=np.int32)
    return VoxelGaussians(
        float(resolution), means, icovs, covs, centroids, count[which], keys, slot, ijk_lo, dims
    )  # fmt: skip


@numba.njit(cache=True, inline="always")
def _eigh3(c: FloatArray, evals: FloatArray, evecs: FloatArray) -> None:
    # Eigen decomposition of a symmetric 3 x 3 matrix by cyclic Jacobi rotations, eigenvalues ascending,
    # eigenvectors in the columns. Written here because numpy's eigh is one LAPACK call per voxel (its
    # overhead was most of the voxel build); Jacobi is accurate to machine precision for 3 x 3 matrices.
    a00, a01, a02, a11, a12, a22 = c[0, 0], c[0, 1], c[0, 2], c[1, 1], c[1, 2], c[2, 2]
    v = evecs
    for r in range(3):
        for k in range(3):
            v[r, k] = 1.0 if r == k else 0.0
    scale = abs(a00) + abs(a11) + abs(a22)
    for _ in range(32):
        off = abs(a01) + abs(a02) + abs(a12)
        if off <= 1e-30 * scale or off == 0.0:
            break
        for pq in range(3):  # rotations in the planes (0, 1), (0, 2), (1, 2)
            if pq == 0:
                app, aqq, apq = a00, a11, a01
            elif pq == 1:
                app, aqq, apq = a00, a22, a02
            else:
                app, aqq, apq = a11, a22, a12
            if apq == 0.0:
                continue
            theta = (aqq - app) / (2.0 * apq)
            t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
            if theta < 0:
                t = -t
            cs = 1.0 / math.sqrt(t * t + 1.0)
            sn = t * cs
            p_, q_ = (0, 1) if pq == 0 else ((0, 2) if pq == 1 else (1, 2))
            # a_pq becomes zero, a_pp and a_qq move by t * a_pq, the entries a_pr and a_qr of the third index
            # r rotate.
            if pq == 0:
                apr, aqr = a02, a12
            elif pq == 1:
                apr, aqr = a01, a12
            else:
                apr, aqr = a01, a02
            npr = cs * apr - sn * aqr
            nqr = sn * apr + cs * aqr
            app -= t * apq
            aqq += t * apq
            if pq == 0:
                a00, a11, a01, a02, a12 = app, aqq, 0.0, npr, nqr
            elif pq == 1:
                a00, a22, a02, a01, a12 = app, aqq, 0.0, npr, nqr
            else:
                a11, a22, a12, a01, a02 = app, aqq, 0.0, npr, nqr
            for k in range(3):
                vp, vq = v[k, p_], v[k, q_]
                v[k, p_] = cs * vp - sn * vq
                v[k, q_] = sn * vp + cs * vq
    d = (a00, a11, a22)
    o0, o1, o2 = 0, 1, 2  # sort ascending
    if d[o0] > d[o1]:
        o0, o1 = o1, o0
    if d[o1] > d[o2]:
        o1, o2 = o2, o1
    if d[o0] > d[o1]:
        o0, o1 = o1, o0
    evals[0], evals[1], evals[2] = d[o0], d[o1], d[o2]
    for k in range(3):
        v0, v1, v2 = v[k, o0], v[k, o1], v[k, o2]
        evecs[k, 0], evecs[k, 1], evecs[k, 2] = v0, v1, v2


@numba.njit(cache=True)
def _finalize_voxels(
    order: npt.NDArray[np.int64],
    count: npt.NDArray[np.int64],
    sums: FloatArray,
    outer6: FloatArray,
    c32: npt.NDArray[np.float32],
    min_points: int,
    min_ratio: float,
    style: int,
) -> tuple[npt.NDArray[np.int64], FloatArray, FloatArray, FloatArray, FloatArray]:
    # Per voxel of at least min_points points, visited in `order`: the mean, the covariance (style 0: PCL's
    # sample covariance; 1: ndt_omp's, from sums that start at the identity), its eigen decomposition, the two
    # smaller eigenvalues raised to min_ratio times the largest (the middle one only if the smallest was), the
    # inverse, and the float centroid. A voxel with an invalid eigenvalue (style 0: below Eigen's -1e-12 dummy
    # precision, style 1: below 0; or the largest not positive) keeps a zero inverse, as PCL and ndt_omp leave
    # it; one whose inverse is not finite gets NaN (the kernels count it as found and score nothing there).
    # Returns the voxels kept: their indices into the inputs, means, covariances, inverses and centroids.
    v = order.shape[0]
    which = np.empty(v, dtype=np.int64)
    means = np.empty((v, 3))
    covs = np.empty((v, 3, 3))
    icovs = np.empty((v, 3, 3))
    centroids = np.empty((v, 3))
    mean = np.empty(3)
    c = np.empty((3, 3))
    evals = np.empty(3)
    evecs = np.empty((3, 3))
    idx = ((0, 1, 2), (1, 3, 4), (2, 4, 5))
    bound = -1e-12 if style == 0 else 0.0
    out = 0
    for j in range(v):
        k = order[j]
        if count[k] < min_points:
            continue
        n = np.float64(count[k])
        for a in range(3):
            mean[a] = sums[k, a] / n
        for a in range(3):
            for b in range(3):
                if style == 0:
                    c[a, b] = (outer6[k, idx[a][b]] - sums[k, a] * mean[b]) / (n - 1.0)
                else:
                    o = outer6[k, idx[a][b]] + (1.0 if a == b else 0.0)
                    c[a, b] = ((o - 2.0 * sums[k, a] * mean[b]) / n + mean[a] * mean[b]) * ((n - 1.0) / n)
        n32 = np.float32(count[k])
        for a in range(3):
            means[out, a] = mean[a]
            centroids[out, a] = np.float64(c32[k, a] / n32)  # the float centroid, summed and divided in float
        which[out] = k
        _eigh3(c, evals, evecs)
        if evals[0] < bound or evals[1] < bound or evals[2] <= 0:
            covs[out] = c
            icovs[out] = 0.0
            out += 1
            continue
        floor = min_ratio * evals[2]
        if evals[0] < floor:
            evals[0] = floor
            if evals[1] < floor:
                evals[1] = floor
            for a in range(3):
                for b in range(3):
                    c[a, b] = (
                        evecs[a, 0] * evals[0] * evecs[b, 0]
                        + evecs[a, 1] * evals[1] * evecs[b, 1]
                        + evecs[a, 2] * evals[2] * evecs[b, 2]
                    )
        # The inverse by cofactors (c is symmetric).
        i00 = c[1, 1] * c[2, 2] - c[1, 2] * c[2, 1]
        i01 = c[0, 2] * c[2, 1] - c[0, 1] * c[2, 2]
        i02 = c[0, 1] * c[1, 2] - c[0, 2] * c[1, 1]
        i11 = c[0, 0] * c[2, 2] - c[0, 2] * c[2, 0]
        i12 = c[0, 2] * c[1, 0] - c[0, 0] * c[1, 2]
        i22 = c[0, 0] * c[1, 1] - c[0, 1] * c[1, 0]
        det = (
            c[0, 0] * i00
            + c[0, 1] * (c[1, 2] * c[2, 0] - c[1, 0] * c[2, 2])
            + c[0, 2] * (c[1, 0] * c[2, 1] - c[1, 1] * c[2, 0])
        )
        inv = (i00 / det, i01 / det, i02 / det, i11 / det, i12 / det, i22 / det)
        finite = det > 0
        for x in inv:
            finite &= math.isfinite(x)
        covs[out] = c
        if not finite:
            icovs[out] = np.nan
            out += 1
            continue
        icovs[out, 0, 0], icovs[out, 0, 1], icovs[out, 0, 2] = inv[0], inv[1], inv[2]
        icovs[out, 1, 0], icovs[out, 1, 1], icovs[out, 1, 2] = inv[1], inv[3], inv[4]
        icovs[out, 2, 0], icovs[out, 2, 1], icovs[out, 2, 2] = inv[2], inv[4], inv[5]
        out += 1
    return which[:out].copy(), means[:out].copy(), covs[:out].copy(), icovs[:out].copy(), centroids[:out].copy()


def _sorted_sums(
    pts: FloatArray, inv: np.float32, lo: npt.NDArray[np.int64], dims: npt.NDArray[np.int64]
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], FloatArray, FloatArray, npt.NDArray[np.float32]]:
    p32 = pts.astype(np.float32)
    rel = np.floor(p32 * inv).astype(np.int64) - lo
    key = rel[:, 0] + rel[:, 1] * dims[0] + rel[:, 2] * dims[0] * dims[1]
    uniq, inverse, count = np.unique(key, return_inverse=True, return_counts=True)
    p = p32.astype(np.float64)
    sums = np.stack([np.bincount(inverse, weights=p[:, k], minlength=len(uniq)) for k in range(3)], axis=1)
    pairs = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
    outer = np.stack([np.bincount(inverse, weights=p[:, a] * p[:, b], minlength=len(uniq)) for a, b in pairs], axis=1)
    c32 = np.zeros((len(uniq), 3), dtype=np.float32)
    np.add.at(c32, inverse, p32)  # float sums in point order, as PCL's
    return uniq.astype(np.int64), count.astype(np.int64), sums.astype(np.float64), outer.astype(np.float64), c32


def gauss_constants(resolution: float, outlier_ratio: float) -> tuple[float, float]:
    """PCL's d1 and d2 (Magnusson 2009, eq. 6.8) for a voxel side and the outlier ratio."""
    if not 0 < outlier_ratio < 1:
        raise ParameterError(f"outlier ratio must be between 0 and 1, got {outlier_ratio}")
    res = float(np.float32(resolution))
    c1 = 10.0 * (1.0 - outlier_ratio)
    c2 = outlier_ratio / res**3
    d3 = -math.log(c2)
    d1 = -math.log(c1 + c2) - d3
    d2 = -2.0 * math.log((-math.log(c1 * math.exp(-0.5) + c2) - d3) / d1)
    return d1, d2


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity), at most numba's thread pool size (which cannot
    grow after numba started)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # no affinity outside Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, int(numba.config.NUMBA_NUM_THREADS)))


def busy_cores() -> int:
    """Threads of other processes running or waiting for a core at this moment: Linux's count of runnable
    threads (``/proc/loadavg``) less this process's own; 0 where ``/proc`` cannot tell."""
    try:
        own = 0  # counted first: a thread of this process that stops meanwhile is then not taken for another's
        for tid in os.listdir("/proc/self/task"):
            try:
                with open(f"/proc/self/task/{tid}/stat", "rb") as f:
                    stat = f.read()
            except OSError:  # the thread ended
                continue
            state = stat.rindex(b")") + 2  # the state follows the name, which may hold anything
            own += stat[state : state + 1] == b"R"
        with open("/proc/loadavg", "rb") as f:
            running = int(f.read().split()[3].split(b"/")[0])
    except (OSError, ValueError, IndexError):
        return 0
    return max(0, running - own)


def kernel_threads(points: int, requested: int, cores: int, busy: int = 0) -> int:
    """Threads for evaluating the score of a scan of ``points`` points on ``cores`` cores: ``requested``
    threads (at most ``cores``), or with ``requested`` 0 one per :data:`PARALLEL_POINTS_PER_THREAD` points, at
    most the ``cores`` less the ``busy`` ones, and at least 1.

    The automatic count leaves busy cores alone: the threads of a parallel evaluation wait for each other,
    once per evaluation, and a thread that shares its core with another process makes all of them wait. With
    one busy process beside them on 2 cores, 2-thread alignments of 1,081 points took 1.45 times as long as
    1-thread ones (medians of 15; 6,167 points: 2.55 times, the slowest 18 times the 1-thread median)."""
    if requested < 0:
        raise ParameterError(f"the number of threads must be 0 (automatic) or more, got {requested}")
    if requested == 0:
        requested = min(points // PARALLEL_POINTS_PER_THREAD, cores - busy)
    return max(1, min(requested, cores))


def start_threads() -> None:
    """Start numba's threading layer; call it before the first :func:`score_terms` or :func:`newton_align` of a
    process. A compiled function loaded from numba's cache that calls a parallel one does not start the layer
    itself (numba issue 8578), and crashed the process when it ran before anything else had."""
    numba.get_num_threads()


@contextmanager
def numba_threads(threads: int) -> Iterator[None]:
    """numba's thread count set to ``threads`` inside the block (unchanged for 1: the serial kernel ignores it),
    and the previous count back after it."""
    previous = numba.get_num_threads()
    if threads <= 1 or threads == previous:
        yield
        return
    numba.set_num_threads(threads)
    try:
        yield
    finally:
        numba.set_num_threads(previous)


# ---------------------------------------------------------------------------------------------- numba kernels
#
# The hot loops are written out in one function each: a neighbour-search helper taking the map's arrays,
# called once per point, ran ten times slower than the same lines written in place.

# The cells around a point's voxel in the order they are visited: its own, the 6 sharing a face (ndt_omp's
# DIRECT7 looks at these 7), then the other 20 (a centroid within one resolution lies in one of all 27).
_CELL_OFFSETS = np.array(
    [(0, 0, 0), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]
    + [(dx, dy, dz) for dz in (-1, 0, 1) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if abs(dx) + abs(dy) + abs(dz) > 1],
    dtype=np.int64,
)
_CELLS_PER_MODE = (27, 7, 1)  # kdtree (the radius search), direct7, direct1


@numba.njit(cache=True)
def _angle_terms(p: FloatArray, want_hessian: bool) -> tuple[FloatArray, FloatArray]:
    # PCL's computeAngleDerivatives: rows a..h of eq. 6.19 and a2..f3 of eq. 6.21, with cos = 1, sin = 0 for
    # angles below 1e-4 rad, as PCL does.
    def cs(a: float) -> tuple[float, float]:
        if abs(a) < 10e-5:
            return 1.0, 0.0
        return math.cos(a), math.sin(a)

    cx, sx = cs(p[3])
    cy, sy = cs(p[4])
    cz, sz = cs(p[5])
    j = np.empty((8, 3))
    j[0] = (-sx * sz + cx * sy * cz, -sx * cz - cx * sy * sz, -cx * cy)
    j[1] = (cx * sz + sx * sy * cz, cx * cz - sx * sy * sz, -sx * cy)
    j[2] = (-sy * cz, sy * sz, cy)
    j[3] = (sx * cy * cz, -sx * cy * sz, sx * sy)
    j[4] = (-cx * cy * cz, cx * cy * sz, -cx * sy)
    j[5] = (-cy * sz, -cy * cz, 0.0)
    j[6] = (cx * cz - sx * sy * sz, -cx * sz - sx * sy * cz, 0.0)
    j[7] = (sx * cz + cx * sy * sz, cx * sy * cz - sx * sz, 0.0)
    h = np.zeros((15, 3))
    if want_hessian:
        h[0] = (-cx * sz - sx * sy * cz, -cx * cz + sx * sy * sz, sx * cy)
        h[1] = (-sx * sz + cx * sy * cz, -cx * sy * sz - sx * cz, -cx * cy)
        h[2] = (cx * cy * cz, -cx * cy * sz, cx * sy)
        h[3] = (sx * cy * cz, -sx * cy * sz, sx * sy)
        h[4] = (-sx * cz - cx * sy * sz, sx * sz - cx * sy * cz, 0.0)
        h[5] = (cx * cz - sx * sy * sz, -sx * sy * cz - cx * sz, 0.0)
        h[6] = (-cy * cz, cy * sz, -sy)
        h[7] = (-sx * sy * cz, sx * sy * sz, sx * cy)
        h[8] = (cx * sy * cz, -cx * sy * sz, -cx * cy)
        h[9] = (sy * sz, sy * cz, 0.0)
        h[10] = (-sx * cy * sz, -sx * cy * cz, 0.0)
        h[11] = (cx * cy * sz, cx * cy * cz, 0.0)
        h[12] = (-cy * cz, cy * sz, 0.0)
        h[13] = (-cx * sz - sx * sy * cz, -cx * cz + sx * sy * sz, 0.0)
        h[14] = (-sx * sz + cx * sy * cz, -cx * sy * sz - sx * cz, 0.0)
    return j, h


@numba.njit(cache=True)
def _chunk_terms(
    src: FloatArray,
    start: int,
    stop: int,
    tf: FloatArray,
    jang: FloatArray,
    hang: FloatArray,
    d1: float,
    d2: float,
    mode: int,
    derivatives: int,
    grid: tuple,  # type: ignore[type-arg]
    sums: FloatArray,
    grad: FloatArray,
    hess: FloatArray,
) -> None:
    # PCL's computeDerivatives (derivatives 1: score, gradient and Hessian) or the scores alone (derivatives
    # 0). For one point with Jacobian J and second derivatives H_ab, each voxel adds
    #   gradient  e J^T w                       (w = C x, e = d1 d2 exp(-d2/2 x^T C x))
    #   Hessian   e (J^T (C - d2 w w^T) J + w . H_ab)
    # so the voxels' terms are summed first (u = sum e w, M = sum e (C - d2 w w^T)) and J applied once per
    # point: the same sums as PCL's, in another order. Also the best single-voxel score of each point that
    # found a voxel (for the NVTL). Points start..stop-1 are added to sums (score, NVTL sum, points with a
    # voxel), grad and hess (its upper triangle), which start at zero.
    resolution, keys, table, origin, dims, centroids, means, inv_covs = grid
    inv_res = np.float32(1.0) / np.float32(resolution)
    res2 = resolution * resolution
    ncells = _CELLS_PER_MODE[mode]
    dense = table.size > 0
    ox, oy, oz = origin[0], origin[1], origin[2]
    nx, ny, nz = dims[0], dims[1], dims[2]
    nxy = nx * ny
    jac = np.zeros((3, 6))  # columns 0..2 are the identity and stay implicit
    hb = np.zeros((6, 6, 3))  # second derivative blocks (a, b) of the point, nonzero for a, b >= 3
    mm = np.empty((3, 3))
    mj = np.empty((3, 6))
    pj = np.empty(8)
    ph = np.empty(15)
    score = 0.0
    best_sum = 0.0
    found = 0
    for i in range(start, stop):
        x0, x1, x2 = src[i, 0], src[i, 1], src[i, 2]
        qx = tf[0, 0] * x0 + tf[0, 1] * x1 + tf[0, 2] * x2 + tf[0, 3]
        qy = tf[1, 0] * x0 + tf[1, 1] * x1 + tf[1, 2] * x2 + tf[1, 3]
        qz = tf[2, 0] * x0 + tf[2, 1] * x1 + tf[2, 2] * x2 + tf[2, 3]
        ix = _cell(qx, inv_res) - ox
        iy = _cell(qy, inv_res) - oy
        iz = _cell(qz, inv_res) - oz
        u0 = u1 = u2 = 0.0
        m00 = m01 = m02 = m11 = m12 = m22 = 0.0
        best = 0.0
        hits = 0
        used = 0
        for cell in range(ncells):
            rx = ix + _CELL_OFFSETS[cell, 0]
            ry = iy + _CELL_OFFSETS[cell, 1]
            rz = iz + _CELL_OFFSETS[cell, 2]
            if rx < 0 or ry < 0 or rz < 0 or rx >= nx or ry >= ny or rz >= nz:
                continue
            key = rx + ry * nx + rz * nxy
            if dense:  # voxel by key, -1 where empty
                v = np.int64(table[key])
            else:
                j = np.searchsorted(keys, key)
                v = np.int64(j) if j < keys.size and keys[j] == key else np.int64(-1)
            if v < 0:
                continue
            if mode == 0:  # PCL's radius search: the voxel's float centroid within one resolution
                cx, cy, cz = centroids[v, 0] - qx, centroids[v, 1] - qy, centroids[v, 2] - qz
                if cx * cx + cy * cy + cz * cz >= res2:
                    continue
            hits += 1
            a00, a01, a02 = inv_covs[v, 0, 0], inv_covs[v, 0, 1], inv_covs[v, 0, 2]
            if a00 != a00:  # a voxel without a finite inverse: found, scoring nothing
                continue
            e0, e1, e2 = qx - means[v, 0], qy - means[v, 1], qz - means[v, 2]
            a11, a12, a22 = inv_covs[v, 1, 1], inv_covs[v, 1, 2], inv_covs[v, 2, 2]
            w0 = a00 * e0 + a01 * e1 + a02 * e2
            w1 = a01 * e0 + a11 * e1 + a12 * e2
            w2 = a02 * e0 + a12 * e1 + a22 * e2
            ex = math.exp(-d2 * (e0 * w0 + e1 * w1 + e2 * w2) / 2.0)
            s = -d1 * ex
            if s > best:
                best = s
            e = d2 * ex
            if e > 1.0 or e < 0.0 or e != e:  # PCL skips such terms
                continue
            score += s
            used += 1
            if derivatives:
                e *= d1
                u0 += e * w0
                u1 += e * w1
                u2 += e * w2
                m00 += e * (a00 - d2 * w0 * w0)
                m01 += e * (a01 - d2 * w0 * w1)
                m02 += e * (a02 - d2 * w0 * w2)
                m11 += e * (a11 - d2 * w1 * w1)
                m12 += e * (a12 - d2 * w1 * w2)
                m22 += e * (a22 - d2 * w2 * w2)
        if hits:
            best_sum += best
            found += 1
        if used == 0 or not derivatives:
            continue
        for r in range(8):
            pj[r] = jang[r, 0] * x0 + jang[r, 1] * x1 + jang[r, 2] * x2
        jac[1, 3], jac[2, 3] = pj[0], pj[1]
        jac[0, 4], jac[1, 4], jac[2, 4] = pj[2], pj[3], pj[4]
        jac[0, 5], jac[1, 5], jac[2, 5] = pj[5], pj[6], pj[7]
        grad[0] += u0
        grad[1] += u1
        grad[2] += u2
        for col in range(3, 6):
            grad[col] += jac[0, col] * u0 + jac[1, col] * u1 + jac[2, col] * u2
        for r in range(15):
            ph[r] = hang[r, 0] * x0 + hang[r, 1] * x1 + hang[r, 2] * x2
        # a = (0, ph0, ph1), b = (0, ph2, ph3), c = (0, ph4, ph5), d = ph6..8, e = ph9..11, f = ph12..14
        hb[3, 3, 0], hb[3, 3, 1], hb[3, 3, 2] = 0.0, ph[0], ph[1]
        hb[3, 4, 0], hb[3, 4, 1], hb[3, 4, 2] = 0.0, ph[2], ph[3]
        hb[3, 5, 0], hb[3, 5, 1], hb[3, 5, 2] = 0.0, ph[4], ph[5]
        hb[4, 4, 0], hb[4, 4, 1], hb[4, 4, 2] = ph[6], ph[7], ph[8]
        hb[4, 5, 0], hb[4, 5, 1], hb[4, 5, 2] = ph[9], ph[10], ph[11]
        hb[5, 5, 0], hb[5, 5, 1], hb[5, 5, 2] = ph[12], ph[13], ph[14]
        mm[0, 0], mm[0, 1], mm[0, 2] = m00, m01, m02
        mm[1, 0], mm[1, 1], mm[1, 2] = m01, m11, m12
        mm[2, 0], mm[2, 1], mm[2, 2] = m02, m12, m22
        for col in range(3, 6):  # M J for the rotation columns
            for r in range(3):
                mj[r, col] = mm[r, 0] * jac[0, col] + mm[r, 1] * jac[1, col] + mm[r, 2] * jac[2, col]
        for a in range(3):
            for b in range(a, 3):
                hess[a, b] += mm[a, b]
            for b in range(3, 6):
                hess[a, b] += mj[a, b]
        for a in range(3, 6):
            for b in range(a, 6):
                hess[a, b] += (
                    jac[0, a] * mj[0, b]
                    + jac[1, a] * mj[1, b]
                    + jac[2, a] * mj[2, b]
                    + u0 * hb[a, b, 0]
                    + u1 * hb[a, b, 1]
                    + u2 * hb[a, b, 2]
                )
    sums[0] = score
    sums[1] = best_sum
    sums[2] = found


@numba.njit(parallel=True, cache=True)
def _ndt_kernel(
    src: FloatArray,
    tf: FloatArray,
    jang: FloatArray,
    hang: FloatArray,
    d1: float,
    d2: float,
    mode: int,
    derivatives: int,
    grid: tuple,  # type: ignore[type-arg]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    # Per-chunk sums of _chunk_terms, chunks in parallel; the caller adds them up in a fixed order, so the
    # result is the same for any number of threads. (The loop body is a single call: numba compiles a
    # parallel loop again inside every function that calls it, which took tens of seconds for a large body.)
    n = src.shape[0]
    nchunks = (n + CHUNK - 1) // CHUNK
    sums_c = np.zeros((nchunks, 3))
    grad_c = np.zeros((nchunks, 6))
    hess_c = np.zeros((nchunks, 6, 6))
    for c in numba.prange(nchunks):
        _chunk_terms(
            src, c * CHUNK, min(n, (c + 1) * CHUNK), tf, jang, hang, d1, d2, mode, derivatives, grid, sums_c[c],
            grad_c[c], hess_c[c],
        )  # fmt: skip
    return sums_c, grad_c, hess_c


@numba.njit(cache=True)
def _ndt_kernel_serial(
    src: FloatArray,
    tf: FloatArray,
    jang: FloatArray,
    hang: FloatArray,
    d1: float,
    d2: float,
    mode: int,
    derivatives: int,
    grid: tuple,  # type: ignore[type-arg]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    # _ndt_kernel in the calling thread: the same chunks, so the same sums, without the thread pool.
    n = src.shape[0]
    nchunks = (n + CHUNK - 1) // CHUNK
    sums_c = np.zeros((nchunks, 3))
    grad_c = np.zeros((nchunks, 6))
    hess_c = np.zeros((nchunks, 6, 6))
    for c in range(nchunks):
        _chunk_terms(
            src, c * CHUNK, min(n, (c + 1) * CHUNK), tf, jang, hang, d1, d2, mode, derivatives, grid, sums_c[c],
            grad_c[c], hess_c[c],
        )  # fmt: skip
    return sums_c, grad_c, hess_c


# ---------------------------------------------------------------------------------------------- the optimiser
#
# Newton's method with the More-Thuente line search, as PCL's computeTransformation and computeStepLengthMT,
# compiled whole: an alignment evaluates the score a hundred times or more, and the Python between the
# evaluations cost as much as the evaluations.

# score_terms() with derivatives, as a runtime value: numba compiles a function again for every literal argument.
_DERIVATIVES = np.int64(1)
_RCOND = 6 * np.finfo(np.float64).eps  # Eigen's JacobiSVD threshold for a 6 x 6 system (numpy's default too)


@numba.njit(cache=True)
def matrix_from_p(p: FloatArray) -> FloatArray:
    """PCL's convertTransform of (x, y, z, roll, pitch, yaw): Translation * AngleAxis(x) * AngleAxis(y) *
    AngleAxis(z), written out."""
    ca, sa = math.cos(p[3]), math.sin(p[3])
    cb, sb = math.cos(p[4]), math.sin(p[4])
    cc, sc = math.cos(p[5]), math.sin(p[5])
    t = np.zeros((4, 4))
    t[0, 0], t[0, 1], t[0, 2], t[0, 3] = cb * cc, -cb * sc, sb, p[0]
    t[1, 0], t[1, 1], t[1, 2], t[1, 3] = ca * sc + sa * sb * cc, ca * cc - sa * sb * sc, -sa * cb, p[1]
    t[2, 0], t[2, 1], t[2, 2], t[2, 3] = sa * sc - ca * sb * cc, sa * cc + ca * sb * sc, ca * cb, p[2]
    t[3, 3] = 1.0
    return t


@numba.njit(cache=True)
def score_terms(
    src: FloatArray,
    tf: FloatArray,
    p: FloatArray,
    derivatives: int,
    d1: float,
    d2: float,
    mode: int,
    grid: tuple,  # type: ignore[type-arg]
    parallel: bool,
) -> tuple[float, FloatArray, FloatArray, float, int]:
    """Score, gradient and Hessian (``derivatives`` 1; 0: the score alone) of the scan at the transform
    ``tf`` of parameters ``p`` (used for the derivatives), with the NVTL sum and the number
    of points that found a voxel. ``parallel``: on numba's threads (as many as ``numba.set_num_threads``
    says), else in the calling thread; the result is the same."""
    jang, hang = _angle_terms(p, derivatives > 0)
    if parallel:
        sums_c, grad_c, hess_c = _ndt_kernel(src, tf, jang, hang, d1, d2, mode, derivatives, grid)
    else:
        sums_c, grad_c, hess_c = _ndt_kernel_serial(src, tf, jang, hang, d1, d2, mode, derivatives, grid)
    score, best, found = 0.0, 0.0, 0
    grad = np.zeros(6)
    hess = np.zeros((6, 6))
    for c in range(sums_c.shape[0]):
        score += sums_c[c, 0]
        best += sums_c[c, 1]
        found += int(sums_c[c, 2])
        for a in range(6):
            grad[a] += grad_c[c, a]
            for b in range(a, 6):
                hess[a, b] += hess_c[c, a, b]
    for a in range(6):
        for b in range(a):
            hess[a, b] = hess[b, a]
    return score, grad, hess, best, found


STYLE_PCL, STYLE_NDT_OMP = 0, 1  # newton_align's control flow: PCL's NDT, or ndt_omp's multigrid NDT


@numba.njit(cache=True)
def newton_align(
    src: FloatArray,
    p0: FloatArray,
    d1: float,
    d2: float,
    mode: int,
    grid: tuple,  # type: ignore[type-arg]
    step_size: float,
    trans_epsilon: float,
    max_iterations: int,
    parallel: bool,
    style: int,
) -> tuple[FloatArray, float, FloatArray, int, bool, bool, FloatArray, FloatArray]:
    """Newton's method from parameters ``p0``: (parameters, score, Hessian, iterations, converged, stopped by
    max_iterations, score after each iteration, parameters before the first and after each iteration).

    ``style`` :data:`STYLE_PCL`: PCL's computeTransformation with the More-Thuente line search; it stops when a
    step is shorter than ``trans_epsilon`` (never after the first), as pclomp's NDT and Autoware.AI do.
    :data:`STYLE_NDT_OMP`: tier4 ndt_omp's ``MultiGridNormalDistributionsTransform`` as Autoware Universe runs
    it (``use_line_search`` false): each step is the Newton step's length clamped to [``trans_epsilon`` / 2,
    ``step_size``], and it stops after any iteration whose step is shorter than ``trans_epsilon``.
    ``parallel``: as in :func:`score_terms`."""
    p = p0.copy()
    history = np.zeros(max_iterations)
    path = np.zeros((max_iterations + 1, 6))
    path[0] = p
    score, grad, hess, _, _ = score_terms(src, matrix_from_p(p), p, _DERIVATIVES, d1, d2, mode, grid, parallel)
    iterations, converged, hit_max = 0, False, False
    while True:
        if not (np.isfinite(grad).all() and np.isfinite(hess).all()):
            break
        delta = _newton_step(hess, grad)
        norm = math.sqrt((delta * delta).sum())
        if norm == 0 or not math.isfinite(norm):
            converged = norm == 0
            break
        direction = delta / norm
        step, score, grad, hess, direction = _more_thuente(
            src, p, direction, norm, step_size, trans_epsilon / 2, score, grad, hess, d1, d2, mode, grid, parallel,
            style == STYLE_PCL,
        )  # fmt: skip
        p = p + direction * step
        history[iterations] = score
        iterations += 1
        path[iterations] = p
        first = iterations == 1 and style == STYLE_PCL
        if not first and abs(step) < trans_epsilon:
            converged = True
            if style == STYLE_PCL or iterations < max_iterations:
                break
        if iterations >= max_iterations:
            hit_max = True
            break
    return p, score, hess, iterations, converged, hit_max, history[:iterations].copy(), path[: iterations + 1].copy()


@numba.njit(cache=True)
def _newton_step(hess: FloatArray, grad: FloatArray) -> FloatArray:
    # The Newton direction for maximisation, -H^-1 g, by the SVD pseudo-inverse as Eigen's JacobiSVD solve:
    # singular values below 6 eps times the largest count as zero.
    u, sv, vt = np.linalg.svd(hess)
    coef = u.T @ -grad
    for k in range(6):
        coef[k] = coef[k] / sv[k] if sv[k] > _RCOND * sv[0] else 0.0
    step: FloatArray = vt.T @ coef
    return step


@numba.njit(cache=True)
def _more_thuente(
    src: FloatArray,
    x: FloatArray,
    step_dir: FloatArray,
    step_init: float,
    step_max: float,
    step_min: float,
    score: float,
    grad: FloatArray,
    hess: FloatArray,
    d1: float,
    d2: float,
    mode: int,
    grid: tuple,  # type: ignore[type-arg]
    parallel: bool,
    line_search: bool,
) -> tuple[float, float, FloatArray, FloatArray, FloatArray]:
    # PCL's computeStepLengthMT (More and Thuente 1994), on phi(a) = -score(x + a * step_dir). Without
    # `line_search` (ndt_omp's use_line_search false) the first trial, the clamped Newton step, is taken.
    phi_0 = -score
    d_phi_0 = -(grad * step_dir).sum()
    if d_phi_0 >= 0:
        if d_phi_0 == 0:
            return 0.0, score, grad, hess, step_dir
        d_phi_0 = -d_phi_0
        step_dir = -step_dir
    max_step_iterations, mu, nu = 10, 1e-4, 0.9
    a_l = a_u = 0.0
    f_l = f_u = _psi(0.0, phi_0, phi_0, d_phi_0, mu)
    g_l = g_u = _dpsi(d_phi_0, d_phi_0, mu)
    interval_converged = (step_max - step_min) < 0
    open_interval = True
    a_t = max(min(step_init, step_max), step_min)
    p_t = x + step_dir * a_t
    score, grad, hess, _, _ = score_terms(src, matrix_from_p(p_t), p_t, _DERIVATIVES, d1, d2, mode, grid, parallel)
    phi_t = -score
    d_phi_t = -(grad * step_dir).sum()
    psi_t = _psi(a_t, phi_t, phi_0, d_phi_0, mu)
    d_psi_t = _dpsi(d_phi_t, d_phi_0, mu)
    step_iterations = 0
    if not line_search:
        return a_t, score, grad, hess, step_dir
    while not interval_converged and step_iterations < max_step_iterations and (psi_t > 0 or d_phi_t > -nu * d_phi_0):
        if open_interval:
            a_t = _trial_value(a_l, f_l, g_l, a_u, f_u, g_u, a_t, psi_t, d_psi_t)
        else:
            a_t = _trial_value(a_l, f_l, g_l, a_u, f_u, g_u, a_t, phi_t, d_phi_t)
        a_t = max(min(a_t, step_max), step_min)
        p_t = x + step_dir * a_t
        # With the Hessian: PCL evaluates the last trial point again for it, this keeps it (the same numbers).
        score, grad, hess, _, _ = score_terms(src, matrix_from_p(p_t), p_t, _DERIVATIVES, d1, d2, mode, grid, parallel)
        phi_t = -score
        d_phi_t = -(grad * step_dir).sum()
        psi_t = _psi(a_t, phi_t, phi_0, d_phi_0, mu)
        d_psi_t = _dpsi(d_phi_t, d_phi_0, mu)
        if open_interval and psi_t <= 0 and d_psi_t >= 0:
            open_interval = False
            f_l += phi_0 - mu * d_phi_0 * a_l
            g_l += mu * d_phi_0
            f_u += phi_0 - mu * d_phi_0 * a_u
            g_u += mu * d_phi_0
        if open_interval:
            interval_converged, a_l, f_l, g_l, a_u, f_u, g_u = _update_interval(
                a_l, f_l, g_l, a_u, f_u, g_u, a_t, psi_t, d_psi_t
            )
        else:
            interval_converged, a_l, f_l, g_l, a_u, f_u, g_u = _update_interval(
                a_l, f_l, g_l, a_u, f_u, g_u, a_t, phi_t, d_phi_t
            )
        step_iterations += 1
    return a_t, score, grad, hess, step_dir


@numba.njit(cache=True)
def _psi(a: float, f_a: float, f_0: float, g_0: float, mu: float) -> float:
    return f_a - f_0 - mu * g_0 * a


@numba.njit(cache=True)
def _dpsi(g_a: float, g_0: float, mu: float) -> float:
    return g_a - mu * g_0


@numba.njit(cache=True)
def _update_interval(
    a_l: float, f_l: float, g_l: float, a_u: float, f_u: float, g_u: float, a_t: float, f_t: float, g_t: float
) -> tuple[bool, float, float, float, float, float, float]:
    # PCL's updateIntervalMT: (interval converged, new end points).
    if f_t > f_l:
        return False, a_l, f_l, g_l, a_t, f_t, g_t
    if g_t * (a_l - a_t) > 0:
        return False, a_t, f_t, g_t, a_u, f_u, g_u
    if g_t * (a_l - a_t) < 0:
        return False, a_t, f_t, g_t, a_l, f_l, g_l
    return True, a_l, f_l, g_l, a_u, f_u, g_u


@numba.njit(cache=True)
def _trial_value(
    a_l: float, f_l: float, g_l: float, a_u: float, f_u: float, g_u: float, a_t: float, f_t: float, g_t: float
) -> float:
    # PCL's trialValueSelectionMT (More and Thuente 1994, with Sun and Yuan 2006's interpolants).
    if a_t == a_l and a_t == a_u:
        return a_t
    if a_t == a_l:
        case = 4
    elif f_t > f_l:
        case = 1
    elif g_t * g_l < 0:
        case = 2
    elif abs(g_t) <= abs(g_l):
        case = 3
    else:
        case = 4
    if case == 4:
        z = 3 * (f_t - f_u) / (a_t - a_u) - g_t - g_u
        w = math.sqrt(z * z - g_t * g_u)
        return a_u + (a_t - a_u) * (w - g_u - z) / (g_t - g_u + 2 * w)
    z = 3 * (f_t - f_l) / (a_t - a_l) - g_t - g_l
    w = math.sqrt(z * z - g_t * g_l)
    a_c = a_l + (a_t - a_l) * (w - g_l - z) / (g_t - g_l + 2 * w)
    if case == 1:
        a_q = a_l - 0.5 * (a_l - a_t) * g_l / (g_l - (f_l - f_t) / (a_l - a_t))
        return a_c if abs(a_c - a_l) < abs(a_q - a_l) else 0.5 * (a_q + a_c)
    a_s = a_l - (a_l - a_t) / (g_l - g_t) * g_l
    if case == 2:
        return a_c if abs(a_c - a_t) >= abs(a_s - a_t) else a_s
    a_next = a_c if abs(a_c - a_t) < abs(a_s - a_t) else a_s
    if a_t > a_l:
        return min(a_t + 0.66 * (a_u - a_t), a_next)
    return max(a_t + 0.66 * (a_u - a_t), a_next)
