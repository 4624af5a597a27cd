"""A drawing's map points by its recipe: read the drawing, find the wall ink, sample, scale and extrude.

The first half of ``build_map``, without the recorded edits and without writing anything; a drawing update of
a region replays through it too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from plan2pcd.drawing.classify import InkClasses, classify_ink
from plan2pcd.drawing.cleanup import check_wall_fraction, flat_tint_share, outline, to_grey, wall_mask
from plan2pcd.drawing.colours import all_ink_classes, colour_labels, with_colour_classes
from plan2pcd.drawing.extrude import building_inside, extrude, facing_inside, interior_cells, levels_in, z_levels
from plan2pcd.drawing.sampling import CellSamples, cell_links, jitter, upsample_links, voxel_grid_2d
from plan2pcd.drawing.scanned import MIN_SKEW_DEG, estimate_skew, find_sheet_layout
from plan2pcd.drawing.survey import (
    CellCentres,
    Surfaces,
    SurveyNotTried,
    SurveyResult,
    Triangles,
    ink_faces,
    survey_points,
    wall_model,
)
from plan2pcd.drawing.vectors import sample_strokes, stroke_triangles
from plan2pcd.errors import DrawingError, OccupancyGridImageError
from plan2pcd.geometry.calibration import PixelToMap, ScaleResult
from plan2pcd.geometry.vector import Stroke, VectorDrawing
from plan2pcd.io.images import DrawingInfo, probe, read_drawing
from plan2pcd.io.occupancy import map_yaml_naming
from plan2pcd.modes import WALL_CLASSES, Binarization, DrawingKind, InkClass, InkMode, MapClass, WallMode, drawing_kind
from plan2pcd.pipeline.sources import (
    GEOMETRY_CLASSES,
    check_pdf,
    checked_sha256,
    occupancy_walls,
    scanned_pdf_page,
    vector_walls,
)
from plan2pcd.pipeline.walls import DrawingWalls, StepTimer
from plan2pcd.recipe.files import drawing_frame
from plan2pcd.recipe.model import BuildRecipe, Extrusion
from plan2pcd.validation import revised

FloatArray = npt.NDArray[np.float64]
Mask = npt.NDArray[np.uint8]
Spans = list[tuple[float, float]]
# --walls auto surveys a building of at most this many poses (at the default 2 m spacing, about 1,200 m2 of
# floor; a few seconds of rays); a larger one gets the faces map: the A0 sheet's survey took 10 s only to be refused.
AUTO_MAX_POSES = 300
OWN_HEIGHT = (InkClass.WINDOW, InkClass.FURNITURE, InkClass.MACHINE)  # classes with heights of their own
LOW_CLASSES = (InkClass.FURNITURE, InkClass.MACHINE)  # ... standing on the floor, lower than the walls
# --ink classify stops below this share of the ink kept as wall: the real drawings of docs/drawings.md keep 30 %
# (the airport terminal's grey zones) to 100 %; occupancy grids given as images 0.1 % (Willow Garage) to 39 %
MIN_CLASSIFIED_WALL_SHARE = 0.15
# A drawing with at least this share of flat tint (flat_tint_share) is reported as a plan of coloured zones, with
# --binarization edges suggested: the airport terminal of docs/drawings.md has 0.45, the 19 other real plans 0.09 at
# most
ZONE_PLAN_TINT = 0.25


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
    grey_strokes: list[Stroke] = field(default_factory=list)  # a geometry drawing's strokes left out of the map

    def preview_image(self) -> npt.NDArray[np.uint8]:
        """The drawing for the preview: for a geometry drawing, its strokes left out of the map drawn grey."""
        if not self.grey_strokes:
            return self.image
        from plan2pcd.drawing.vectors import rasterize

        h, w = self.image.shape[:2]
        image = self.image.copy()
        image[(rasterize(self.grey_strokes, self.pixel_to_map, w, h, fill=False) > 0) & (image == 255)] = 170
        return image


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
                parts: list[tuple[Mask, Spans]], model: Triangles | None = None,
                cell_centred: bool = False) -> tuple[SurveyResult | None, str]:  # fmt: skip
    """``--walls auto``: the survey if the drawing has free space to survey from at most ``AUTO_MAX_POSES`` poses
    and the survey sees at least ``survey_min_coverage`` of its walls (never a partial survey), else None; and
    why, in words."""
    strict = revised(recipe, sampling={"survey_accept_partial": False})
    try:
        survey = survey_points(mask, to_map, offset, strict, parts, model, max_poses=AUTO_MAX_POSES,
                               cell_centred=cell_centred)  # fmt: skip
    except SurveyNotTried as exc:
        return None, f"the survey was not tried: {exc} (--walls survey builds it)"
    except DrawingError as exc:
        return None, f"the survey could not be used: {exc}"
    except ImportError:  # the survey casts rays with Open3D, an optional dependency
        return None, "the survey needs Open3D (pip install 'plan2pcd[open3d]')"
    return survey, (f"survey: the drawing has free space inside, and the survey saw {survey.coverage:.0%} of its "
                    f"walls from {len(survey.poses_xy)} poses")  # fmt: skip


def drawing_walls(recipe: BuildRecipe, step: StepTimer | None = None) -> DrawingWalls:
    """Read the recipe's drawing (checked against its recorded hash) and find its wall ink: an image's, an
    occupancy map's occupied cells, or the wall geometry of a CAD file, PDF page or building model."""
    step = step or StepTimer()
    drawing = Path(recipe.drawing)
    kind = drawing_kind(drawing)
    if kind is DrawingKind.OCCUPANCY:
        return occupancy_walls(recipe, step)
    if kind is DrawingKind.PDF:
        with step("read"):
            page = check_pdf(recipe)
        if page.kind != "scanned":
            return vector_walls(recipe, step)
        with step("read"):
            image, info, digest, to_map, scale, crop = scanned_pdf_page(recipe, page)
        return image_walls(recipe, image, info, digest, to_map, scale, crop, step)
    if kind.is_geometry:
        return vector_walls(recipe, step)
    with step("read"):
        info = probe(drawing)
        digest = checked_sha256(recipe)
        to_map, scale, crop = drawing_frame(recipe, info.width, info.height)
        x0, y0, x1, y1 = crop
        pre = recipe.preprocess
        image = read_drawing(drawing, colour=pre.reads_colour)[y0:y1, x0:x1]
    try:
        return image_walls(recipe, image, info, digest, to_map, scale, crop, step)
    except OccupancyGridImageError as exc:
        if (yaml := map_yaml_naming(drawing)) is None:
            raise
        raise OccupancyGridImageError(f"{exc} ({yaml} names this image: plan2pcd build {yaml})") from None


