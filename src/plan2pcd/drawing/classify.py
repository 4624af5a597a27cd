"""Telling a drawing's walls from the rest of its ink: text, dimension and dashed lines, door arcs, furniture.

Pure functions over numpy arrays: an ``(H, W)`` uint8 ink mask (1 = ink) and the drawing's metres per pixel in,
an ``(H, W)`` uint8 label image out, one :class:`~plan2pcd.modes.InkClass` code per pixel (0 = paper).

The work is done on a copy of the mask reduced to about ``work_px_m`` per pixel (a cell is ink when any of its
pixels is), where the shapes that matter are a few pixels wide; the labels found there are brought back to the
full drawing and kept on its ink only, and on the paper between the two lines of a double-line wall. The steps:

1. **Small shapes** (connected components shorter than ``small_m`` end to end): a solid blob of about wall
   thickness is a column; rows of short thin dashes are dashed lines; rows of small shapes are text; the rest is
   furniture and symbols.
2. **Double-line walls**: the paper that a closing by a disc of the maximum wall thickness fills is the gap
   between two lines closer than that; where such a gap is a band of even width at least ``line_m`` long, the
   two lines are one wall and the paper between them is filled.
3. **Solid ink** (filled, hatched or filled-in double-line walls): what remains after an opening by a square of
   ``solid_m``. Solid ink in which a square wider than the maximum wall thickness fits, and which is not a long
   band (a thick wall), is a filled area: a label box, a coloured zone, hatching inside a room.
4. **Windows**: a gap ``window_min_m`` to ``window_max_m`` long in a solid wall (between two of its pieces in
   line, no wider than the wall), spanned along its length by two or more thin lines (the wall's faces, the
   glass), is a window: its lines are windows, wall below the sill and above the head in the map. A gap with one
   line across it (a door's threshold) stays wall.
5. **Thin ink** of the large shapes: straight horizontal and vertical lines at least ``line_m`` long that join
   solid walls, or other lines at an angle to them, are walls; a line standing alone is a dimension or grid line;
   a curve about a hinge point of door size is a door; the rest is furniture.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, replace

import cv2
import numba
import numpy as np
import numpy.typing as npt

from plan2pcd.errors import ParameterError
from plan2pcd.modes import WALL_CLASSES, InkClass

Mask = npt.NDArray[np.uint8]
Labels = npt.NDArray[np.uint8]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.float64]
Components = npt.NDArray[np.int32]  # a label image of connected components
CellCounts = npt.NDArray[np.uint16] | npt.NDArray[np.int32]  # ink pixels per cell of the work image

UNIFORM = 0.4  # a gap is a band between two lines when its mean depth is this share of its deepest
_PAIRED = 127  # work label of the paper filled between the lines of a double-line wall (a wall on the ink's behalf)
_PAIRED_WINDOW = 126  # ... and of the paper between a window's lines (a window on the ink's behalf)


@dataclass(frozen=True)
class InkClassParams:
    """Sizes (metres) by which ink is told apart; the defaults suit drawings at 1:50 to 1:200."""

    max_wall_thickness_m: float = 0.6
    work_px_m: float = 0.04  # the reduced resolution the shapes are judged at
    small_m: float = 1.0  # shapes shorter than this end to end are never walls (unless columns)
    solid_m: float = 0.08  # ink at least this thick (after closing 1-pixel gaps, as in hatching) is solid
    line_m: float = 1.0  # straight lines at least this long can be walls
    text_height_m: float = 0.6  # small shapes up to this high in a row are text
    dash_gap_m: float = 0.3  # dashes of a dashed line lie at most this far apart
    door_min_m: float = 0.5  # door arcs have a radius from this ...
    door_max_m: float = 1.3  # ... to this
    long_m: float = 3.0  # thin shapes of the large ones at least this long end to end are walls (curved walls)
    window_min_m: float = 0.4  # a gap in a solid wall this long to ...
    window_max_m: float = 3.0  # ... this long, spanned by two or more thin lines along it, is a window

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (isinstance(value, float | int) and math.isfinite(value) and value > 0):
                raise ParameterError(f"{name} must be a positive number of metres, got {value!r}")
        if self.door_min_m >= self.door_max_m:
            raise ParameterError(f"door_min_m ({self.door_min_m}) must be below door_max_m ({self.door_max_m})")


@dataclass(frozen=True)
class InkClasses:
    """A label image of ink classes over the drawing, and how many pixels each class holds.

    ``labels`` holds :attr:`InkClass.code` values (0 = paper), and ``counts`` the pixels of each class in it
    (classes without pixels left out); wall pixels include the paper filled between the lines of double-line walls
    (``paired_fill_px`` of them). ``work_px`` is the reduction the shapes were judged at (pixels of the drawing
    per pixel of the work image).
    """

    labels: Labels
    counts: dict[InkClass, int]
    paired_fill_px: int
    work_px: int

    def mask(self, classes: Iterable[InkClass] = WALL_CLASSES, out: Mask | None = None) -> Mask:
        """``(H, W)`` uint8 mask, 1 where a pixel is of one of ``classes``; written into ``out`` when given (an
        array of that shape the caller no longer needs, such as the ink mask the classes came from)."""
        if out is not None and (out.shape != self.labels.shape or out.dtype != np.uint8):
            raise ParameterError(f"mask out= expects a {self.labels.shape} uint8 array, got {out.shape} {out.dtype}")
        wanted = set(classes)
        codes = sorted({c.code for c in wanted})
        if not any(self.counts.get(c, 0) for c in wanted):  # none of them in the drawing (or no classes)
            if out is None:
                return np.zeros(self.labels.shape, dtype=np.uint8)  # calloc: pages untouched until read
            out[...] = 0
            return out
        out = np.empty_like(self.labels) if out is None else out
        # Runs of consecutive codes (walls and columns are one): a range test per run, in vector instructions.
        starts = [c for c in codes if c - 1 not in codes]
        ends = [c for c in codes if c + 1 not in codes]
        _in_ranges(self.labels, np.array([starts, ends], dtype=np.uint8).T.copy(), out)
        return out

    def counts_by_name(self) -> dict[str, int]:
        """Pixel counts keyed by class name, every class listed (for reports)."""
        return {c.value: self.counts.get(c, 0) for c in InkClass}


@numba.njit(cache=True, nogil=True)
def _in_ranges(labels: Labels, ranges: Labels, out: Mask) -> None:
    """``out`` = 1 where ``labels`` lies in one of the (first, last) ``ranges`` (at least one), else 0."""
    h, w = labels.shape
    for y in range(h):
        src = labels[y]
        dst = out[y]
        lo, hi = ranges[0, 0], ranges[0, 1]
        for x in range(w):
            dst[x] = (src[x] >= lo) & (src[x] <= hi)
        for r in range(1, ranges.shape[0]):
            lo, hi = ranges[r, 0], ranges[r, 1]
            for x in range(w):
                dst[x] |= (src[x] >= lo) & (src[x] <= hi)


def classify_ink(
    ink: Mask,
    metres_per_pixel: float,
    max_wall_thickness_m: float = 0.6,
    params: InkClassParams | None = None,
) -> InkClasses:
    """The class of every ink pixel of a drawing (see the module's description of the steps).

    ``ink`` holds 0 (paper) and 1 (ink); ``max_wall_thickness_m`` overrides the one of ``params``."""
    if ink.ndim != 2 or ink.dtype != np.uint8:
        raise ParameterError(f"classify_ink expects a (H, W) uint8 ink mask, got shape {ink.shape} {ink.dtype}")
    if not (math.isfinite(metres_per_pixel) and metres_per_pixel > 0):
        raise ParameterError(f"metres per pixel must be a positive number, got {metres_per_pixel}")
    params = replace(params or InkClassParams(), max_wall_thickness_m=max_wall_thickness_m)
    factor = max(1, int(params.work_px_m / metres_per_pixel + 1e-9))
    ink = np.ascontiguousarray(ink)
    # The kernels' outputs are allocated here, by numpy, which asks for huge pages: arrays that numba allocates
    # took twice as long to fill on an A0 sheet.
    cells = (-(-ink.shape[0] // factor), -(-ink.shape[1] // factor))
    counts_px: CellCounts = np.zeros(cells, dtype=np.uint16) if factor < 256 else np.zeros(cells, dtype=np.int32)
    _cell_counts(ink, factor, counts_px)  # the mask at 1/factor of its size: a cell is ink when any pixel is
    work = (counts_px > 0).view(np.uint8)
    work_labels = _classify_work(work, metres_per_pixel * factor, params)
    labels, on_ink, on_paper = _restore(work_labels, ink, factor, counts_px)
    counts = {c: int(on_ink[c.code]) for c in InkClass if on_ink[c.code]}
    paired = int(on_paper[_PAIRED])
    walls = counts.get(InkClass.WALL, 0) + int(on_ink[_PAIRED]) + paired
    if walls:
        counts[InkClass.WALL] = walls
    windows = counts.get(InkClass.WINDOW, 0) + int(on_ink[_PAIRED_WINDOW]) + int(on_paper[_PAIRED_WINDOW])
    if windows:
        counts[InkClass.WINDOW] = windows
    return InkClasses(labels, counts, paired, factor)


# --- resolution -------------------------------------------------------------------------------------------------
# The three passes over the full drawing (reducing it, carrying the labels back, counting the classes) are numba
# kernels: each reads the drawing once, in place, with loops the compiler turns into vector instructions.


@numba.njit(cache=True, nogil=True)
def _cell_counts(ink: Mask, factor: int, counts: CellCounts) -> None:
    """``counts``: the ink pixels in each ``factor`` x ``factor`` cell of ``ink`` (cells at the right and bottom
    edges may be cut), added."""
    h, w = ink.shape
    hh, ww = counts.shape
    column = np.zeros(ww * factor, dtype=np.uint16)  # ink per pixel column within the current row of cells
    for cy in range(hh):
        column[:] = 0
        for y in range(cy * factor, min(h, (cy + 1) * factor)):
            row = ink[y]
            for x in range(w):
                column[x] += np.uint16(row[x] != 0)
        out = counts[cy]
        for k in range(factor):  # the k-th column of every cell at a time: loops of stride factor, no inner loop
            for cx in range(ww):
                out[cx] += column[cx * factor + k]


@numba.njit(cache=True, nogil=True)
def _restore_kernel(work_labels: Labels, ink: Mask, factor: int, on_ink: Labels, on_paper: Labels,
                    out: Labels) -> None:  # fmt: skip
    # Each row of cells is spread to a row of pixels once (one label for ink, one for paper), then every pixel
    # row of it picks one of the two by its ink: a branch-free select. Rows of cells without labels are skipped.
    h, w = ink.shape
    hh, ww = work_labels.shape
    cell_a = np.zeros(ww, dtype=np.uint8)
    cell_b = np.zeros(ww, dtype=np.uint8)
    a = np.zeros(ww * factor, dtype=np.uint8)
    b = np.zeros(ww * factor, dtype=np.uint8)
    for cy in range(hh):
        cells = work_labels[cy]
        seen = 0
        for cx in range(ww):
            seen |= cells[cx]
        if seen == 0:
            continue
        paper = 0
        for cx in range(ww):
            cell_a[cx] = on_ink[cells[cx]]
            cell_b[cx] = on_paper[cells[cx]]
            paper |= cell_b[cx]
        for k in range(factor):
            for cx in range(ww):
                a[cx * factor + k] = cell_a[cx]
        if paper:
            for k in range(factor):
                for cx in range(ww):
                    b[cx * factor + k] = cell_b[cx]
        for y in range(cy * factor, min(h, (cy + 1) * factor)):
            row = ink[y]
            dst = out[y]
            if paper:
                for x in range(w):
                    pick = np.uint8(0) - np.uint8(row[x] != 0)  # 0xFF on ink, 0 on paper
                    dst[x] = b[x] ^ ((a[x] ^ b[x]) & pick)
            else:
                for x in range(w):
                    dst[x] = a[x] & (np.uint8(0) - np.uint8(row[x] != 0))


@numba.njit(cache=True, nogil=True)
def _class_pixels(work_labels: Labels, counts: CellCounts, h: int, w: int,
                  factor: int) -> tuple[IntArray, IntArray]:  # fmt: skip
    """Pixels of the drawing by work label: on ink, and on paper (from the ink count and the size of each cell)."""
    on_ink = np.zeros(256, dtype=np.int64)
    on_paper = np.zeros(256, dtype=np.int64)
    hh, ww = work_labels.shape
    for cy in range(hh):
        ch = min(h, (cy + 1) * factor) - cy * factor
        for cx in range(ww):
            code = work_labels[cy, cx]
            if code:
                cw = min(w, (cx + 1) * factor) - cx * factor
                on_ink[code] += counts[cy, cx]
                on_paper[code] += ch * cw - counts[cy, cx]
    return on_ink, on_paper


def _restore(work_labels: Labels, ink: Mask, factor: int,
             counts: CellCounts) -> tuple[Labels, IntArray, IntArray]:  # fmt: skip
    """Work labels on the full drawing: on its ink, and on the paper filled between double lines; and the pixels of
    each work label on ink and on paper."""
    h, w = ink.shape
    labels = np.zeros((h, w), dtype=np.uint8)  # pages untouched by the kernel stay unallocated zeros
    _restore_kernel(work_labels, ink, factor, _ON_INK, _ON_PAPER, labels)
    on_ink, on_paper = _class_pixels(work_labels, counts, h, w, factor)
    return labels, on_ink, on_paper


def _restore_luts() -> tuple[Labels, Labels]:
    codes = np.arange(256)
    on_ink = np.where(codes == _PAIRED, InkClass.WALL.code, codes).astype(np.uint8)  # on ink: its class
    on_ink[_PAIRED_WINDOW] = InkClass.WINDOW.code
    on_paper = np.zeros(256, dtype=np.uint8)
    on_paper[_PAIRED] = InkClass.WALL.code  # paper between double lines: wall
    on_paper[_PAIRED_WINDOW] = InkClass.WINDOW.code  # paper between a window's lines: window
    return on_ink, on_paper


_ON_INK, _ON_PAPER = _restore_luts()


# --- per-component lookups --------------------------------------------------------------------------------------
# Components are labelled by OpenCV (labels only: its statistics cost three times the labelling); their boxes and
# areas, and every per-component lookup, are single passes over the label image in numba.


@numba.njit(cache=True, nogil=True)
def _boxes(comp: Components, n: int) -> npt.NDArray[np.int32]:
    """OpenCV's component statistics (left, top, width, height, area; zeros for the background)."""
    x0 = np.full(n, 2**31 - 1, dtype=np.int64)
    y0 = np.full(n, 2**31 - 1, dtype=np.int64)
    x1 = np.full(n, -1, dtype=np.int64)
    y1 = np.full(n, -1, dtype=np.int64)
    area = np.zeros(n, dtype=np.int64)
    h, w = comp.shape
    for y in range(h):
        row = comp[y]
        for x in range(w):
            k = row[x]
            if k:
                area[k] += 1
                if x < x0[k]:
                    x0[k] = x
                if x > x1[k]:
                    x1[k] = x
                if y < y0[k]:
                    y0[k] = y
                y1[k] = y
    stats = np.zeros((n, 5), dtype=np.int32)
    for k in range(1, n):
        stats[k, 0] = x0[k]
        stats[k, 1] = y0[k]
        stats[k, 2] = x1[k] - x0[k] + 1
        stats[k, 3] = y1[k] - y0[k] + 1
        stats[k, 4] = area[k]
    return stats


@numba.njit(cache=True, nogil=True)
def _take(table: Mask, comp: Components, out: Mask) -> None:
    """``out`` = ``table[comp]``: a value per component, as an image."""
    h, w = comp.shape
    for y in range(h):
        src = comp[y]
        dst = out[y]
        for x in range(w):
            dst[x] = table[src[x]]


@numba.njit(cache=True, nogil=True)
def _count_on(comp: Components, mask: Mask, n: int) -> IntArray:
    """Pixels of each component where ``mask`` is set."""
    count = np.zeros(n, dtype=np.int64)
    h, w = comp.shape
    for y in range(h):
        for x in range(w):
            if mask[y, x]:
                count[comp[y, x]] += 1
    return count


@numba.njit(cache=True, nogil=True)
def _depth_stats(comp: Components, depth: npt.NDArray[np.float32], n: int) -> tuple[FloatArray, FloatArray]:
    """Deepest and summed ``depth`` of each component (pixel order, as ``np.bincount``)."""
    deepest = np.zeros(n, dtype=np.float64)
    total = np.zeros(n, dtype=np.float64)
    h, w = comp.shape
    for y in range(h):
        for x in range(w):
            k = comp[y, x]
            if k:
                d = np.float64(depth[y, x])
                total[k] += d
                if d > deepest[k]:
                    deepest[k] = d
    return deepest, total


@numba.njit(cache=True, nogil=True)
def _group_of(comp: Components, mask: Mask, groups: Components, n: int) -> IntArray:
    """For each component, the label in ``groups`` of one of its pixels where ``mask`` is set (0 if none)."""
    out = np.zeros(n, dtype=np.int64)
    h, w = comp.shape
    for y in range(h):
        for x in range(w):
            if mask[y, x]:
                out[comp[y, x]] = groups[y, x]
    return out


@numba.njit(cache=True, nogil=True)
def _paint(labels: Labels, comp: Components, table: Labels) -> None:
    """``labels`` set to ``table[comp]`` where that is not 0."""
    h, w = comp.shape
    for y in range(h):
        for x in range(w):
            c = table[comp[y, x]]
            if c:
                labels[y, x] = c


@numba.njit(cache=True, nogil=True)
def _pixels_of(comp: Components, table: Mask) -> tuple[IntArray, IntArray, IntArray]:
    """Row, column and label of each pixel of the components ``table`` names, in raster order."""
    h, w = comp.shape
    n = 0
    for y in range(h):
        for x in range(w):
            if table[comp[y, x]]:
                n += 1
    ys = np.empty(n, dtype=np.int64)
    xs = np.empty(n, dtype=np.int64)
    ids = np.empty(n, dtype=np.int64)
    i = 0
    for y in range(h):
        for x in range(w):
            k = comp[y, x]
            if table[k]:
                ys[i], xs[i], ids[i] = y, x, k
                i += 1
    return ys, xs, ids


def _components(mask: Mask) -> tuple[int, Components, npt.NDArray[np.int32]]:
    """8-connected components of ``mask``: their number (with the background), label image and statistics."""
    n, comp = cv2.connectedComponentsWithAlgorithm(mask, 8, cv2.CV_32S, cv2.CCL_GRANA)
    return int(n), comp, _boxes(comp, int(n))


def _select(comp: Components, keep: BoolArray) -> Mask:
    """``(H, W)`` uint8 mask of the components ``keep`` names."""
    out = np.empty(comp.shape, dtype=np.uint8)
    _take(keep.astype(np.uint8), comp, out)
    return out


# --- the work image ---------------------------------------------------------------------------------------------


def _px(metres: float, px_m: float, least: int = 1) -> int:
    return max(least, round(metres / px_m))


def _square(k: int) -> Mask:
    return np.ones((k, k), dtype=np.uint8)


def _open(mask: Mask, kernel: Mask) -> Mask:
    return np.asarray(cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel, borderType=cv2.BORDER_CONSTANT,
                                       borderValue=0), dtype=np.uint8)  # fmt: skip


