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
4. **Thin ink** of the large shapes: straight horizontal and vertical lines at least ``line_m`` long that join
   solid walls, or other lines at an angle to them, are walls; a line standing alone is a dimension or grid line;
   a curve about a hinge point of door size is a door; the rest is furniture.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, replace

import cv2
import numpy as np
import numpy.typing as npt

from plan2pcd.errors import ParameterError
from plan2pcd.modes import WALL_CLASSES, InkClass

Mask = npt.NDArray[np.uint8]
Labels = npt.NDArray[np.uint8]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

UNIFORM = 0.4  # a gap is a band between two lines when its mean depth is this share of its deepest
_PAIRED = 127  # work label of the paper filled between the lines of a double-line wall (a wall on the ink's behalf)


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

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (isinstance(value, float | int) and math.isfinite(value) and value > 0):
                raise ParameterError(f"{name} must be a positive number of metres, got {value!r}")
        if self.door_min_m >= self.door_max_m:
            raise ParameterError(f"door_min_m ({self.door_min_m}) must be below door_max_m ({self.door_max_m})")


@dataclass(frozen=True)
class InkClasses:
    """A label image of ink classes over the drawing, and how many pixels each class holds.

    ``labels`` holds :attr:`InkClass.code` values (0 = paper); wall pixels include the paper filled between the
    lines of double-line walls (``paired_fill_px`` of them). ``work_px`` is the reduction the shapes were judged
    at (pixels of the drawing per pixel of the work image).
    """

    labels: Labels
    counts: dict[InkClass, int]
    paired_fill_px: int
    work_px: int

    def mask(self, classes: Iterable[InkClass] = WALL_CLASSES) -> Mask:
        """``(H, W)`` uint8 mask, 1 where a pixel is of one of ``classes``."""
        codes = sorted({c.code for c in classes})
        if not codes:
            return np.zeros_like(self.labels)
        lut = np.zeros(256, dtype=np.uint8)
        lut[codes] = 1
        return np.asarray(cv2.LUT(self.labels, lut), dtype=np.uint8)

    def counts_by_name(self) -> dict[str, int]:
        """Pixel counts keyed by class name, every class listed (for reports)."""
        return {c.value: self.counts.get(c, 0) for c in InkClass}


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
    work = _reduce(ink, factor)
    work_labels = _classify_work(work, metres_per_pixel * factor, params)
    labels, hist = _restore(work_labels, ink, factor)
    counts = {c: int(hist[128 + c.code]) for c in InkClass if hist[128 + c.code]}
    paired = int(hist[_PAIRED])
    walls = counts.get(InkClass.WALL, 0) + int(hist[128 + _PAIRED]) + paired
    if walls:
        counts[InkClass.WALL] = walls
    return InkClasses(labels, counts, paired, factor)


# --- resolution -------------------------------------------------------------------------------------------------


def _reduce(ink: Mask, factor: int) -> Mask:
    """The mask at 1/``factor`` of its size: a cell is ink when any of its pixels is."""
    if factor == 1:
        return np.ascontiguousarray((ink > 0).astype(np.uint8))
    h, w = ink.shape
    hh, ww = -(-h // factor), -(-w // factor)
    padded = cv2.copyMakeBorder(ink, 0, hh * factor - h, 0, ww * factor - w, cv2.BORDER_CONSTANT, value=0)
    # INTER_AREA at an integer factor averages each cell; any ink makes the average above zero.
    small = cv2.resize(cv2.multiply(padded, 255), (ww, hh), interpolation=cv2.INTER_AREA)
    return np.asarray(small > 0, dtype=np.uint8)


def _restore(work_labels: Labels, ink: Mask, factor: int) -> tuple[Labels, npt.NDArray[np.float32]]:
    """Work labels on the full drawing: on its ink, and on the paper filled between double lines; and the
    histogram of (label + 128 * ink) over the drawing. Three passes over the full image, all in OpenCV."""
    h, w = ink.shape
    if factor == 1:
        full = work_labels
    else:
        big = cv2.resize(work_labels, (work_labels.shape[1] * factor, work_labels.shape[0] * factor),
                         interpolation=cv2.INTER_NEAREST)  # fmt: skip
        full = big[:h, :w]
    both = cv2.scaleAdd(ink, 128.0, full)  # ink is 0 or 1
    hist = cv2.calcHist([both], [0], None, [256], [0, 256]).ravel()
    return np.asarray(cv2.LUT(both, _RESTORE_LUT), dtype=np.uint8), hist


def _restore_lut() -> npt.NDArray[np.uint8]:
    lut = np.zeros(256, dtype=np.uint8)
    codes = np.arange(128)
    lut[128 + codes] = np.where(codes == _PAIRED, InkClass.WALL.code, codes)  # on ink: its class
    lut[_PAIRED] = InkClass.WALL.code  # paper between double lines: wall
    return lut


_RESTORE_LUT = _restore_lut()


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
    _, comp, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8, ltype=cv2.CV_32S)
    extent = np.maximum(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT])
    small = extent < _px(p.small_m, px_m, 2)
    small[0] = False
    large = ~small
    large[0] = False
    big = np.asarray(large[comp], dtype=np.uint8)
    _label_large(big, labels, px_m, p)
    _label_small(m, comp, stats, small, labels, px_m, p)
    return labels