def image_walls(recipe: BuildRecipe, image: npt.NDArray[np.uint8], info: DrawingInfo, digest: str,
                to_map: PixelToMap, scale: ScaleResult, crop: tuple[int, int, int, int],
                step: StepTimer) -> DrawingWalls:  # fmt: skip
    """The wall ink of a drawing's (cropped) pixels by the recipe: binarized, classed, the sheet reported."""
    x0, y0 = crop[0], crop[1]
    pre = recipe.preprocess
    with step("walls"):
        colours = colour_labels(image, pre.classes, pre.color_tolerance) if pre.classes else None
        mask = wall_mask(image, pre, offset=(x0, y0), extra_ink=None if colours is None else colours > 0)
        wall_pixels = check_wall_fraction(mask)
    classes = None
    if pre.ink is InkMode.CLASSIFY or colours is not None:
        with step("classify"):
            classes = _ink_classes(mask, colours, scale.metres_per_pixel, recipe)
            # the walls and the kept classes into the ink mask's array: the classes hold all it said
            full = classes.mask([*WALL_CLASSES, *(c for c in pre.keep if c not in OWN_HEIGHT)], out=mask)
            kept_px = cv2.countNonZero(full)
            found = ", ".join(f"{c.value} {n:,} px" for c, n in classes.counts.items()) or "none"
            if kept_px == 0:
                how = "--ink classify" if colours is None else "the classes by colour and shape"
                raise DrawingError(
                    f"{how} found no walls or columns in the ink (classes found: {found}): expected "
                    "walls drawn as thick strokes, filled or hatched bands, or double lines, or ink of a "
                    "--class walls=#RRGGBB colour; keep a class with --keep CLASS, or take every pixel of ink "
                    "with --ink all"
                )
            share = kept_px / max(1, wall_pixels)
            if pre.ink is InkMode.CLASSIFY and share < MIN_CLASSIFIED_WALL_SHARE:
                raise DrawingError(
                    f"--ink classify took only {share:.1%} of the ink as walls or columns (classes found: {found}): "
                    f"expected a drawing whose walls are at least {MIN_CLASSIFIED_WALL_SHARE:.0%} of its ink (an "
                    "occupancy grid's cells look like text and small shapes: build it from its map.yaml); keep a "
                    "class with --keep CLASS, or take every pixel of ink with --ink all"
                )
            parts = [(InkClass.WALL, full)] + [(c, classes.mask([c])) for c in OWN_HEIGHT
                                                 if classes.counts.get(c, 0) and _in_map(c, recipe)]  # fmt: skip
            mask = full
            for _, m in parts[1:]:
                mask = cv2.bitwise_or(mask, m)
            wall_pixels = int(cv2.countNonZero(mask)) if len(parts) > 1 else kept_px
    else:
        parts = [(InkClass.WALL, mask)]
    sheet = None
    if pre.scanned:
        with step("sheet"):
            sheet = sheet_figures(mask, (x0, y0))
    walls = DrawingWalls(image, mask, wall_pixels, to_map, scale, crop, info, digest, classes, sheet, parts)
    if pre.binarization is not Binarization.EDGES and not pre.classes and pre.wall_color is None:
        with step("walls"):
            tint = flat_tint_share(to_grey(image))
        if tint >= ZONE_PLAN_TINT:
            # a plan of coloured zones: their borders are its walls, which a grey threshold misses
            walls.source = {"flat_tint_share": round(tint, 3), "suggested_options": ["--binarization", "edges"]}
    return walls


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
    cell_px = max(gap / scale.metres_per_pixel, 1.0)  # the 2D voxel filter's cell, in pixels
    survey_poses_xy = np.empty((0, 2))
    mode, survey, reason = recipe.sampling.walls, None, ""
    inside: npt.NDArray[np.bool_] | None = None  # the building's inside, for faces (auto finds it first)
    if mode is WallMode.AUTO:
        with step("sample"):
            # how many poses the survey would take, from the floor faces would have: no more than a glance
            inside = _building_inside(walls, recipe, cell_px)
            area = float(inside.sum()) * (cell_px * scale.metres_per_pixel) ** 2
            poses = area / recipe.sampling.survey_spacing_m**2
            if poses > AUTO_MAX_POSES:
                survey, reason = None, (f"the survey was not tried: its {area:,.0f} m2 of free space would take "
                                        f"about {poses:,.0f} poses, more than the {AUTO_MAX_POSES:,} that keep a "
                                        "build in seconds (--walls survey builds it)")  # fmt: skip
            else:
                survey, reason = _try_survey(_survey_mask(walls, recipe), to_map, (x0, y0), recipe,
                                             _survey_parts(walls, recipe.extrusion), _exact_model(walls, recipe),
                                             cell_centred=walls.free_mask is not None)  # fmt: skip
        mode = WallMode.SURVEY if survey is not None else WallMode.FACES
    faced = mode in (WallMode.OUTLINE, WallMode.FACES)
    ext = recipe.extrusion
    class_points: dict[InkClass, int] = {}
    if mode is WallMode.SURVEY:

        with step("sample"):
            # an occupancy map's surface lies at its occupied cells' centres (a beam ended in the cell)
            survey = survey if survey is not None else survey_points(
                _survey_mask(walls, recipe), to_map, (x0, y0), recipe, _survey_parts(walls, ext),
                _exact_model(walls, recipe), cell_centred=walls.free_mask is not None)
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
            surface = outline(mask) if faced else mask
            # Furniture and machines stand lower than the walls: a wall's face behind a counter is a face above
            # it, so the taller classes' faces are the outline of their own ink, the low classes' the outline of
            # all of it.
            tall = _tall_mask(walls) if faced else None
            tall_surface = outline(tall) if tall is not None else None
            offset = np.array([x0, y0], dtype=np.float64)
            xy_parts: list[tuple[InkClass, FloatArray]] = []
            cells = added_points = 0
            union_samples = None
            sections: list[tuple[InkClass, FloatArray]] = []  # a model's points, cut level by level (3D)
            if walls.vector is not None:
                xy_parts, sections = geometry_points(walls.vector, mode, levels, gap)
            else:
                for cls, part in walls.parts:
                    of = tall_surface if tall_surface is not None and cls not in LOW_CLASSES else surface
                    part_surface = of if len(walls.parts) == 1 else cv2.bitwise_and(of, part)
                    if not cv2.countNonZero(part_surface):
                        continue
                    samples = voxel_grid_2d(part_surface, cell_px)
                    xy = to_map.apply(samples.centroids_px + offset)
                    added = upsample_links(xy, cell_links(part_surface, samples), gap,
                                           recipe.sampling.spacing_tolerance)  # fmt: skip
                    xy_parts.append((cls, np.concatenate([xy, added])))
                    cells += len(samples.cells)
                    added_points += len(added)
                    union_samples = samples if len(walls.parts) == 1 else None
            floor_xy = np.empty((0, 2))
            faces: dict[str, Any] = {}
            raised: list[tuple[InkClass, FloatArray, FloatArray]] = []  # faces: walls seen above furniture
            if mode is WallMode.FACES:
                xy_parts, sections, raised, floor_xy, faces = _facing_inside(walls, recipe, xy_parts, sections,
                                                                             cell_px, offset, levels, inside, tall)
            wall_xy = np.concatenate([xy[:, :2] for _, xy in xy_parts + sections] + [xy for _, xy, _ in raised]
                                     or [np.empty((0, 2))])  # fmt: skip
            sections += [(cls, extrude(xy, lv)) for cls, xy, lv in raised]
            if ext.floor and mode is not WallMode.FACES:
                if walls.free_mask is not None:
                    # the map's known free space, the same cells as the faces map's floor
                    floor_xy = _cell_centres(_building_inside(walls, recipe, cell_px), cell_px, offset, to_map)
                else:
                    floor_mask = walls.wall_mask if walls.vector is None else _closed(walls, recipe)
                    union_samples = union_samples or voxel_grid_2d(floor_mask if walls.vector is not None else surface,
                                                                   cell_px)  # fmt: skip
                    floor_xy = _floor_points(union_samples, recipe, offset, to_map)
        with step("extrude"):
            class_levels = [levels_in(levels, class_spans(cls, ext, float(levels[-1]))) for cls, _ in xy_parts]
            class_points = {}
            for (cls, xy), lv in zip(xy_parts, class_levels, strict=True):
                class_points[cls] = class_points.get(cls, 0) + len(xy) * len(lv)
            for cls, pts3 in sections:
                class_points[cls] = class_points.get(cls, 0) + len(pts3)
            if recipe.sampling.jitter_m == 0:
                # Without jitter every coordinate is a copy of a 2D point's or a level's: rounded to the file's
                # float32 before it is repeated, the map is the same, without passes over millions of points.
                points = _stacked([(_f32(xy), _f32(lv)) for (_, xy), lv in zip(xy_parts, class_levels, strict=True)],
                                  [_f32(p) for _, p in sections], (_f32(floor_xy), _f32(levels[:1])))  # fmt: skip
            else:
                parts3d = [extrude(xy, lv) for (_, xy), lv in zip(xy_parts, class_levels, strict=True)]
                parts3d += [pts3 for _, pts3 in sections]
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
            **faces,
        }
    if walls.ink_classes is not None or walls.vector is not None:
        top = ext.height_m if mode is WallMode.SURVEY else float(levels[-1])
        model = walls.vector is not None and bool(walls.vector.solids)  # a model's heights are its own
        figures["classes"] = {
            cls.value: {"pixels": int(cv2.countNonZero(part)),
                        **({"points": class_points.get(cls, 0)} if class_points else {}),
                        "z_m": "the model's" if model else
                        [[round(lo, 4), round(hi, 4)] for lo, hi in class_spans(cls, ext, top)]}
            for cls, part in walls.parts
        }  # fmt: skip
    if recipe.sampling.walls is WallMode.AUTO:
        figures.update({"walls_chosen": "survey", "walls_reason": reason} if mode is WallMode.SURVEY
                       else _auto_faces(figures, recipe, reason))  # fmt: skip
    if walls.sheet is not None:
        figures["sheet"] = walls.sheet
    if walls.source:
        figures["source"] = walls.source
    if walls.ink_classes is not None:
        figures["ink_classes_px"] = walls.ink_classes.counts_by_name()
        figures["ink_paired_fill_px"] = walls.ink_classes.paired_fill_px
    return DrawingPoints(points, wall_xy, to_map, scale, mask, walls.crop_px, walls.info, walls.drawing_sha256,
                         walls.image, walls.wall_pixels, figures, survey_poses_xy, walls.ink_classes,
                         walls.grey_strokes)  # fmt: skip