def _close(mask: Mask, kernel: Mask) -> Mask:
    # Padded, so that ink at the image edge does not grow into the border.
    ky, kx = kernel.shape
    py, px = ky, kx
    padded = cv2.copyMakeBorder(mask, py, py, px, px, cv2.BORDER_CONSTANT, value=0)
    closed = cv2.morphologyEx(padded, cv2.MORPH_CLOSE, kernel)
    return np.ascontiguousarray(closed[py:-py, px:-px], dtype=np.uint8)


def _classify_work(m: Mask, px_m: float, p: InkClassParams) -> Labels:
    labels = np.zeros(m.shape, dtype=np.uint8)
    if not m.any():
        return labels
    _, comp, stats = _components(m)
    extent = np.maximum(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT])
    small = extent < _px(p.small_m, px_m, 2)
    small[0] = False
    large = ~small
    large[0] = False
    _label_large(_select(comp, large), labels, px_m, p)
    _label_small(comp, stats, small, labels, px_m, p)
    return labels


def _not(mask: Mask) -> Mask:
    """1 - ``mask`` for a 0/1 mask."""
    return np.asarray(cv2.bitwise_xor(mask, 1), dtype=np.uint8)


@numba.njit(cache=True, nogil=True)
def _compose_large(labels: Labels, codes: Labels, big: Mask, rest_code: Labels, lone_lines: Mask, area: Mask,
                   paired: Mask, near_solid: Mask, walls_solid: Mask, wall_lines: Mask,
                   windows: Mask) -> None:  # fmt: skip
    # The classes of the large shapes, the later rules over the earlier: from the last rule to the first, the
    # first that applies. codes: wall, paired fill, fill, dimension, window.
    wall, pair, fill, dim, window, pair_window = codes[0], codes[1], codes[2], codes[3], codes[4], codes[5]
    h, w = labels.shape
    for y in range(h):
        for x in range(w):
            if windows[y, x] and (big[y, x] or walls_solid[y, x] or paired[y, x]):
                labels[y, x] = window if big[y, x] else pair_window
            elif wall_lines[y, x]:
                labels[y, x] = wall
            elif walls_solid[y, x]:
                labels[y, x] = wall if big[y, x] else pair
            elif near_solid[y, x] and big[y, x]:
                labels[y, x] = wall
            elif paired[y, x]:
                labels[y, x] = pair
            elif area[y, x] and big[y, x]:
                labels[y, x] = fill
            elif lone_lines[y, x]:
                labels[y, x] = dim
            elif rest_code[y, x]:
                labels[y, x] = rest_code[y, x]