def _label_large(big: Mask, labels: Labels, px_m: float, p: InkClassParams) -> None:
    """Walls, filled areas, lines, doors and furniture among the large shapes."""
    thick = _px(p.max_wall_thickness_m, px_m, 2)
    solid_k = _px(p.solid_m, px_m, 3)
    line_k = _px(p.line_m, px_m, 2 * solid_k)
    paired = _paired_fill(big, thick, line_k)
    filled = cv2.bitwise_or(big, paired)
    solid = _open(_close(filled, _square(3)), _square(solid_k))
    area = _filled_areas(solid, thick)
    walls_solid = _drop_short(cv2.bitwise_and(solid, cv2.bitwise_not(cv2.multiply(area, 255))),
                              _px(p.small_m, px_m, 2))  # fmt: skip
    near_solid = cv2.dilate(walls_solid, _square(3))
    thin = cv2.bitwise_and(big, cv2.bitwise_not(cv2.multiply(cv2.bitwise_or(near_solid, area), 255)))
    lines = cv2.bitwise_or(_open(thin, np.ones((1, line_k), np.uint8)), _open(thin, np.ones((line_k, 1), np.uint8)))
    long_k = _px(p.long_m, px_m, line_k)
    wall_lines, lone_lines = _split_lines(lines, walls_solid, long_k)
    rest = cv2.bitwise_and(thin, cv2.bitwise_not(cv2.multiply(lines, 255)))
    doors = _door_arcs(rest, px_m, p)
    long_rest = _long_pieces(rest, long_k)
    labels[rest > 0] = InkClass.FURNITURE.code
    labels[_touching(rest, lone_lines, line_k) > 0] = InkClass.DIMENSION.code  # ticks, arrows, dots
    labels[long_rest > 0] = InkClass.WALL.code
    labels[doors > 0] = InkClass.DOOR.code
    labels[lone_lines > 0] = InkClass.DIMENSION.code
    labels[(area > 0) & (big > 0)] = InkClass.FILL.code
    labels[paired > 0] = _PAIRED
    labels[(near_solid > 0) & (big > 0)] = InkClass.WALL.code
    labels[walls_solid > 0] = InkClass.WALL.code
    labels[(walls_solid > 0) & (big == 0)] = _PAIRED
    labels[wall_lines > 0] = InkClass.WALL.code


