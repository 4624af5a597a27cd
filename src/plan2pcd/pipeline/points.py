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
from plan2pcd.drawing.colours import all_ink_classes, colour_labels, with_colour_classes
from plan2pcd.drawing.extrude import extrude, interior_cells, levels_in, z_levels
from plan2pcd.drawing.sampling import CellSamples, cell_links, jitter, upsample_links, voxel_grid_2d
from plan2pcd.drawing.scanned import MIN_SKEW_DEG, estimate_skew, find_sheet_layout
from plan2pcd.drawing.survey import SurveyResult, survey_points
from plan2pcd.errors import DrawingError, InputError
from plan2pcd.geometry.calibration import PixelToMap, ScaleResult
from plan2pcd.io.images import DrawingInfo, file_sha256, probe, read_drawing
from plan2pcd.modes import WALL_CLASSES, InkClass, InkMode, MapClass, WallMode
from plan2pcd.recipe.files import drawing_frame
from plan2pcd.recipe.model import BuildRecipe, Extrusion
from plan2pcd.validation import revised

FloatArray = npt.NDArray[np.float64]
Mask = npt.NDArray[np.uint8]
Progress = Callable[[str], None]
Spans = list[tuple[float, float]]
OWN_HEIGHT = (InkClass.WINDOW, InkClass.FURNITURE, InkClass.MACHINE)  # classes with heights of their own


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
        # A step timed twice (the survey that --walls auto tries, then the sampling) counts both times.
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


def _try_survey(mask: npt.NDArray[np.uint8], to_map: PixelToMap, offset: tuple[int, int], recipe: BuildRecipe,
                parts: list[tuple[Mask, Spans]]) -> tuple[SurveyResult | None, str]:  # fmt: skip
    """``--walls auto``: the survey if the drawing has free space to survey and the survey sees at least
    ``survey_min_coverage`` of its walls (never a partial survey), else None; and why, in words."""
    strict = revised(recipe, sampling={"survey_accept_partial": False})
    try:
        survey = survey_points(mask, to_map, offset, strict, parts)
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
        pre = recipe.preprocess
        image = read_drawing(drawing, colour=pre.wall_color is not None or bool(pre.classes))[y0:y1, x0:x1]
    with step("walls"):
        colours = colour_labels(image, pre.classes, pre.color_tolerance) if pre.classes else None
        mask = wall_mask(image, pre, offset=(x0, y0), extra_ink=None if colours is None else colours > 0)
        wall_pixels = check_wall_fraction(mask)
    classes = None
    if pre.ink is InkMode.CLASSIFY or colours is not None:
        with step("classify"):
            classes = _ink_classes(mask, colours, scale.metres_per_pixel, recipe)
            full = classes.mask([*WALL_CLASSES, *(c for c in pre.keep if c not in OWN_HEIGHT)])
            if cv2.countNonZero(full) == 0:
                found = ", ".join(f"{c.value} {n:,} px" for c, n in classes.counts.items()) or "none"
                how = "--ink classify" if colours is None else "the classes by colour and shape"
                raise DrawingError(
                    f"{how} found no walls or columns in the ink (classes found: {found}): expected "
                    "walls drawn as thick strokes, filled or hatched bands, or double lines, or ink of a "
                    "--class walls=#RRGGBB colour; keep a class with --keep CLASS, or take every pixel of ink "
                    "with --ink all"
                )
            parts = [(InkClass.WALL, full)] + [(c, classes.mask([c])) for c in OWN_HEIGHT if _in_map(c, recipe)]
            parts = [(c, m) for c, m in parts if c is InkClass.WALL or cv2.countNonZero(m)]
            mask = full
            for _, m in parts[1:]:
                mask = cv2.bitwise_or(mask, m)
            wall_pixels = int(cv2.countNonZero(mask))
    else:
        parts = [(InkClass.WALL, mask)]
    sheet = None
    if pre.scanned:
        with step("sheet"):
            sheet = sheet_figures(mask, (x0, y0))
    return DrawingWalls(image, mask, wall_pixels, to_map, scale, crop, info, digest, classes, sheet, parts)