_LARGE_CODES = np.array([InkClass.WALL.code, _PAIRED, InkClass.FILL.code, InkClass.DIMENSION.code,
                         InkClass.WINDOW.code, _PAIRED_WINDOW], dtype=np.uint8)  # fmt: skip


def _label_large(big: Mask, labels: Labels, px_m: float, p: InkClassParams) -> None:
    """Walls, filled areas, lines, doors and furniture among the large shapes."""
    thick = _px(p.max_wall_thickness_m, px_m, 2)
    solid_k = _px(p.solid_m, px_m, 3)
    line_k = _px(p.line_m, px_m, 2 * solid_k)
    paired = _paired_fill(big, thick, line_k)
    filled = cv2.bitwise_or(big, paired)
    solid = _open(_close(filled, _square(3)), _square(solid_k))
    area = _filled_areas(solid, thick)
    walls_solid = _drop_short(cv2.bitwise_and(solid, _not(area)), _px(p.small_m, px_m, 2))
    near_solid = cv2.dilate(walls_solid, _square(3))
    thin = cv2.bitwise_and(big, _not(cv2.bitwise_or(near_solid, area)))
    if thin.any():
        lines = cv2.bitwise_or(_open(thin, np.ones((1, line_k), np.uint8)),
                               _open(thin, np.ones((line_k, 1), np.uint8)))  # fmt: skip
    else:
        lines = thin
    long_k = _px(p.long_m, px_m, line_k)
    wall_lines, lone_lines = _split_lines(lines, walls_solid, long_k)
    rest = cv2.bitwise_and(thin, _not(lines))
    rest_code = _rest_codes(rest, lone_lines, line_k, long_k, px_m, p)
    windows = _window_gaps(big, walls_solid, solid_k, thick, px_m, p)
    _compose_large(labels, _LARGE_CODES, big, rest_code, lone_lines, area, paired, near_solid, walls_solid,
                   wall_lines, windows)  # fmt: skip