def _paired_fill(ink: Mask, thick: int, line_k: int) -> Mask:
    """Paper between two parallel lines closer than ``thick`` pixels, at any angle: the gaps a closing by a
    disc of that diameter fills, kept where they form a band at least ``line_k`` long and at most ``thick`` wide."""
    radius = thick / 2.0
    to_ink = cv2.distanceTransform(cv2.bitwise_not(cv2.multiply(ink, 255)), cv2.DIST_L2, cv2.DIST_MASK_5)
    grown = cv2.compare(to_ink, radius, cv2.CMP_LE)
    padded = cv2.copyMakeBorder(grown, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=255)
    to_out = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_5)[1:-1, 1:-1]
    gaps = np.asarray((to_out > radius) & (ink == 0), dtype=np.uint8)
    if not gaps.any():
        return gaps
    n, comp, stats, _ = cv2.connectedComponentsWithStats(gaps, connectivity=8, ltype=cv2.CV_32S)
    area = stats[:, cv2.CC_STAT_AREA].astype(np.float64)
    reach = np.hypot(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT])
    cand = reach >= line_k
    cand[0] = False
    if not cand.any():
        return np.zeros_like(gaps)
    # A band's width is twice the deepest distance from its edge; its length is its area over that width.
    depth = cv2.distanceTransform(gaps, cv2.DIST_L2, cv2.DIST_MASK_5)
    ids = comp[gaps > 0]
    d = depth[gaps > 0].astype(np.float64)
    deepest = np.zeros(n, dtype=np.float64)
    np.maximum.at(deepest, ids, d)
    mean_depth = np.bincount(ids, weights=d, minlength=n) / np.maximum(area, 1.0)
    width = 2.0 * deepest
    length = area / np.maximum(width, 1.0)
    # Between two parallel lines the gap is equally wide all along: its mean depth is about half its deepest.
    even = mean_depth >= UNIFORM * deepest
    band = cand & even & (length >= line_k) & (length >= 3.0 * width)
    return np.asarray(band[comp], dtype=np.uint8)


def _filled_areas(solid: Mask, thick: int) -> Mask:
    """Solid ink wider than a wall in every direction, unless it is a long band (a very thick wall)."""
    core = _open(solid, _square(thick + 2))
    if not core.any():
        return core
    _, comp, stats, _ = cv2.connectedComponentsWithStats(core, connectivity=8, ltype=cv2.CV_32S)
    w = stats[:, cv2.CC_STAT_WIDTH].astype(np.float64)
    h = stats[:, cv2.CC_STAT_HEIGHT].astype(np.float64)
    a = stats[:, cv2.CC_STAT_AREA].astype(np.float64)
    # A band's width is about its area over its length; a band four times as long as wide is a wall.
    length = np.hypot(w, h)
    width = a / np.maximum(length, 1.0)
    band = length >= 4.0 * width
    keep = ~band
    keep[0] = False
    return np.asarray(keep[comp], dtype=np.uint8)


def _split_lines(lines: Mask, walls_solid: Mask, long_k: int) -> tuple[Mask, Mask]:
    """Straight thin lines as walls (joined to solid walls, or to lines of the other direction in a network at
    least ``long_k`` pixels long) and lone lines."""
    if not lines.any():
        return lines, lines
    joined = cv2.bitwise_or(lines, cv2.dilate(walls_solid, _square(3)))
    n, comp, stats, _ = cv2.connectedComponentsWithStats(cv2.dilate(joined, _square(3)), connectivity=8,
                                                         ltype=cv2.CV_32S)  # fmt: skip
    extent = np.maximum(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT])
    has_solid = np.zeros(n, dtype=bool)
    has_solid[np.unique(comp[walls_solid > 0])] = True
    horizontal = _open(lines, np.ones((1, 3), np.uint8))
    vertical = _open(lines, np.ones((3, 1), np.uint8))
    has_h = np.zeros(n, dtype=bool)
    has_h[np.unique(comp[horizontal > 0])] = True
    has_v = np.zeros(n, dtype=bool)
    has_v[np.unique(comp[vertical > 0])] = True
    wall = has_solid | (has_h & has_v & (extent >= long_k))
    wall[0] = False
    on_wall = wall[comp] & (lines > 0)
    wall_lines = np.asarray(on_wall, dtype=np.uint8)
    return wall_lines, np.asarray((lines > 0) & ~on_wall, dtype=np.uint8)


def _drop_short(mask: Mask, least: int) -> Mask:
    """``mask`` without its components shorter than ``least`` pixels end to end."""
    if not mask.any():
        return mask
    _, comp, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8, ltype=cv2.CV_32S)
    keep = np.maximum(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT]) >= least
    keep[0] = False
    return np.asarray(keep[comp], dtype=np.uint8)


def _touching(pieces: Mask, other: Mask, shorter_than: int) -> Mask:
    """The components of ``pieces`` shorter than ``shorter_than`` pixels that touch ``other``."""
    if not pieces.any() or not other.any():
        return np.zeros_like(pieces)
    n, comp, stats, _ = cv2.connectedComponentsWithStats(pieces, connectivity=8, ltype=cv2.CV_32S)
    touch = np.zeros(n, dtype=bool)
    touch[np.unique(comp[cv2.dilate(other, _square(3)) > 0])] = True
    touch &= np.maximum(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT]) < shorter_than
    touch[0] = False
    return np.asarray(touch[comp], dtype=np.uint8)