def _auto_faces(figures: dict[str, Any], recipe: BuildRecipe, survey_failed: str) -> dict[str, str]:
    """``--walls auto`` where the survey could not be used: faces where the walls enclose free space, else every
    face (outline, no floor); in the report, which and why."""
    if figures["inside_m2"] > 0:
        # a survey left untried for its size has named the free space's area already
        where = ("that free space" if survey_failed.startswith("the survey was not tried")
                 else f"the {figures['inside_m2']:,.0f} m2 of free space the walls enclose")  # fmt: skip
        why = (f"faces, because {survey_failed}; the faces toward {where} and its floor are in the map, "
               f"{figures['hidden_face_points']:,} points on the backs of walls are not")
        return {"walls_chosen": "faces", "walls_reason": why}
    why = (f"outline, because {survey_failed}; and the walls enclose no free space (openings up to --floor-close "
           f"{recipe.extrusion.floor_close_m:g} m closed), so every face is in the map and there is no floor")
    return {"walls_chosen": "outline", "walls_reason": why}


def _f32(a: FloatArray) -> FloatArray:
    """Values rounded to float32, as the PCD file holds them, kept as float64."""
    return np.asarray(a, dtype=np.float32).astype(np.float64)


def _stacked(parts: list[tuple[FloatArray, FloatArray]], solids: list[FloatArray],
             floor: tuple[FloatArray, FloatArray]) -> FloatArray:  # fmt: skip
    """The map's points in one array, in the order the build writes them: each class's 2D points at each of its
    levels (level by level, as :func:`extrude` makes them), the solids' points, then the floor."""
    n = sum(len(xy) * len(lv) for xy, lv in [*parts, floor]) + sum(len(p) for p in solids)
    out = np.empty((n, 3), dtype=np.float64)
    at = 0

    def put(xy: FloatArray, lv: FloatArray) -> None:
        nonlocal at
        for z in lv.tolist():
            out[at : at + len(xy), :2] = xy
            out[at : at + len(xy), 2] = z
            at += len(xy)

    for xy, lv in parts:
        put(xy, lv)
    for p in solids:
        out[at : at + len(p)] = p
        at += len(p)
    put(*floor)
    return out