def _window_gaps(big: Mask, walls_solid: Mask, solid_k: int, thick: int, px_m: float, p: InkClassParams) -> Mask:
    """The footprints of windows: gaps ``window_min_m`` to ``window_max_m`` long between two pieces of solid ink
    in line (at most ``thick`` across) that are walls (``walls_solid``, at both ends), spanned along their length
    by two or more thin lines (each over most of it). A gap between the thick ends of a bench or a cabinet is no
    window: those ends are too short to be walls. Solid here is the ink's own, without the paper filled between
    lines: a window's lines, filled between, would be solid wall; so hatched walls, solid only once closed, show
    no windows."""
    out = np.zeros_like(big)
    ink_solid = _open(big, _square(solid_k))  # not closed first: a closing would join a window's close lines
    if not ink_solid.any():
        return out
    thin = cv2.bitwise_and(big, _not(ink_solid))
    if not thin.any():
        return out
    lo, hi = _px(p.window_min_m, px_m, 2), _px(p.window_max_m, px_m, 3)
    for horizontal in (True, False):
        along, across = (cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT) if horizontal else (cv2.CC_STAT_HEIGHT,
                                                                                    cv2.CC_STAT_WIDTH)  # fmt: skip
        line = np.ones((1, hi + 2), np.uint8) if horizontal else np.ones((hi + 2, 1), np.uint8)
        gap = cv2.bitwise_and(_close(ink_solid, line), _not(ink_solid))
        if not gap.any():
            continue
        straight = _open(thin, np.ones((1, 3), np.uint8) if horizontal else np.ones((3, 1), np.uint8))
        inside = cv2.bitwise_and(straight, gap)
        if not inside.any():
            continue
        n_gaps, gaps, gap_stats = _components(gap)
        n_lines, lines, line_stats = _components(inside)
        gap_of = _group_of(lines, inside, gaps, n_lines)
        spans = line_stats[:, along] >= 0.6 * gap_stats[gap_of, along]
        spans[0] = False
        per_gap = np.bincount(gap_of[spans], minlength=n_gaps)
        glen, gwide = gap_stats[:, along], gap_stats[:, across]
        # Gap pixels beside a wall piece along the gap: about twice its width when walls close both ends.
        ends = _count_on(gaps, cv2.dilate(walls_solid, np.ones((1, 3) if horizontal else (3, 1), np.uint8)), n_gaps)
        window = (per_gap >= 2) & (glen >= lo) & (glen <= hi) & (gwide <= thick) & (ends >= 1.5 * gwide)
        window[0] = False
        if window.any():
            out = cv2.bitwise_or(out, _select(gaps, window))
    return out


