"""What a build takes from its drawing before sampling: the wall ink, its classes and the drawing's frame; and
the timer of a build's steps."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from plan2pcd.drawing.classify import InkClasses
from plan2pcd.geometry.calibration import PixelToMap, ScaleResult
from plan2pcd.geometry.vector import Stroke, VectorDrawing
from plan2pcd.io.images import DrawingInfo
from plan2pcd.modes import InkClass

FloatArray = npt.NDArray[np.float64]
Mask = npt.NDArray[np.uint8]
Progress = Callable[[str], None]


class StepTimer:
    """Times named steps and tells a progress callback when each starts."""

    def __init__(self, progress: Progress | None = None) -> None:
        self.progress = progress
        self.timings_s: dict[str, float] = {}

    @contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        if self.progress is not None:
            self.progress(name)
        t0 = time.perf_counter()
        yield
        # A step timed twice counts both times.
        self.timings_s[name] = round(self.timings_s.get(name, 0.0) + time.perf_counter() - t0, 4)


@dataclass
class DrawingWalls:
    """A drawing's wall ink by its recipe, and the drawing's frame in the map."""

    image: npt.NDArray[np.uint8]  # the cropped drawing
    wall_mask: npt.NDArray[np.uint8]  # what was taken as wall, in the cropped drawing
    wall_pixels: int
    pixel_to_map: PixelToMap
    scale: ScaleResult
    crop_px: tuple[int, int, int, int]
    info: DrawingInfo
    drawing_sha256: str
    ink_classes: InkClasses | None = None  # --ink classify or --class: the class of every ink pixel
    sheet: dict[str, Any] | None = None  # --scanned: the sheet's skew, frame and title block, and what to give
    parts: list[tuple[InkClass, Mask]] = field(default_factory=list)  # the ink of each class in the map
    free_mask: Mask | None = None  # an occupancy map's known free cells (else: free is what walls enclose)
    vector: VectorDrawing | None = None  # a drawing of geometry: its strokes (and solids), exact
    source: dict[str, Any] = field(default_factory=dict)  # what the file's reader found (units, layers, ...)
    # A geometry drawing's strokes that are not in the map (text, dimensions, doors...): drawn grey in the preview
    grey_strokes: list[Stroke] = field(default_factory=list)
