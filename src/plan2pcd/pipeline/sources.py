"""Drawings that are not images of a plan: ROS occupancy maps, DXF files, PDF pages and IFC models.

Each is read by its own reader into what the rest of a build takes (:class:`DrawingWalls`): the wall ink on a
pixel grid in the map frame (for the preview, the floor, the survey's free space and the Nav2 map) and, for
geometry, the exact strokes and solids the wall points are sampled from.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from plan2pcd.drawing.classify import InkClasses
from plan2pcd.drawing.extrude import outer_walls
from plan2pcd.drawing.vectors import raster_frame, rasterize
from plan2pcd.errors import DrawingError, InputError
from plan2pcd.geometry.calibration import PixelToMap, ScaleResult
from plan2pcd.geometry.vector import Stroke, VectorDrawing
from plan2pcd.io.images import DrawingInfo, file_sha256, probe, read_drawing
from plan2pcd.io.occupancy import occupancy_cells, read_occupancy_yaml
from plan2pcd.modes import DrawingKind, InkClass, InsideClass, drawing_kind
from plan2pcd.pipeline.walls import DrawingWalls, StepTimer
from plan2pcd.recipe.files import crop_of, resolve_scale
from plan2pcd.recipe.model import BuildRecipe

if TYPE_CHECKING:
    from plan2pcd.io.pdf import PdfPage

Mask = npt.NDArray[np.uint8]
FloatArray = npt.NDArray[np.float64]
PDF_POINT_M = 0.0254 / 72
# The classes of a geometry drawing that are in the map (each at its heights); doors are open, and text,
# dimensions, dashed lines and hatching are not built.
GEOMETRY_CLASSES = (InkClass.WALL, InkClass.COLUMN, InkClass.WINDOW, InkClass.FURNITURE, InkClass.MACHINE)
RASTER_M = 0.05  # the raster of a geometry drawing: at most this, at most half the gap
RASTER_MAX_PX = 64_000_000
SECTION_HEIGHTS_M = (0.2, 1.0, 2.0)  # a model's walls seen in plan: cut at these heights above its floor


def checked_sha256(recipe: BuildRecipe, *paths: Path) -> str:
    """The SHA-256 of the recipe's drawing (of the drawing's and ``paths``' hashes together, when a drawing is
    a YAML beside its image), refused when the recipe recorded another."""
    drawing = Path(recipe.drawing)
    if not drawing.is_file():
        raise InputError(f"drawing not found: {drawing}" if not drawing.exists() else
                         f"expected a drawing file, got a directory: {drawing}")  # fmt: skip
    digest = file_sha256(drawing)
    if paths:
        digest = hashlib.sha256("".join([digest, *(file_sha256(p) for p in paths)]).encode()).hexdigest()
    if recipe.drawing_sha256 is not None and recipe.drawing_sha256 != digest:
        raise InputError(
            f"{drawing} has changed since the recipe was written (sha256 {digest[:12]}..., "
            f"the recipe says {recipe.drawing_sha256[:12]}...)"
        )
    return digest


# --- ROS occupancy maps ------------------------------------------------------------------------------------


def occupancy_walls(recipe: BuildRecipe, step: StepTimer) -> DrawingWalls:
    """An occupancy map's walls (its occupied cells) and free cells, in the map_server frame: a cell's centre at
    ``origin + resolution * (index + 0.5)``, rows counted from the bottom of the image."""
    path = Path(recipe.drawing)
    with step("read"):
        meta = read_occupancy_yaml(path)
        info = probe(meta.image)
        digest = checked_sha256(recipe, meta.image)
        grey = read_drawing(meta.image)
        h, w = grey.shape[:2]
        x0, y0, x1, y1 = crop = crop_of(recipe, w, h)
        res = meta.resolution_m
        to_map = PixelToMap(res, (-meta.origin[0] / res, h + meta.origin[1] / res))
        scale = ScaleResult(res, f"map YAML resolution {res:g} m per cell")
    with step("walls"):
        occupied, free = occupancy_cells(grey, meta)
        for ax0, ay0, ax1, ay1 in recipe.preprocess.ignore:
            occupied[ay0:ay1, ax0:ax1] = 0
            free[ay0:ay1, ax0:ax1] = 0
        occupied, free = occupied[y0:y1, x0:x1].copy(), free[y0:y1, x0:x1].copy()
        n_occ, n_free = int(occupied.sum()), int(free.sum())
        if n_occ == 0:
            raise DrawingError(f"{path}: the map has no occupied cells (free {n_free:,}, unknown "
                               f"{occupied.size - n_free:,}): expected walls darker than occupied_thresh "
                               f"{meta.occupied_thresh:g} (or negate: 1 for a map of light walls)")  # fmt: skip
    figures: dict[str, Any] = {"map_yaml": meta.to_dict(), "occupied_cells": n_occ, "free_cells": n_free,
                               "unknown_cells": int(occupied.size - n_occ - n_free)}  # fmt: skip
    info = DrawingInfo(meta.image, f"occupancy map ({info.format})", info.width, info.height, info.mode)
    parts: list[tuple[InkClass, Mask]] = [(InkClass.WALL, occupied)]
    classes = None
    if recipe.preprocess.occupied_inside is not InsideClass.WALLS:
        with step("walls"):
            parts, classes = _inside_apart(occupied, recipe, res)
        figures["outer_wall_cells"] = int(parts[0][1].sum())
        figures["inside_cells"] = n_occ - figures["outer_wall_cells"]
    return DrawingWalls(grey[y0:y1, x0:x1], occupied, n_occ, to_map, scale, crop, info, digest, classes,
                        parts=parts, free_mask=free, source=figures)  # fmt: skip


def _inside_apart(occupied: Mask, recipe: BuildRecipe, res: float) -> tuple[list[tuple[InkClass, Mask]], InkClasses]:
    """An occupancy map's occupied cells as its outer walls (within the envelope depth of the outside, openings up
    to ``--floor-close`` closed) and those inside the building, of the class ``--occupied-inside``."""
    pre = recipe.preprocess
    close = max(1, round(recipe.extrusion.floor_close_m / res))
    outer = outer_walls(occupied, close, pre.envelope_m / res)
    inside = occupied & (1 - outer)
    cls = pre.occupied_inside.ink_class
    labels = np.where(outer > 0, InkClass.WALL.code, np.where(inside > 0, cls.code, 0)).astype(np.uint8)
    counts = {c: n for c, n in [(InkClass.WALL, int(outer.sum())), (cls, int(inside.sum()))] if n}
    parts = [(InkClass.WALL, outer)] + ([(cls, inside)] if counts.get(cls) else [])
    return parts, InkClasses(labels, counts, paired_fill_px=0, work_px=1)


# --- PDF pages ---------------------------------------------------------------------------------------------


def check_pdf(recipe: BuildRecipe) -> PdfPage:
    """The recipe's PDF page: readable, present, and vector or scanned."""
    from plan2pcd.io.pdf import probe_pdf

    checked_sha256(recipe)
    return probe_pdf(Path(recipe.drawing), recipe.source.page)