def _rest_codes(rest: Mask, lone_lines: Mask, line_k: int, long_k: int, px_m: float, p: InkClassParams) -> Labels:
    """The class of each piece of thin ink that is not a straight line: a door; else a wall when at least
    ``long_k`` pixels long end to end; else a dimension (ticks, arrows, dots) when shorter than ``line_k`` and
    touching a lone line; else furniture."""
    if not rest.any():
        return np.zeros_like(rest)
    n, comp, stats = _components(rest)
    extent = np.maximum(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT])
    code = np.full(n, InkClass.FURNITURE.code, dtype=np.uint8)
    if lone_lines.any():
        touch = _count_on(comp, cv2.dilate(lone_lines, _square(3)), n) > 0
        code[touch & (extent < line_k)] = InkClass.DIMENSION.code
    code[extent >= long_k] = InkClass.WALL.code
    code[_door_arcs(comp, stats, np.ones(n, dtype=bool), px_m, p)] = InkClass.DOOR.code
    code[0] = 0
    out = np.empty(comp.shape, dtype=np.uint8)
    _take(code, comp, out)
    return out


def _paired_fill(ink: Mask, thick: int, line_k: int) -> Mask:
    """Paper between two parallel lines closer than ``thick`` pixels, at any angle: the gaps a closing by a
    disc of that diameter fills, kept where they form a band at least ``line_k`` long and at most ``thick`` wide."""
    radius = thick / 2.0
    to_ink = cv2.distanceTransform(_not(ink), cv2.DIST_L2, cv2.DIST_MASK_5)
    grown = cv2.compare(to_ink, radius, cv2.CMP_LE)
    padded = cv2.copyMakeBorder(grown, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=255)
    to_out = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_5)[1:-1, 1:-1]
    gaps = np.asarray(cv2.bitwise_and(cv2.compare(to_out, radius, cv2.CMP_GT), _not(ink)), dtype=np.uint8)  # 0/1
    if not gaps.any():
        return gaps
    n, comp, stats = _components(gaps)
    area = stats[:, cv2.CC_STAT_AREA].astype(np.float64)
    reach = np.hypot(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT])
    cand = reach >= line_k
    cand[0] = False
    if not cand.any():
        return np.zeros_like(gaps)
    # A band's width is twice the deepest distance from its edge; its length is its area over that width.
    depth = cv2.distanceTransform(gaps, cv2.DIST_L2, cv2.DIST_MASK_5)
    deepest, total = _depth_stats(comp, depth, n)
    mean_depth = total / np.maximum(area, 1.0)
    width = 2.0 * deepest
    length = area / np.maximum(width, 1.0)
    # Between two parallel lines the gap is equally wide all along: its mean depth is about half its deepest.
    even = mean_depth >= UNIFORM * deepest
    band = cand & even & (length >= line_k) & (length >= 3.0 * width)
    return _select(comp, band)