ClassPoints = list[tuple[InkClass, FloatArray]]


def geometry_points(drawing: VectorDrawing, mode: WallMode, levels: FloatArray,
                    gap: float) -> tuple[ClassPoints, ClassPoints]:  # fmt: skip
    """The wall points of a geometry drawing, sampled on its exact lines: (x, y) of each class's strokes, to
    be extruded at the class's heights; and the (x, y, z) of its solids, cut at every level (a model holds its
    own heights). ``fill`` also fills closed outlines and filled areas; ``outline`` takes the lines only."""
    fill = mode is WallMode.FILL
    xy_parts: list[tuple[InkClass, FloatArray]] = []
    for cls in GEOMETRY_CLASSES:
        of_class = [s for s in drawing.strokes if s.cls is cls]
        if of_class:
            xy_parts.append((cls, sample_strokes(of_class, gap, fill)[0]))
    sections: list[tuple[InkClass, FloatArray]] = []
    solids = [s for s in drawing.solids if s.cls in GEOMETRY_CLASSES]
    if solids:
        from plan2pcd.io.ifc import section_solids_at

        per_class: dict[InkClass, list[FloatArray]] = {}
        # each level cut just inside the walls' height: the lowest just above it, the others just below (a
        # wall's top face at a level is cut at that level, as an extruded drawing has points there)
        cut_at = [float(z) + (1e-6 if i == 0 else -1e-6) for i, z in enumerate(levels)]
        for z, cut in zip(levels, section_solids_at(solids, cut_at), strict=True):
            for cls in GEOMETRY_CLASSES:
                xy, _ = sample_strokes([s for s in cut if s.cls is cls], gap, fill)
                if len(xy):
                    per_class.setdefault(cls, []).append(np.column_stack([xy, np.full(len(xy), z)]))
        sections = [(cls, np.concatenate(p)) for cls, p in per_class.items()]
    return xy_parts, sections


