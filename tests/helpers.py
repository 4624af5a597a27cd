"""Synthetic drawings with known walls, and geometry checks, for the tests."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

Rect = tuple[float, float, float, float]  # x0, y0, x1, y1 in metres (map frame, y up)
RectPx = tuple[int, int, int, int]  # u0, v0, u1, v1 in pixels
LinePx = tuple[tuple[int, int], tuple[int, int], int]  # (u, v) start, (u, v) end, thickness in pixels


def draw_walls(
    path: Path, size_px: tuple[int, int], rects_px: list[RectPx], lines_px: Sequence[LinePx] = ()
) -> np.ndarray:
    """A white drawing with black filled rectangles (u0, v0, u1, v1; end exclusive) and 1 px lines."""
    w, h = size_px
    img = np.full((h, w), 255, dtype=np.uint8)
    for u0, v0, u1, v1 in rects_px:
        img[v0:v1, u0:u1] = 0
    for (a, b), (c, d), t in lines_px:
        cv2.line(img, (a, b), (c, d), 0, t, cv2.LINE_8)
    assert cv2.imwrite(str(path), img)
    return img


def rects_px_to_m(rects_px: Sequence[RectPx], mpp: float, height_px: int) -> list[Rect]:
    """Pixel rectangles as metre rectangles with the default origin (bottom-left image corner)."""
    return [(u0 * mpp, (height_px - v1) * mpp, u1 * mpp, (height_px - v0) * mpp) for u0, v0, u1, v1 in rects_px]


def distance_to_rects(xy: np.ndarray, rects: list[Rect]) -> np.ndarray:
    """Distance of each point to the nearest rectangle (0 inside one)."""
    best = np.full(len(xy), np.inf)
    for x0, y0, x1, y1 in rects:
        dx = np.maximum.reduce([x0 - xy[:, 0], np.zeros(len(xy)), xy[:, 0] - x1])
        dy = np.maximum.reduce([y0 - xy[:, 1], np.zeros(len(xy)), xy[:, 1] - y1])
        best = np.minimum(best, np.hypot(dx, dy))
    return best


def distance_to_rect_faces(xy: np.ndarray, rects: list[Rect]) -> np.ndarray:
    """Distance of each point to the nearest rectangle boundary (the wall surfaces)."""
    best = np.full(len(xy), np.inf)
    for x0, y0, x1, y1 in rects:
        outside = distance_to_rects(xy, [(x0, y0, x1, y1)])
        inside = np.minimum.reduce([xy[:, 0] - x0, x1 - xy[:, 0], xy[:, 1] - y0, y1 - xy[:, 1]])
        d = np.where(outside > 0, outside, np.maximum(inside, 0))
        best = np.minimum(best, d)
    return best


def max_gap_along(xy: np.ndarray, p: tuple[float, float], q: tuple[float, float], band: float) -> float:
    """Largest spacing between consecutive points along the segment p-q, of the points within ``band`` of it."""
    p_, q_ = np.asarray(p), np.asarray(q)
    axis = (q_ - p_) / np.linalg.norm(q_ - p_)
    rel = xy - p_
    t = rel @ axis
    off = np.abs(rel @ np.array([-axis[1], axis[0]]))
    sel = np.sort(t[(off <= band) & (t >= 0) & (t <= np.linalg.norm(q_ - p_))])
    assert len(sel) > 2
    return float(np.diff(sel).max())