def _filled_areas(solid: Mask, thick: int) -> Mask:
    """Solid ink wider than a wall in every direction, unless it is a long band (a very thick wall)."""
    core = _open(solid, _square(thick + 2))
    if not core.any():
        return core
    _, comp, stats = _components(core)
    w = stats[:, cv2.CC_STAT_WIDTH].astype(np.float64)
    h = stats[:, cv2.CC_STAT_HEIGHT].astype(np.float64)
    a = stats[:, cv2.CC_STAT_AREA].astype(np.float64)
    # A band's width is about its area over its length; a band four times as long as wide is a wall.
    length = np.hypot(w, h)
    width = a / np.maximum(length, 1.0)
    band = length >= 4.0 * width
    keep = ~band
    keep[0] = False
    return _select(comp, keep)


def _split_lines(lines: Mask, walls_solid: Mask, long_k: int) -> tuple[Mask, Mask]:
    """Straight thin lines as walls (joined to solid walls, or to lines of the other direction in a network at
    least ``long_k`` pixels long) and lone lines."""
    if not lines.any():
        return lines, lines
    joined = cv2.bitwise_or(lines, cv2.dilate(walls_solid, _square(3)))
    n, comp, stats = _components(cv2.dilate(joined, _square(3)))
    extent = np.maximum(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT])
    has_solid = _count_on(comp, walls_solid, n) > 0
    has_h = _count_on(comp, _open(lines, np.ones((1, 3), np.uint8)), n) > 0
    has_v = _count_on(comp, _open(lines, np.ones((3, 1), np.uint8)), n) > 0
    wall = has_solid | (has_h & has_v & (extent >= long_k))
    wall[0] = False
    wall_lines = cv2.bitwise_and(_select(comp, wall), lines)
    return np.asarray(wall_lines, dtype=np.uint8), np.asarray(cv2.subtract(lines, wall_lines), dtype=np.uint8)