def _closed(walls: DrawingWalls, recipe: BuildRecipe) -> Mask:
    """A geometry drawing's raster with the gaps between the lines of a wall (up to the maximum wall
    thickness) closed: solid walls, for the free space inside the building."""
    k = max(1, round(recipe.preprocess.max_wall_thickness_m / walls.pixel_to_map.metres_per_pixel)) | 1
    return np.asarray(cv2.morphologyEx(walls.wall_mask, cv2.MORPH_CLOSE, np.ones((k, k), np.uint8)), dtype=np.uint8)


def _survey_mask(walls: DrawingWalls, recipe: BuildRecipe) -> Mask:
    """What the survey plans its poses in: the walls' ink (a geometry drawing's with its walls closed)."""
    return walls.parts[0][1] if walls.vector is None else _closed(walls, recipe)


def _exact_model(walls: DrawingWalls, recipe: BuildRecipe) -> Triangles | None:
    """A geometry drawing's own walls as triangles for the survey's rays (None: the ink's extruded cells):
    strokes as vertical faces over their class's heights, a model's solids as they are (windows left out: the
    wall's opening is the window)."""
    drawing = walls.vector
    if drawing is None:
        return None
    ext = recipe.extrusion
    spans = {cls: class_spans(cls, ext, ext.height_m) for cls in GEOMETRY_CLASSES}
    v, f = stroke_triangles([s for s in drawing.strokes if s.cls in GEOMETRY_CLASSES], spans)
    verts, faces, n = [v], [f], len(v)
    for solid in drawing.solids:
        if solid.cls in GEOMETRY_CLASSES and solid.cls is not InkClass.WINDOW:
            verts.append(solid.vertices + np.array([0.0, 0.0, ext.z_min_m]))
            faces.append(solid.faces + n)
            n += len(solid.vertices)
    return np.concatenate(verts), np.concatenate(faces)


