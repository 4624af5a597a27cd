"""A drawing's map points by its recipe: read the drawing, find the wall ink, sample, scale and extrude.

The first half of ``build_map``, without the recorded edits and without writing anything; a drawing update of
a region replays through it too.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from plan2pcd.drawing.classify import InkClasses, classify_ink
from plan2pcd.drawing.cleanup import check_wall_fraction, outline, wall_mask
from plan2pcd.drawing.extrude import extrude, interior_cells, z_levels
from plan2pcd.drawing.sampling import CellSamples, cell_links, jitter, upsample_links, voxel_grid_2d
from plan2pcd.drawing.scanned import MIN_SKEW_DEG, estimate_skew, find_sheet_layout
from plan2pcd.drawing.survey import SurveyResult, survey_points
from plan2pcd.errors import DrawingError, InputError
from plan2pcd.geometry.calibration import PixelToMap, ScaleResult
from plan2pcd.io.images import DrawingInfo, file_sha256, probe, read_drawing
from plan2pcd.modes import WALL_CLASSES, InkMode, WallMode
from plan2pcd.recipe.files import drawing_frame
from plan2pcd.recipe.model import BuildRecipe
from plan2pcd.validation import revised

FloatArray = npt.NDArray[np.float64]
Progress = Callable[[str], None]


@dataclass
class DrawingPoints:
    """The points a drawing gives by its recipe, and what was found on the way."""

    points: FloatArray  # (N, 3) metres, map frame, float32-exact
    wall_points_xy: FloatArray  # (M, 2) wall points before extrusion
    pixel_to_map: PixelToMap
    scale: ScaleResult
    wall_mask: npt.NDArray[np.uint8]  # what was taken as wall, in the cropped drawing
    crop_px: tuple[int, int, int, int]
    info: DrawingInfo
    drawing_sha256: str
    image: npt.NDArray[np.uint8]  # the cropped drawing, for previews
    wall_pixels: int
    figures: dict[str, Any] = field(default_factory=dict)
    survey_poses_xy: FloatArray = field(default_factory=lambda: np.empty((0, 2)))  # --walls survey: LiDAR poses
    ink_classes: InkClasses | None = None  # --ink classify: the class of every ink pixel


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
        self.timings_s[name] = round(time.perf_counter() - t0, 4)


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
    ink_classes: InkClasses | None = None  # --ink classify: the class of every ink pixel
    sheet: dict[str, Any] | None = None  # --scanned: the sheet's skew, frame and title block, and what to give


def sheet_figures(mask: npt.NDArray[np.uint8], offset: tuple[int, int]) -> dict[str, Any]:
    """What a scanned sheet shows beside its walls: the skew (degrees, anticlockwise as the drawing is seen),
    the inside of the sheet's frame and the title block (drawing pixels), and the options that would leave them
    out and straighten the map (``--rotate`` turns the map anticlockwise)."""
    skew = estimate_skew(mask)
    layout = find_sheet_layout(mask, skew)
    x0, y0 = offset

    def shifted(r: tuple[int, int, int, int] | None) -> list[int] | None:
        return None if r is None else [r[0] + x0, r[1] + y0, r[2] + x0, r[3] + y0]

    frame, title = shifted(layout.frame_inside), shifted(layout.title_block)
    options = []
    if abs(skew) >= MIN_SKEW_DEG:
        options.append(f"--rotate {-skew:g}")
    if frame is not None:
        options.append("--crop " + ",".join(map(str, frame)))
    if title is not None:
        options.append("--ignore " + ",".join(map(str, title)))
    return {"skew_deg": skew, "frame_inside_px": frame, "title_block_px": title, "suggested_options": options}


def _try_survey(mask: npt.NDArray[np.uint8], to_map: PixelToMap, offset: tuple[int, int],
                recipe: BuildRecipe) -> tuple[SurveyResult | None, str]:  # fmt: skip
    """``--walls auto``: the survey if the drawing has free space to survey and the survey sees at least
    ``survey_min_coverage`` of its walls (never a partial survey), else None; and why, in words."""
    strict = revised(recipe, sampling={"survey_accept_partial": False})
    try:
        survey = survey_points(mask, to_map, offset, strict)
    except DrawingError as exc:
        return None, f"outline with floor, because the survey could not be used: {exc}"
    except ImportError:  # the survey casts rays with Open3D, an optional dependency
        return None, "outline with floor, because the survey needs Open3D (pip install 'plan2pcd[open3d]')"
    return survey, (f"survey: the drawing has free space inside, and the survey saw {survey.coverage:.0%} of its "
                    f"walls from {len(survey.poses_xy)} poses")  # fmt: skip


def drawing_walls(recipe: BuildRecipe, step: StepTimer | None = None) -> DrawingWalls:
    """Read the recipe's drawing (checked against its recorded hash) and find its wall ink."""
    step = step or StepTimer()
    drawing = Path(recipe.drawing)
    with step("read"):
        info = probe(drawing)
        digest = file_sha256(drawing)
        if recipe.drawing_sha256 is not None and recipe.drawing_sha256 != digest:
            raise InputError(
                f"{drawing} has changed since the recipe was written (sha256 {digest[:12]}..., "
                f"the recipe says {recipe.drawing_sha256[:12]}...)"
            )
        to_map, scale, crop = drawing_frame(recipe, info.width, info.height)
        x0, y0, x1, y1 = crop
        image = read_drawing(drawing, colour=recipe.preprocess.wall_color is not None)[y0:y1, x0:x1]
    pre = recipe.preprocess
    with step("walls"):
        mask = wall_mask(image, pre, offset=(x0, y0))
        wall_pixels = check_wall_fraction(mask)
    classes = None
    if pre.ink is InkMode.CLASSIFY:
        with step("classify"):
            classes = classify_ink(mask, scale.metres_per_pixel, pre.max_wall_thickness_m)
            mask = classes.mask([*WALL_CLASSES, *pre.keep])
            wall_pixels = int(cv2.countNonZero(mask))
            if wall_pixels == 0:
                found = ", ".join(f"{c.value} {n:,} px" for c, n in classes.counts.items()) or "none"
                raise DrawingError(
                    f"--ink classify found no walls or columns in the ink (classes found: {found}): expected "
                    "walls drawn as thick strokes, filled or hatched bands, or double lines; keep a class with "
                    "--keep CLASS, or take every pixel of ink with --ink all"
                )
    sheet = None
    if pre.scanned:
        with step("sheet"):
            sheet = sheet_figures(mask, (x0, y0))
    return DrawingWalls(image, mask, wall_pixels, to_map, scale, crop, info, digest, classes, sheet)