def _ink_classes(ink: Mask, colours: Mask | None, metres_per_pixel: float, recipe: BuildRecipe) -> InkClasses:
    """The class of every ink pixel: by colour where it has a class colour, else by shape (``--ink classify``)
    or wall (``--ink all``). Shapes are judged without the ink of the other classes' colours, so that a window
    or a counter drawn across a wall does not join it; the walls' own colour stays, for its double lines."""
    pre = recipe.preprocess
    if pre.ink is not InkMode.CLASSIFY:
        assert colours is not None
        return all_ink_classes(ink, colours)
    shapes = ink
    if colours is not None:
        walls_by_colour = np.isin(colours, [0, InkClass.WALL.code, InkClass.COLUMN.code])
        shapes = np.where(walls_by_colour, ink, 0).astype(np.uint8)
    classes = classify_ink(shapes, metres_per_pixel, pre.max_wall_thickness_m)
    return classes if colours is None else with_colour_classes(classes, colours)


def _in_map(cls: InkClass, recipe: BuildRecipe) -> bool:
    """Whether a class with heights of its own is in the map: windows and machines always; furniture when kept
    (``--keep furniture``) or given a colour (``--class furniture=...``)."""
    if cls is InkClass.FURNITURE:
        return cls in recipe.preprocess.keep or MapClass.FURNITURE in recipe.preprocess.classes
    return True


def class_spans(cls: InkClass, extrusion: Extrusion, top_m: float) -> Spans:
    """The height ranges (metres) the points of a class fill, for walls that reach ``top_m``: windows are wall
    below the sill and above the head, furniture and machines stand on the floor (``z_min``)."""
    z0 = extrusion.z_min_m
    if cls is InkClass.WINDOW:
        below = [(z0, min(z0 + extrusion.sill_m, top_m))]
        return below + ([(z0 + extrusion.head_m, top_m)] if z0 + extrusion.head_m < top_m else [])
    if cls is InkClass.FURNITURE:
        return [(z0, z0 + extrusion.furniture_height_m)]
    if cls is InkClass.MACHINE:
        return [(z0, z0 + extrusion.machine_height_m)]
    return [(z0, top_m)]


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
            survey, reason = _try_survey(walls.parts[0][1], to_map, (x0, y0), recipe,
                                         _survey_parts(walls, recipe.extrusion))  # fmt: skip
        mode = WallMode.SURVEY if survey is not None else WallMode.OUTLINE
        if survey is None:  # outline walls over a floor: what a LiDAR sees of a building, without the survey
            recipe = revised(recipe, extrusion={"floor": True})
    surface = outline(mask) if mode is WallMode.OUTLINE else mask
    ext = recipe.extrusion
    class_points: dict[InkClass, int] = {}
    if mode is WallMode.SURVEY:

        with step("sample"):
            survey = survey if survey is not None else survey_points(walls.parts[0][1], to_map, (x0, y0), recipe,
                                                                     _survey_parts(walls, ext))  # fmt: skip
            figures = survey.figures
            survey_poses_xy = survey.poses_xy
            points = jitter(survey.points, recipe.sampling.jitter_m, recipe.sampling.seed)
            points = points.astype(np.float32).astype(np.float64)
            above_floor = points[:, 2] > ext.z_min_m + gap
            wall_xy = points[above_floor, :2]
            figures.update({"wall_points": int(above_floor.sum()), "floor_points": int((~above_floor).sum())})
            if walls.ink_classes is not None:
                class_points = _classes_of_points(wall_xy, walls, to_map)
    else:
        levels = z_levels(ext.z_min_m, ext.height_m, ext.z_gap_m or gap)
        with step("sample"):
            cell_px = max(gap / scale.metres_per_pixel, 1.0)
            offset = np.array([x0, y0], dtype=np.float64)
            xy_parts: list[tuple[InkClass, FloatArray]] = []
            cells = added_points = 0
            union_samples = None
            for cls, part in walls.parts:
                part_surface = surface if len(walls.parts) == 1 else cv2.bitwise_and(surface, part)
                if not cv2.countNonZero(part_surface):
                    continue
                samples = voxel_grid_2d(part_surface, cell_px)
                xy = to_map.apply(samples.centroids_px + offset)
                added = upsample_links(xy, cell_links(part_surface, samples), gap, recipe.sampling.spacing_tolerance)
                xy_parts.append((cls, np.concatenate([xy, added])))
                cells += len(samples.cells)
                added_points += len(added)
                union_samples = samples if len(walls.parts) == 1 else None
            wall_xy = np.concatenate([xy for _, xy in xy_parts])
            floor_xy = np.empty((0, 2))
            if ext.floor:
                union_samples = union_samples or voxel_grid_2d(surface, cell_px)
                floor_xy = _floor_points(union_samples, recipe, offset, to_map)
        with step("extrude"):
            parts3d = [extrude(xy, levels_in(levels, class_spans(cls, ext, float(levels[-1])))) for cls, xy in xy_parts]
            class_points = {cls: len(p) for (cls, _), p in zip(xy_parts, parts3d, strict=True)}
            walls3d = jitter(np.concatenate(parts3d), recipe.sampling.jitter_m, recipe.sampling.seed)
            floor3d = extrude(floor_xy, levels[:1])
            points = np.concatenate([walls3d, floor3d]).astype(np.float32).astype(np.float64)
        figures = {
            "cell_px": cell_px,
            "cells": cells,
            "upsampled_points": added_points,
            "wall_points_2d": len(wall_xy),
            "z_levels": len(levels),
            "floor_points": len(floor_xy),
        }
    if walls.ink_classes is not None:
        top = ext.height_m if mode is WallMode.SURVEY else float(levels[-1])
        figures["classes"] = {
            cls.value: {"pixels": int(cv2.countNonZero(part)), "points": class_points.get(cls, 0),
                        "z_m": [[round(lo, 4), round(hi, 4)] for lo, hi in class_spans(cls, ext, top)]}
            for cls, part in walls.parts
        }  # fmt: skip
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


