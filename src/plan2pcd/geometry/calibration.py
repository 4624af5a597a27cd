"""Scale and placement: from drawing pixels to map metres.

Map frame: x to the right, y up, z up, metres. Pixel frame: u to the right, v down, pixel (col, row) centred at
(col + 0.5, row + 0.5). A pixel position ``(u, v)`` goes to the map as
``R(rotate) @ ((u - u0) * s, (v0 - v) * s)``, where ``(u0, v0)`` is the origin pixel and ``s`` the metres per
pixel.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from plan2pcd.errors import ParameterError

FloatArray = npt.NDArray[np.float64]
METRES_PER_INCH = 0.0254


@dataclass(frozen=True)
class PairMeasurement:
    """Two pixel positions on the drawing and the true distance between them, in metres."""

    p1_px: tuple[float, float]
    p2_px: tuple[float, float]
    length_m: float

    @property
    def pixels(self) -> float:
        return math.dist(self.p1_px, self.p2_px)


@dataclass(frozen=True)
class PairResidual:
    """How far one pair disagrees with the fitted scale: ``scaled_m - length_m``."""

    length_m: float
    pixels: float
    scaled_m: float
    residual_m: float


@dataclass(frozen=True)
class ScaleResult:
    """Metres per pixel, how it was found, and the residual of each pair measurement (if any)."""

    metres_per_pixel: float
    source: str
    residuals: list[PairResidual] = field(default_factory=list)


def scale_from_dpi(dpi: float, drawing_scale: float) -> ScaleResult:
    """A 1:``drawing_scale`` drawing scanned at ``dpi`` dots per inch."""
    if not dpi > 0 or not drawing_scale > 0:
        raise ParameterError(f"dpi and drawing scale must be positive, got dpi={dpi}, scale=1:{drawing_scale}")
    return ScaleResult(METRES_PER_INCH / dpi * drawing_scale, f"{dpi:g} dpi at 1:{drawing_scale:g}")


def scale_from_pairs(pairs: Sequence[PairMeasurement], image_size: tuple[int, int]) -> ScaleResult:
    """Least-squares metres per pixel from pair measurements: minimises sum((s * d_i - L_i)^2).

    ``image_size`` is (width, height) in pixels; every point must lie in the image.
    """
    if not pairs:
        raise ParameterError("scale from pairs needs at least one pair")
    w, h = image_size
    for i, p in enumerate(pairs, 1):
        for pt in (p.p1_px, p.p2_px):
            if not (0 <= pt[0] <= w and 0 <= pt[1] <= h):
                raise ParameterError(f"pair {i}: point ({pt[0]:g}, {pt[1]:g}) is outside the {w} x {h} px drawing")
        if p.pixels < 1e-9:
            raise ParameterError(f"pair {i}: both points are at ({p.p1_px[0]:g}, {p.p1_px[1]:g}); expected two places")
        if not p.length_m > 0:
            raise ParameterError(f"pair {i}: length must be positive metres, got {p.length_m}")
    d = np.array([p.pixels for p in pairs])
    length = np.array([p.length_m for p in pairs])
    s = float(d @ length / (d @ d))
    residuals = [
        PairResidual(float(li), float(di), float(s * di), float(s * di - li)) for di, li in zip(d, length, strict=True)
    ]
    return ScaleResult(s, f"{len(pairs)} pair measurement{'s' if len(pairs) > 1 else ''}", residuals)


@dataclass(frozen=True)
class PixelToMap:
    """The similarity transform from drawing pixels to map metres (see the module docstring)."""

    metres_per_pixel: float
    origin_px: tuple[float, float]
    rotate_deg: float = 0.0

    def _rotation(self) -> FloatArray:
        a = math.radians(self.rotate_deg)
        return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])

    def apply(self, uv: FloatArray) -> FloatArray:
        """``(N, 2)`` pixel positions (u, v) to ``(N, 2)`` map positions (x, y) in metres."""
        s = self.metres_per_pixel
        xy = np.empty((len(uv), 2), dtype=np.float64)
        xy[:, 0] = (uv[:, 0] - self.origin_px[0]) * s
        xy[:, 1] = (self.origin_px[1] - uv[:, 1]) * s
        if self.rotate_deg:
            xy = xy @ self._rotation().T
        return xy

    def inverse(self, xy: FloatArray) -> FloatArray:
        """``(N, 2)`` map positions back to pixel positions."""
        p = np.asarray(xy, dtype=np.float64)[:, :2]
        if self.rotate_deg:
            p = p @ self._rotation()
        s = self.metres_per_pixel
        return np.stack([p[:, 0] / s + self.origin_px[0], self.origin_px[1] - p[:, 1] / s], axis=1)