def _long_pieces(rest: Mask, long_k: int) -> Mask:
    """Pieces of thin ink at least ``long_k`` pixels long end to end."""
    _, comp, stats, _ = cv2.connectedComponentsWithStats(rest, connectivity=8, ltype=cv2.CV_32S)
    long = np.maximum(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT]) >= long_k
    long[0] = False
    return np.asarray(long[comp], dtype=np.uint8)


def _door_arcs(rest: Mask, px_m: float, p: InkClassParams) -> Mask:
    """Pieces of thin ink that lie mostly on a quarter circle about a corner of their box, of door size."""
    if not rest.any():
        return np.zeros_like(rest)
    n, comp, stats, _ = cv2.connectedComponentsWithStats(rest, connectivity=8, ltype=cv2.CV_32S)
    w = stats[:, cv2.CC_STAT_WIDTH]
    h = stats[:, cv2.CC_STAT_HEIGHT]
    lo, hi = _px(p.door_min_m, px_m, 3), _px(p.door_max_m, px_m, 4)
    r = np.maximum(w, h)
    sized = (r >= lo) & (r <= hi) & (np.minimum(w, h) >= 0.7 * r)
    sized[0] = False
    if not sized.any():
        return np.zeros_like(rest)
    ys, xs = np.nonzero(sized[comp])
    ids = comp[ys, xs]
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
    door = sized & (best >= 0.5)
    return np.asarray(door[comp], dtype=np.uint8)


def _label_small(m: Mask, comp: npt.NDArray[np.int32], stats: npt.NDArray[np.int32], small: BoolArray,
                 labels: Labels, px_m: float, p: InkClassParams) -> None:  # fmt: skip
    """Columns, dashes, text and furniture among the small shapes."""
    if not small.any():
        return
    n = len(stats)
    w = stats[:, cv2.CC_STAT_WIDTH]
    h = stats[:, cv2.CC_STAT_HEIGHT]
    area = stats[:, cv2.CC_STAT_AREA]
    solid_k = _px(p.solid_m, px_m, 3)
    thick = _px(p.max_wall_thickness_m, px_m, 2)
    small_mask = np.asarray(small[comp], dtype=np.uint8)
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
    solid = _open(_close(small_mask, _square(3)), _square(solid_k))
    solid_px = np.bincount(comp[solid > 0], minlength=n)
    column = small & ~text & ~dashed & (solid_px >= 0.6 * area) & (hi <= 1.25 * thick) & (lo >= 0.6 * hi)
    column &= lo >= solid_k
    specks = small & (hi <= max(2, _px(0.1, px_m)))
    rest = small & ~text & ~dashed & ~column & ~specks
    doors = _door_arcs(np.asarray(rest[comp], dtype=np.uint8), px_m, p)
    code = np.zeros(n, dtype=np.uint8)
    code[small] = InkClass.FURNITURE.code
    code[specks | text] = InkClass.TEXT.code
    code[dashed] = InkClass.DASHED.code
    code[column] = InkClass.COLUMN.code
    code[0] = 0
    sel = small_mask > 0
    labels[sel] = code[comp[sel]]
    labels[doors > 0] = InkClass.DOOR.code


def _in_rows(comp: npt.NDArray[np.int32], members: BoolArray, kernel: Mask, least: int) -> BoolArray:
    """Which ``members`` components lie in a row of at least ``least`` of them joined by dilating by ``kernel``."""
    mask = np.asarray(members[comp], dtype=np.uint8)
    n_rows, rows = cv2.connectedComponents(cv2.dilate(mask, kernel), connectivity=8, ltype=cv2.CV_32S)
    sel = mask > 0
    # A component lies whole inside one dilated row: any of its pixels names that row.
    row_of = np.zeros(len(members), dtype=np.int64)
    row_of[comp[sel]] = rows[sel]
    per_row = np.bincount(row_of[members], minlength=n_rows)
    out = np.zeros(len(members), dtype=bool)
    out[members] = per_row[row_of[members]] >= least
    return out & members
