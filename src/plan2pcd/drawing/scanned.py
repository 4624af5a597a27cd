"""Drawings as they come from a scanner: uneven paper light, a sheet turned by a degree or two, a frame around
the sheet and a title block in it.

Pure numpy/OpenCV: grey or mask in, numbers out. :func:`flatten_light` evens out the paper before
binarization; :func:`estimate_skew` finds the angle by which the walls are turned off the image axes;
:func:`find_sheet_layout` finds the sheet's frame and title block, which the build offers as ``--crop`` and
``--ignore``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from plan2pcd.errors import ParameterError

Grey = npt.NDArray[np.uint8]
Mask = npt.NDArray[np.uint8]
Rect = tuple[int, int, int, int]

MIN_SKEW_DEG = 0.1  # smaller estimates are within the method's error: the sheet is square
MAX_SKEW_DEG = 5.0
# How much sharper the best angle's profiles must be than the axes' to count as a skew. Measured on real plans:
# a phone photo of a hand-drawn plan turned by 0.9 degrees, 1.12; square estate-agent and CAD plans gave
# spurious peaks of 1.00 to 1.04 (thick walls and text blur the profiles); the synthetic sheet turned 1.2 degrees, 4.0.
SHARPER = 1.05  # a sheet fed into a scanner by hand; more is a drawing drawn at an angle, not a skew


def flatten_light(grey: Grey, window_px: int) -> Grey:
    """The drawing with its paper made evenly white: each pixel divided by the paper's brightness around it.

    The paper's brightness is the brightest value within ``window_px`` (a grey closing, at a quarter of the
    resolution, then smoothed): ink darker than its paper stays dark, while shadows near the binding, a
    gradient of the scanner's lamp and light show-through from the back of the sheet come out near white.
    ``window_px`` must be wider than the widest solid ink (filled walls), or that ink is taken for paper.
    """
    if window_px < 3:
        raise ParameterError(f"expected a light window of at least 3 px, got {window_px}")
    h, w = grey.shape
    f = 4 if min(h, w) >= 64 else 1
    small = cv2.resize(grey, (max(1, w // f), max(1, h // f)), interpolation=cv2.INTER_AREA)
    k = max(3, (window_px // f) | 1)
    paper = cv2.dilate(small, cv2.getStructuringElement(cv2.MORPH_RECT, (k, k)))
    paper = cv2.blur(paper, (k, k))
    paper = cv2.resize(paper, (w, h), interpolation=cv2.INTER_LINEAR)
    out = grey.astype(np.float32) * 255.0 / np.maximum(paper.astype(np.float32), 1.0)
    return np.asarray(np.clip(out + 0.5, 0, 255), dtype=np.uint8)


def estimate_skew(mask: Mask, max_deg: float = MAX_SKEW_DEG, max_side_px: int = 1500) -> float:
    """The angle (degrees, anticlockwise as the image is seen) by which the ink's long straight lines are
    turned off the image axes, within ``max_deg``; 0 when no angle is clearly (``SHARPER``) better than the
    axes. Angles under ``MIN_SKEW_DEG`` are the error of the method (a square drawing gives a few hundredths).

    Projection profiles: the ink, turned by each candidate angle, is counted along rows and along columns;
    walls parallel to the axes give the sharpest profiles (the largest sum of squared counts). Coarse steps of
    0.25 degrees, then 0.01 degrees around the best. Runs on the ink reduced to ``max_side_px``.
    """
    h, w = mask.shape
    f = max(1.0, max(h, w) / max_side_px)
    small = cv2.resize(mask, (max(1, round(w / f)), max(1, round(h / f))), interpolation=cv2.INTER_AREA)
    ys, xs = np.nonzero(small > max(int(mask.max()) // 4, 0))  # ink as 1 or 255, a quarter of a cell or more
    if len(xs) < 50:
        return 0.0
    if len(xs) > 400_000:  # enough for the profile: a fixed subset keeps the result deterministic
        pick = np.random.default_rng(0).choice(len(xs), 400_000, replace=False)
        xs, ys = xs[pick], ys[pick]
    x = xs - xs.mean()
    y = ys - ys.mean()

    def sharpness(deg: float) -> float:
        a = math.radians(deg)
        c, s = math.cos(a), math.sin(a)
        score = 0.0
        for u in (x * c + y * s, -x * s + y * c):  # the ink turned back by deg: columns, then rows
            counts = np.bincount(np.floor(u - u.min()).astype(np.int64))
            score += float(np.dot(counts, counts))
        return score

    coarse = np.arange(-max_deg, max_deg + 1e-9, 0.25)
    best = float(coarse[int(np.argmax([sharpness(float(d)) for d in coarse]))])
    fine = np.arange(best - 0.25, best + 0.25 + 1e-9, 0.01)
    scores = [sharpness(float(d)) for d in fine]
    best = float(fine[int(np.argmax(scores))])
    if max(scores) < SHARPER * sharpness(0.0):  # no angle clearly sharper than the axes: the sheet is square
        return 0.0
    return round(-best, 2) + 0.0  # the ink was turned by -best (y down: a turn on screen has the other sign)


@dataclass(frozen=True)
class SheetLayout:
    """The frame drawn around the sheet (its inside, as a crop) and the title block inside it, in pixels
    ``(x0, y0, x1, y1)``; None where the drawing has none."""

    frame_inside: Rect | None
    title_block: Rect | None


def _lines(mask: Mask, horizontal: bool, min_len: int) -> list[Rect]:
    """Bounding boxes of the straight ink lines at least ``min_len`` long, along x or y: the runs of ink at
    least that long (what an opening with a ``min_len`` line does, at a fraction of its time), joined."""
    m = mask > 0 if horizontal else (mask > 0).T
    edges = np.diff(np.pad(m, ((0, 0), (1, 1))).view(np.int8), axis=1)
    rows, starts = np.nonzero(edges == 1)
    _, ends = np.nonzero(edges == -1)  # row by row, in order: the k-th end closes the k-th start
    keep = ends - starts >= min_len
    marks = np.zeros((m.shape[0], m.shape[1] + 1), dtype=np.int32)
    np.add.at(marks, (rows[keep], starts[keep]), 1)
    np.add.at(marks, (rows[keep], ends[keep]), -1)
    runs = np.asarray((np.cumsum(marks, axis=1)[:, :-1] > 0) * 255, dtype=np.uint8)
    lines = runs if horizontal else np.ascontiguousarray(runs.T)
    n, _, stats, _ = cv2.connectedComponentsWithStats(lines, connectivity=8)
    return [(int(x), int(y), int(x + bw), int(y + bh)) for x, y, bw, bh, _ in stats[1:n]]


def find_sheet_layout(mask: Mask, skew_deg: float = 0.0, max_side_px: int = 1500) -> SheetLayout:
    """The sheet's frame and title block (see :func:`_layout`), on a sheet turned by ``skew_deg`` (as
    :func:`estimate_skew` gives it): found on the ink reduced to ``max_side_px`` and turned straight, and
    given back in the drawing's own pixels: the title block as a box that holds all of it, the frame's inside
    as a box inside it."""
    h, w = mask.shape
    f = max(1.0, max(h, w) / max_side_px)
    sw, sh = max(1, round(w / f)), max(1, round(h / f))
    reduced = mask if f == 1.0 else cv2.resize(mask, (sw, sh), interpolation=cv2.INTER_AREA)
    small = np.asarray((reduced > 0) * 255, dtype=np.uint8)  # ink as 1 or 255: any ink in a cell
    fx, fy = w / sw, h / sh
    centre = (sw / 2.0, sh / 2.0)
    turn = abs(skew_deg) >= MIN_SKEW_DEG
    if turn:
        small = cv2.warpAffine(small, cv2.getRotationMatrix2D(centre, -skew_deg, 1.0), (sw, sh),
                               flags=cv2.INTER_NEAREST)  # fmt: skip
    found = _layout(small)
    back = cv2.getRotationMatrix2D(centre, skew_deg if turn else 0.0, 1.0)

    def corners(r: Rect) -> npt.NDArray[np.float64]:
        pts = np.array([[r[0], r[1], 1], [r[2], r[1], 1], [r[2], r[3], 1], [r[0], r[3], 1]], dtype=np.float64)
        return np.asarray(pts @ back.T * [fx, fy], dtype=np.float64)

    def around(r: Rect) -> Rect:
        c = corners(r)
        pad = 3 * np.array([fx, fy])  # three reduced pixels out: the block's own border lines included
        x0, y0 = np.floor(c.min(axis=0) - pad)
        x1, y1 = np.ceil(c.max(axis=0) + pad)
        return (max(0, int(x0)), max(0, int(y0)), min(w, int(x1)), min(h, int(y1)))

    def inside(r: Rect) -> Rect:
        xs, ys = np.sort(corners(r)[:, 0]), np.sort(corners(r)[:, 1])  # the inner two of each
        # Three reduced pixels in from the frame line's inner edge: clear of its blur and of JPEG ringing.
        return (math.ceil(xs[1] + 3 * fx), math.ceil(ys[1] + 3 * fy), math.floor(xs[2] - 3 * fx),
                math.floor(ys[2] - 3 * fy))  # fmt: skip

    return SheetLayout(inside(found.frame_inside) if found.frame_inside else None,
                       around(found.title_block) if found.title_block else None)  # fmt: skip


def _layout(mask: Mask) -> SheetLayout:
    """The sheet's frame: long lines (70 % of the sheet's side) near each of its four edges (within 15 %), the
    inside between them. The title block: a corner of the frame cut off by a horizontal and a vertical line
    that meet (the block holding 0.5 to 25 % of the inside), filled with many small marks (words and numbers).
    Only the bottom-right, bottom-left and top-right corners are looked at, where sheets put their blocks."""
    h, w = mask.shape
    horiz = _lines(mask, True, max(20, int(0.7 * w)))
    vert = _lines(mask, False, max(20, int(0.7 * h)))
    top = [b for b in horiz if b[3] <= 0.15 * h]
    bottom = [b for b in horiz if b[1] >= 0.85 * h]
    left = [b for b in vert if b[2] <= 0.15 * w]
    right = [b for b in vert if b[0] >= 0.85 * w]
    frame = None
    if top and bottom and left and right:  # the innermost line on each side
        frame = (max(b[2] for b in left), max(b[3] for b in top), min(b[0] for b in right),
                 min(b[1] for b in bottom))  # fmt: skip
    fx0, fy0, fx1, fy1 = frame if frame is not None else (0, 0, w, h)
    fw, fh = fx1 - fx0, fy1 - fy0
    tol = max(3, round(0.01 * max(w, h)))
    hs = [b for b in _lines(mask, True, max(10, int(0.1 * fw))) if fy0 + tol < b[1] and b[3] < fy1 - tol]
    vs = [b for b in _lines(mask, False, max(10, int(0.05 * fh))) if fx0 + tol < b[0] and b[2] < fx1 - tol]
    best: Rect | None = None
    for hb in hs:
        for vb in vs:
            y, x = (hb[1] + hb[3]) // 2, (vb[0] + vb[2]) // 2
            meets = hb[0] - tol <= x <= hb[2] + tol and vb[1] - tol <= y <= vb[3] + tol
            if not meets:
                continue
            to_right = hb[2] >= fx1 - tol and hb[0] >= x - tol
            to_left = hb[0] <= fx0 + tol and hb[2] <= x + tol
            down = vb[3] >= fy1 - tol and vb[1] >= y - tol
            up = vb[1] <= fy0 + tol and vb[3] <= y + tol
            if down and to_right:
                block = (x, y, fx1, fy1)
            elif down and to_left:
                block = (fx0, y, x, fy1)
            elif up and to_right:
                block = (x, fy0, fx1, y)
            else:
                continue
            area = (block[2] - block[0]) * (block[3] - block[1])
            if not 0.005 * fw * fh <= area <= 0.25 * fw * fh or not _has_text(mask, block, tol):
                continue
            if best is None or area > (best[2] - best[0]) * (best[3] - best[1]):
                best = block
    return SheetLayout(frame, best)


def _has_text(mask: Mask, block: Rect, margin: int) -> bool:
    """Many (10 or more) separate marks, each small against the block: words and numbers."""
    x0, y0, x1, y1 = block
    inner = mask[y0 + margin : y1 - margin, x0 + margin : x1 - margin]
    if inner.size == 0:
        return False
    n, _, stats, _ = cv2.connectedComponentsWithStats(inner, connectivity=8)
    small = (stats[1:n, cv2.CC_STAT_WIDTH] < 0.2 * (x1 - x0)) & (stats[1:n, cv2.CC_STAT_HEIGHT] < 0.3 * (y1 - y0))
    return int(small.sum()) >= 10