def _pdf_metres_per_point(recipe: BuildRecipe, width_pt: float, height_pt: float) -> ScaleResult:
    """Metres per PDF point (1/72 inch) by the recipe's scale: a 1:N plot, or pairs in page points."""
    sc = recipe.scale
    if sc.drawing_scale is not None:
        return ScaleResult(PDF_POINT_M * sc.drawing_scale, f"1:{sc.drawing_scale:g} on the PDF page")
    if sc.pairs or sc.area is not None:
        # Page points are the pixels of a page of width_pt x height_pt.
        res = resolve_scale(sc, (math.ceil(width_pt), math.ceil(height_pt)))
        return ScaleResult(res.metres_per_pixel, res.source + " (page points)", res.residuals)
    assert sc.metres_per_pixel is not None
    return ScaleResult(sc.metres_per_pixel, "metres per page point")


def scanned_pdf_page(recipe: BuildRecipe, page: PdfPage) -> tuple[npt.NDArray[np.uint8], DrawingInfo, str,
                                                                  PixelToMap, ScaleResult,
                                                                  tuple[int, int, int, int]]:  # fmt: skip
    """A scanned PDF page as an image for the image path: its embedded image at its own resolution (or the
    page rasterized at ``--dpi``), and its frame by the recipe's scale."""
    from plan2pcd.io.pdf import read_pdf_image

    path = Path(recipe.drawing)
    rgb, dpi = read_pdf_image(path, page=recipe.source.page, dpi=recipe.scale.dpi)
    image = np.ascontiguousarray(rgb[:, :, ::-1]) if recipe.preprocess.reads_colour else \
        np.asarray(rgb.mean(axis=2).round(), dtype=np.uint8)  # fmt: skip
    h, w = image.shape[:2]
    per_pt = _pdf_metres_per_point(recipe, page.width_pt, page.height_pt)
    px_per_pt = dpi / 72.0
    scale = ScaleResult(per_pt.metres_per_pixel / px_per_pt, f"{per_pt.source}, page image at {dpi:g} dpi",
                        per_pt.residuals)  # fmt: skip
    x0, y0, x1, y1 = crop = crop_of(recipe, w, h)
    origin, origin_px = recipe.source.origin, recipe.scale.origin_px or (float(x0), float(y1))
    if origin is not None:  # in page points, from the page's bottom-left corner
        origin_px = (origin[0] * px_per_pt, h - origin[1] * px_per_pt)
    info = DrawingInfo(path, "PDF (scanned page)", w, h, "RGB")
    digest = checked_sha256(recipe)
    to_map = PixelToMap(scale.metres_per_pixel, origin_px, recipe.scale.rotate_deg)
    return image[y0:y1, x0:x1], info, digest, to_map, scale, crop