def _drop_short(mask: Mask, least: int) -> Mask:
    """``mask`` without its components shorter than ``least`` pixels end to end."""
    if not mask.any():
        return mask
    _, comp, stats = _components(mask)
    keep = np.maximum(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT]) >= least
    keep[0] = False
    return _select(comp, keep)


def _door_arcs(comp: Components, stats: npt.NDArray[np.int32], members: BoolArray, px_m: float,
               p: InkClassParams) -> BoolArray:  # fmt: skip
    """Which ``members`` components lie mostly on a quarter circle about a corner of their box, of door size."""
    n = len(stats)
    w = stats[:, cv2.CC_STAT_WIDTH]
    h = stats[:, cv2.CC_STAT_HEIGHT]
    lo, hi = _px(p.door_min_m, px_m, 3), _px(p.door_max_m, px_m, 4)
    r = np.maximum(w, h)
    sized = members & (r >= lo) & (r <= hi) & (np.minimum(w, h) >= 0.7 * r)
    sized[0] = False
    if not sized.any():
        return sized
    ys, xs, ids = _pixels_of(comp, sized.astype(np.uint8))
    x0 = stats[ids, cv2.CC_STAT_LEFT].astype(np.float64)
    y0 = stats[ids, cv2.CC_STAT_TOP].astype(np.float64)
    x1 = x0 + w[ids] - 1
    y1 = y0 + h[ids] - 1
    radius = r[ids].astype(np.float64) - 1.0
    best = np.zeros(n, dtype=np.float64)
    for cx, cy in ((x0, y0), (x1, y0), (x0, y1), (x1, y1)):
        d = np.hypot(xs - cx, ys - cy)
        on_arc = np.abs(d - radius) <= np.maximum(1.5, 0.12 * radius)
        share = np.bincount(ids, weights=on_arc, minlength=n) / np.maximum(np.bincount(ids, minlength=n), 1)
        best = np.maximum(best, share)
    return sized & (best >= 0.5)