def _cell_centres(cells: npt.NDArray[np.bool_], cell_px: float, offset: FloatArray,
                  to_map: PixelToMap) -> FloatArray:  # fmt: skip
    """Map points at the centres of the true cells of a grid of ``cell_px`` (the 2D voxel filter's)."""
    cy, cx = np.nonzero(cells)
    return to_map.apply((np.stack([cx, cy], axis=1) + 0.5) * cell_px + offset)


def building_model(walls: DrawingWalls, recipe: BuildRecipe) -> tuple[FloatArray, npt.NDArray[np.int64], FloatArray,
                                                                     float]:  # fmt: skip
    """The drawing's building as the survey models it, for simulated scans of it: the walls' cells extruded to the
    wall height, each other class in the map over its own heights (windows below the sill and above the head,
    furniture and machines to theirs), the floor and the ceiling; (vertices, triangles, occupancy grid, its cell
    in pixels)."""
    ext = recipe.extrusion
    return wall_model(_survey_mask(walls, recipe), walls.pixel_to_map, (walls.crop_px[0], walls.crop_px[1]),
                      ext.z_min_m, ext.height_m, ext.ceiling_m, _survey_parts(walls, ext))  # fmt: skip


def building_surface(walls: DrawingWalls, recipe: BuildRecipe, grid: FloatArray, cell: float) -> Surfaces:
    """Where the surfaces of :func:`building_model` (its ``grid`` of ``cell`` pixels) lie, as the survey puts them:
    an occupancy map's at its occupied cells' centres; a drawing's on its ink, within the cells."""
    offset = (walls.crop_px[0], walls.crop_px[1])
    z0 = recipe.extrusion.z_min_m
    if walls.free_mask is None:
        return ink_faces(_survey_mask(walls, recipe), _survey_parts(walls, recipe.extrusion), cell, walls.pixel_to_map,
                         offset, z0, recipe.extrusion.height_m, recipe.extrusion.ceiling_m)  # fmt: skip
    return CellCentres(grid, cell, walls.pixel_to_map, offset, z0)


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