# --- geometry: DXF, vector PDF, IFC --------------------------------------------------------------------------


def read_geometry(recipe: BuildRecipe) -> VectorDrawing:
    """The recipe's DXF file, vector PDF page or IFC model as strokes (and solids) in map metres."""
    path, src, pre = Path(recipe.drawing), recipe.source, recipe.preprocess
    kind = drawing_kind(path)
    if kind is DrawingKind.DXF:
        from plan2pcd.io.dxf import read_dxf

        layers = {c.ink_class: list(p) for c, p in src.layers.items()}
        return read_dxf(path, units=src.units, layers=layers, origin=src.origin or (0.0, 0.0),
                        paper_space=src.paper_space)  # fmt: skip
    if kind is DrawingKind.IFC:
        from plan2pcd.io.ifc import read_ifc

        return read_ifc(path, storey=src.storey, origin=src.origin or (0.0, 0.0))
    from plan2pcd.io.pdf import probe_pdf, read_pdf_vector

    page = probe_pdf(path, src.page)
    per_pt = _pdf_metres_per_point(recipe, page.width_pt, page.height_pt)
    classes = {c.ink_class: rgb for c, rgb in pre.classes.items()}
    # --origin is in PDF user space (points from the shown page's bottom-left corner, y up), the reader's from
    # its top-left corner, y down
    origin = None if src.origin is None else (src.origin[0], page.height_pt - src.origin[1])
    return read_pdf_vector(path, page=src.page, metres_per_point=per_pt.metres_per_pixel, classes=classes,
                           color_tolerance=pre.color_tolerance, max_wall_thickness_m=pre.max_wall_thickness_m,
                           origin_pt=origin, units_words=f"page points at {per_pt.source}",
                           layers={c.ink_class: list(p) for c, p in src.layers.items()})  # fmt: skip