def _label_small(comp: Components, stats: npt.NDArray[np.int32], small: BoolArray, labels: Labels, px_m: float,
                 p: InkClassParams) -> None:  # fmt: skip
    """Columns, dashes, text and furniture among the small shapes."""
    if not small.any():
        return
    n = len(stats)
    w = stats[:, cv2.CC_STAT_WIDTH]
    h = stats[:, cv2.CC_STAT_HEIGHT]
    area = stats[:, cv2.CC_STAT_AREA]
    solid_k = _px(p.solid_m, px_m, 3)
    thick = _px(p.max_wall_thickness_m, px_m, 2)
    lo, hi = np.minimum(w, h), np.maximum(w, h)
    # Text: small shapes up to text height with another such shape beside them in a row.
    letter = small & (h <= _px(p.text_height_m, px_m, 2))
    text = _in_rows(comp, letter, np.ones((1, max(3, _px(p.text_height_m / 2, px_m))), np.uint8), 2)
    # Dashes: short, thin and straight; a row of three or more along their direction is a dashed line.
    thin_px = max(2, _px(0.05, px_m, 2))
    dash = small & (lo <= thin_px) & (hi >= 3 * lo) & (hi >= 3)
    dashed = np.zeros(n, dtype=bool)
    gap = _px(p.dash_gap_m, px_m, 2)
    for members, kernel in ((dash & (w > h), np.ones((1, gap + 1), np.uint8)),
                            (dash & (h > w), np.ones((gap + 1, 1), np.uint8))):  # fmt: skip
        if members.any():
            dashed |= _in_rows(comp, members, kernel, 3)
    text &= ~dashed
    text |= letter & ~dashed & (w >= 2 * h) & (lo > thin_px)  # a word whose letters touch
    # Columns: mostly solid, about as wide as long, no wider than a thick wall, alone.
    solid = _open(_close(_select(comp, small), _square(3)), _square(solid_k))
    solid_px = _count_on(comp, solid, n)
    column = small & ~text & ~dashed & (solid_px >= 0.6 * area) & (hi <= 1.25 * thick) & (lo >= 0.6 * hi)
    column &= lo >= solid_k
    specks = small & (hi <= max(2, _px(0.1, px_m)))
    rest = small & ~text & ~dashed & ~column & ~specks
    code = np.zeros(n, dtype=np.uint8)
    code[small] = InkClass.FURNITURE.code
    code[specks | text] = InkClass.TEXT.code
    code[dashed] = InkClass.DASHED.code
    code[column] = InkClass.COLUMN.code
    code[_door_arcs(comp, stats, rest, px_m, p)] = InkClass.DOOR.code
    code[0] = 0
    _paint(labels, comp, code)


def _in_rows(comp: Components, members: BoolArray, kernel: Mask, least: int) -> BoolArray:
    """Which ``members`` components lie in a row of at least ``least`` of them joined by dilating by ``kernel``."""
    mask = _select(comp, members)
    n_rows, rows = cv2.connectedComponentsWithAlgorithm(cv2.dilate(mask, kernel), 8, cv2.CV_32S, cv2.CCL_GRANA)
    # A component lies whole inside one dilated row: any of its pixels names that row.
    row_of = _group_of(comp, mask, rows, len(members))
    per_row = np.bincount(row_of[members], minlength=n_rows)
    out = np.zeros(len(members), dtype=bool)
    out[members] = per_row[row_of[members]] >= least
    return out & members