def _survey_parts(walls: DrawingWalls, ext: Extrusion) -> list[tuple[Mask, Spans]]:
    """The ink of the classes other than walls, with their height ranges, for the survey's model."""
    return [(part, class_spans(cls, ext, ext.height_m)) for cls, part in walls.parts[1:]]


def _classes_of_points(xy: FloatArray, walls: DrawingWalls, to_map: PixelToMap) -> dict[InkClass, int]:
    """How many of the survey's points (above the floor) lie on the ink of each class: the class of the ink
    pixel nearest to each point (a ray hits a face, on the edge of its ink)."""
    if len(walls.parts) == 1:
        return {walls.parts[0][0]: len(xy)}
    codes = np.zeros_like(walls.wall_mask)
    for i, (_, part) in enumerate(reversed(walls.parts)):  # walls last: a pixel of wall is wall
        codes[part > 0] = len(walls.parts) - i
    _, nearest = cv2.distanceTransformWithLabels((codes == 0).astype(np.uint8), cv2.DIST_L2, 3,
                                                 labelType=cv2.DIST_LABEL_PIXEL)  # fmt: skip
    lut = np.zeros(int(nearest.max()) + 1, dtype=np.int64)
    lut[nearest[codes > 0]] = codes[codes > 0]
    h, w = codes.shape
    uv = to_map.inverse(xy) - np.asarray(walls.crop_px[:2], dtype=np.float64)
    col = np.clip(np.floor(uv[:, 0]).astype(np.int64), 0, w - 1)
    row = np.clip(np.floor(uv[:, 1]).astype(np.int64), 0, h - 1)
    per_point = lut[nearest[row, col]]
    return {cls: int((per_point == i + 1).sum()) for i, (cls, _) in enumerate(walls.parts)}


def _floor_points(samples: CellSamples, recipe: BuildRecipe, offset: FloatArray, to_map: PixelToMap) -> FloatArray:
    occupied = np.zeros(samples.grid_shape, dtype=np.uint8)
    occupied[samples.cells[:, 1], samples.cells[:, 0]] = 1
    close = math.ceil(recipe.extrusion.floor_close_m / recipe.sampling.gap_m)
    inside = interior_cells(occupied, close)
    cy, cx = np.nonzero(inside)
    centres = (np.stack([cx, cy], axis=1) + 0.5) * samples.cell_px + offset
    return to_map.apply(centres)