def _facing_inside(walls: DrawingWalls, recipe: BuildRecipe, xy_parts: ClassPoints, sections: ClassPoints,
                   cell_px: float, offset: FloatArray, levels: FloatArray,
                   inside: npt.NDArray[np.bool_] | None = None, tall: Mask | None = None,
                   ) -> tuple[ClassPoints, ClassPoints, list[tuple[InkClass, FloatArray, FloatArray]], FloatArray,
                              dict[str, Any]]:  # fmt: skip
    """``--walls faces``: the wall points a robot inside the building sees, and the floor it stands on.

    The building's inside is found on the grid of the 2D voxel filter: an occupancy map's known free space, or
    the free space the walls enclose (openings up to ``floor_close_m`` closed; parts under 1 m2, or nowhere
    wider than the maximum wall thickness, left out). Wall points are kept in cells beside it, and where it lies
    farther than a wall's thickness (ink it says nothing of); dropped are the back faces of walls whose front
    faces the inside, which a LiDAR inside never sees. With both faces of a wall in one NDT voxel, its Gaussian
    lies inside the wall, off the face the scan sees.

    Furniture and machines in the map stand only to their own heights: a wall behind a counter is hidden below
    the counter's top and seen above it. So a point of a taller class that faces the inside only once the low
    classes up to some top are taken away is kept at its levels above that top (the lowest such top): returned on
    their own, as (class, 2D points, levels)."""
    to_map = walls.pixel_to_map
    cell_m = cell_px * to_map.metres_per_pixel
    inside = _building_inside(walls, recipe, cell_px) if inside is None else inside
    back = recipe.preprocess.max_wall_thickness_m / cell_m + 1.0
    ext = recipe.extrusion
    # The inside with the low classes up to each of their tops taken away, lowest top first: a wall that faces
    # it is seen above that top.
    tiers: list[tuple[npt.NDArray[np.bool_], float]] = []
    low = [(class_spans(cls, ext, ext.height_m)[-1][1], part) for cls, part in walls.parts if cls in LOW_CLASSES]
    if low and walls.vector is None:
        tops = sorted({t for t, _ in low})
        for top in tops:
            # the last tier takes every low class away: the taller classes' ink, made already for the outline
            if top == tops[-1] and tall is not None:
                mask = tall
            else:
                mask = _ink_without(walls, [part for t, part in low if t <= top])
            tiers.append((_inside_of(mask, recipe, cell_px, cell_m), top))
    hidden = above = 0

    def cells_of(xy: FloatArray) -> npt.NDArray[np.int64]:
        return np.floor((to_map.inverse(xy[:, :2]) - offset) / cell_px).astype(np.int64)

    def seen(xy: FloatArray) -> FloatArray:
        nonlocal hidden
        keep = facing_inside(cells_of(xy), inside, back)
        hidden += int((~keep).sum())
        return xy[keep]

    kept: ClassPoints = []
    raised = []  # points of walls behind furniture or machines, and the levels they are seen at
    for cls, xy in xy_parts:
        cells = cells_of(xy)
        keep = facing_inside(cells, inside, back)
        kept.append((cls, xy[keep]))
        unseen = ~keep
        class_levels = levels_in(levels, class_spans(cls, ext, float(levels[-1])))
        for tier, top in tiers if cls not in LOW_CLASSES else []:
            lv = class_levels[class_levels > top + 1e-9]
            high = unseen & facing_inside(cells, tier, back)  # hidden by low ink up to ``top``, seen above it
            if len(lv) and high.any():
                raised.append((cls, xy[high], lv))
                above += int(high.sum())
                unseen &= ~high
        hidden += int(unseen.sum())
    sections = [(cls, seen(pts)) for cls, pts in sections]
    floor_xy = _cell_centres(inside, cell_px, offset, to_map)
    figures = {"inside_m2": round(float(inside.sum()) * cell_m**2, 2), "hidden_face_points": hidden}
    if tiers:
        figures["faces_above_furniture_points"] = above
    return kept, sections, raised, floor_xy, figures