def drawing_points(recipe: BuildRecipe, step: StepTimer | None = None) -> DrawingPoints:
    """The map points of the recipe's drawing (no recorded edits applied)."""
    step = step or StepTimer()
    walls = drawing_walls(recipe, step)
    mask, to_map, scale, (x0, y0, _, _) = walls.wall_mask, walls.pixel_to_map, walls.scale, walls.crop_px
    gap = recipe.sampling.gap_m
    survey_poses_xy = np.empty((0, 2))
    mode, survey, reason = recipe.sampling.walls, None, ""
    if mode is WallMode.AUTO:
        with step("sample"):
            survey, reason = _try_survey(mask, to_map, (x0, y0), recipe)
        mode = WallMode.SURVEY if survey is not None else WallMode.OUTLINE
        if survey is None:  # outline walls over a floor: what a LiDAR sees of a building, without the survey
            recipe = revised(recipe, extrusion={"floor": True})
    surface = outline(mask) if mode is WallMode.OUTLINE else mask
    if mode is WallMode.SURVEY:

        with step("sample"):
            survey = survey if survey is not None else survey_points(mask, to_map, (x0, y0), recipe)
            figures = survey.figures
            survey_poses_xy = survey.poses_xy
            points = jitter(survey.points, recipe.sampling.jitter_m, recipe.sampling.seed)
            points = points.astype(np.float32).astype(np.float64)
            above_floor = points[:, 2] > recipe.extrusion.z_min_m + gap
            wall_xy = points[above_floor, :2]
            figures.update({"wall_points": int(above_floor.sum()), "floor_points": int((~above_floor).sum())})
    else:
        with step("sample"):
            cell_px = max(gap / scale.metres_per_pixel, 1.0)
            samples = voxel_grid_2d(surface, cell_px)
            offset = np.array([x0, y0], dtype=np.float64)
            wall_xy = to_map.apply(samples.centroids_px + offset)
            links = cell_links(surface, samples)
            added = upsample_links(wall_xy, links, gap, recipe.sampling.spacing_tolerance)
            wall_xy = np.concatenate([wall_xy, added])
            floor_xy = _floor_points(samples, recipe, offset, to_map) if recipe.extrusion.floor else np.empty((0, 2))
        with step("extrude"):
            ext = recipe.extrusion
            levels = z_levels(ext.z_min_m, ext.height_m, ext.z_gap_m or gap)
            walls3d = jitter(extrude(wall_xy, levels), recipe.sampling.jitter_m, recipe.sampling.seed)
            floor3d = extrude(floor_xy, levels[:1])
            points = np.concatenate([walls3d, floor3d]).astype(np.float32).astype(np.float64)
        figures = {
            "cell_px": cell_px,
            "cells": len(samples.cells),
            "upsampled_points": len(added),
            "wall_points_2d": len(wall_xy),
            "z_levels": len(levels),
            "floor_points": len(floor_xy),
        }
    if recipe.sampling.walls is WallMode.AUTO:
        figures["walls_chosen"] = mode.value + (" with floor" if mode is WallMode.OUTLINE else "")
        figures["walls_reason"] = reason
    if walls.sheet is not None:
        figures["sheet"] = walls.sheet
    if walls.ink_classes is not None:
        figures["ink_classes_px"] = walls.ink_classes.counts_by_name()
        figures["ink_paired_fill_px"] = walls.ink_classes.paired_fill_px
    return DrawingPoints(points, wall_xy, to_map, scale, mask, walls.crop_px, walls.info, walls.drawing_sha256,
                         walls.image, walls.wall_pixels, figures, survey_poses_xy, walls.ink_classes)  # fmt: skip


def _floor_points(samples: CellSamples, recipe: BuildRecipe, offset: FloatArray, to_map: PixelToMap) -> FloatArray:
    occupied = np.zeros(samples.grid_shape, dtype=np.uint8)
    occupied[samples.cells[:, 1], samples.cells[:, 0]] = 1
    close = math.ceil(recipe.extrusion.floor_close_m / recipe.sampling.gap_m)
    inside = interior_cells(occupied, close)
    cy, cx = np.nonzero(inside)
    centres = (np.stack([cx, cy], axis=1) + 0.5) * samples.cell_px + offset
    return to_map.apply(centres)