def plan_strokes(drawing: VectorDrawing) -> list[Stroke]:
    """The drawing's strokes, and its solids cut at the heights of :data:`SECTION_HEIGHTS_M` (a model seen in
    plan, for the raster)."""
    strokes = list(drawing.strokes)
    if drawing.solids:
        from plan2pcd.io.ifc import section_solids_at

        for cut in section_solids_at(drawing.solids, SECTION_HEIGHTS_M):
            strokes += cut
    return strokes


def raster_resolution(lo: FloatArray, hi: FloatArray, gap_m: float) -> float:
    """The raster's metres per pixel: :data:`RASTER_M` or half the gap, coarser if the drawing would take more
    than :data:`RASTER_MAX_PX` pixels."""
    res = min(RASTER_M, gap_m / 2)
    area = float(np.prod(hi - lo + 2.0))
    return max(res, math.sqrt(area / RASTER_MAX_PX))


def plain(value: Any) -> Any:
    """A reader's figures as plain data for the report's YAML and JSON: numpy numbers and arrays, tuples and
    paths as Python numbers, lists and strings."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, "value") and isinstance(value.value, str):  # an enum
        return value.value
    return value


def _counts(strokes: Sequence[Stroke]) -> dict[str, int]:
    out: dict[str, int] = {}
    for s in strokes:
        out[s.cls.value] = out.get(s.cls.value, 0) + 1
    return dict(sorted(out.items()))


def vector_walls(recipe: BuildRecipe, step: StepTimer) -> DrawingWalls:
    """A geometry drawing's walls: its strokes of the classes in the map, and their raster."""
    path = Path(recipe.drawing)
    with step("read"):
        digest = checked_sha256(recipe)
        drawing = read_geometry(recipe)
    with step("walls"):
        strokes = plan_strokes(drawing)
        in_map = [s for s in strokes if s.cls in GEOMETRY_CLASSES]
        if not in_map:
            found = ", ".join(f"{k} {n:,}" for k, n in _counts(strokes).items()) or "none"
            where = ""
            if layers := drawing.figures.get("layers"):
                where = "; layers: " + ", ".join(f"{name} ({v.get('entities', 0):,})" for name, v in layers.items())
            raise DrawingError(
                f"{path}: no walls, columns, windows, furniture or machines found (lines by class: {found}{where}): "
                "expected wall geometry; give a layer's class with --layer walls=PATTERN"
            )
        lo, hi = np.min([s.xy.min(axis=0) for s in in_map], axis=0), np.max([s.xy.max(axis=0) for s in in_map], axis=0)
        res = raster_resolution(lo, hi, recipe.sampling.gap_m)
        to_map, w, h = raster_frame(lo, hi, res, margin_m=1.0)
        parts: list[tuple[InkClass, Mask]] = []
        for cls in GEOMETRY_CLASSES:
            of_class = [s for s in in_map if s.cls is cls]
            if of_class or cls is InkClass.WALL:
                parts.append((cls, rasterize(of_class, to_map, w, h, fill=False)))
        mask = parts[0][1].copy()
        for _, m in parts[1:]:
            mask |= m
        image = np.full((h, w), 255, dtype=np.uint8)  # the rest of the ink is drawn grey for a preview only
        image[mask > 0] = 0
    scale = ScaleResult(res, f"{drawing.units}; drawn at {res:g} m per pixel for the preview and the free space")
    source = {"format": drawing.format, "units": drawing.units, "metres_per_unit": drawing.metres_per_unit,
              "raster_m_per_px": res, "strokes": _counts(drawing.strokes),
              "solids": _counts([Stroke(s.cls, np.zeros((2, 2))) for s in drawing.solids]),
              **plain(drawing.figures)}  # fmt: skip
    info = DrawingInfo(path, drawing.format, w, h, "geometry")
    return DrawingWalls(image, mask, int(mask.sum()), to_map, scale, (0, 0, w, h), info, digest, parts=parts,
                        vector=drawing, source=source,
                        grey_strokes=[s for s in strokes if s.cls not in GEOMETRY_CLASSES])  # fmt: skip