def _tall_mask(walls: DrawingWalls) -> Mask | None:
    """A drawing's ink in the map without its furniture and machines (None: it has none, or is geometry)."""
    low = [part for cls, part in walls.parts if cls in LOW_CLASSES]
    return _ink_without(walls, low) if low and walls.vector is None else None


def _ink_without(walls: DrawingWalls, parts: list[Mask]) -> Mask:
    """The drawing's ink in the map without the pixels of ``parts``."""
    ink = walls.wall_mask.copy()
    for part in parts:
        ink[part > 0] = 0
    return ink


def _building_inside(walls: DrawingWalls, recipe: BuildRecipe, cell_px: float) -> npt.NDArray[np.bool_]:
    """The building's inside on the grid of the 2D voxel filter (cells of ``cell_px``), as ``--walls faces``
    finds it: an occupancy map's known free space, or the free space the walls enclose."""
    cell_m = cell_px * walls.pixel_to_map.metres_per_pixel
    if walls.free_mask is not None:
        samples = voxel_grid_2d(walls.free_mask, cell_px)
        share = np.zeros(samples.grid_shape, dtype=np.float64)
        share[samples.cells[:, 1], samples.cells[:, 0]] = samples.counts / cell_px**2
        return np.asarray(share >= 0.5, dtype=np.bool_)  # cells mostly known free, as an occupancy map's floor
    return _inside_of(walls.wall_mask if walls.vector is None else _closed(walls, recipe), recipe, cell_px, cell_m)


def _inside_of(mask: Mask, recipe: BuildRecipe, cell_px: float, cell_m: float) -> npt.NDArray[np.bool_]:
    """The free space the ink of ``mask`` encloses, on the grid of the 2D voxel filter (cells of ``cell_px``)."""
    samples = voxel_grid_2d(mask, cell_px)
    occupied = np.zeros(samples.grid_shape, dtype=np.uint8)
    occupied[samples.cells[:, 1], samples.cells[:, 0]] = 1
    return building_inside(occupied, math.ceil(recipe.extrusion.floor_close_m / cell_m), 1.0 / cell_m**2,
                           recipe.preprocess.max_wall_thickness_m / cell_m)  # fmt: skip


def _floor_points(samples: CellSamples, recipe: BuildRecipe, offset: FloatArray, to_map: PixelToMap) -> FloatArray:
    occupied = np.zeros(samples.grid_shape, dtype=np.uint8)
    occupied[samples.cells[:, 1], samples.cells[:, 0]] = 1
    close = math.ceil(recipe.extrusion.floor_close_m / recipe.sampling.gap_m)
    inside = interior_cells(occupied, close)
    cy, cx = np.nonzero(inside)
    centres = (np.stack([cx, cy], axis=1) + 0.5) * samples.cell_px + offset
    return to_map.apply(centres)
