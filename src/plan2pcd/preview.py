"""Preview pictures: what was taken as wall, and the map points, over the drawing."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np
import numpy.typing as npt

from plan2pcd.drawing import to_grey
from plan2pcd.errors import OutputError
from plan2pcd.outputs import write_atomic

if TYPE_CHECKING:
    from plan2pcd.build import BuildResult

MAX_SIDE_PX = 2400
WALL_BGR = (40, 40, 230)  # red: pixels taken as wall
POINT_BGR = (200, 120, 0)  # blue: 2D map points


def render_preview(image: npt.NDArray[np.uint8], result: BuildResult) -> npt.NDArray[np.uint8]:
    """A BGR picture: the drawing faded, wall pixels in red, the map's 2D points as blue dots. Pure."""
    grey = to_grey(image)
    wall = result.wall_mask if result.wall_mask is not None else np.zeros_like(grey)
    f = min(1.0, MAX_SIDE_PX / max(grey.shape))
    if f < 1.0:
        size = (max(1, round(grey.shape[1] * f)), max(1, round(grey.shape[0] * f)))
        grey = cv2.resize(grey, size, interpolation=cv2.INTER_AREA)
        wall = cv2.resize(wall * 255, size, interpolation=cv2.INTER_AREA)
    mask = wall > 0
    faded = (160 + grey.astype(np.uint16) * 95 // 255).astype(np.uint8)
    canvas = cv2.cvtColor(faded, cv2.COLOR_GRAY2BGR)
    canvas[mask] = WALL_BGR
    uv = result.pixel_to_map.inverse(result.wall_points_xy) - np.asarray(result.crop_offset_px, dtype=np.float64)
    px = np.floor(uv * f).astype(np.int64)
    h, w = canvas.shape[:2]
    ok = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
    px = px[ok]
    for du in (0, 1):
        for dv in (0, 1):
            canvas[np.clip(px[:, 1] + dv, 0, h - 1), np.clip(px[:, 0] + du, 0, w - 1)] = POINT_BGR
    return np.asarray(canvas, dtype=np.uint8)


def write_preview(path: Path, image: npt.NDArray[np.uint8], result: BuildResult, force: bool) -> None:
    """Write the preview as PNG, atomically."""
    ok, buf = cv2.imencode(".png", render_preview(image, result))
    if not ok:  # pragma: no cover - OpenCV failure
        raise OutputError(f"cannot encode the preview {path}")
    write_atomic(Path(path), buf.tobytes(), force)
