"""``build_map``: a drawing in, an NDT-ready PCD map (and its recipe) out.

The steps follow the paper: binarize the drawing, keep one point per cell of the 2D voxel grid filter, scale
to metres, upsample along walls to the gap, optionally randomize, repeat in height and write a PCD file.
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from plan2pcd import __version__
from plan2pcd.calibration import PairMeasurement, PixelToMap, ScaleResult, scale_from_dpi, scale_from_pairs
from plan2pcd.drawing import (
    Binarization,
    WallMode,
    binarize,
    check_wall_fraction,
    clear_regions,
    outline,
    remove_small_components,
    remove_thin_strokes,
    select_colour,
    to_grey,
)
from plan2pcd.errors import InputError, ParameterError
from plan2pcd.extrude import extrude, interior_cells, z_levels
from plan2pcd.imageio import file_sha256, probe, read_drawing
from plan2pcd.outputs import check_writable, write_atomic
from plan2pcd.pcd import data_encoding, encode_pcd
from plan2pcd.recipe import BuildRecipe, Scale
from plan2pcd.sampling import cell_links, jitter, upsample_links, voxel_grid_2d

log = logging.getLogger(__name__)
FloatArray = npt.NDArray[np.float64]
Progress = Callable[[str], None]

STEPS = ("read", "walls", "sample", "extrude", "merge", "write")


@dataclass
class BuildResult:
    """A built map: its points (as written, float32 precision), the 2D wall points and what was measured."""

    points: FloatArray  # (N, 3) metres, map frame
    wall_points_xy: FloatArray  # (M, 2) wall points before extrusion (after upsampling and jitter is 3D)
    pixel_to_map: PixelToMap
    scale: ScaleResult
    recipe: BuildRecipe
    report: dict[str, Any] = field(default_factory=dict)
    wall_mask: npt.NDArray[np.uint8] | None = None  # what was taken as wall, in the (cropped) drawing
    crop_offset_px: tuple[int, int] = (0, 0)
    map_path: Path | None = None
    recipe_path: Path | None = None
    preview_path: Path | None = None


def recipe_path_for(map_path: Path) -> Path:
    """Where the recipe of a map is saved: beside it, same name, ``.yaml``."""
    return map_path.with_suffix(".yaml")


def build_map(
    recipe: BuildRecipe | str | Path,
    output: str | Path | None = None,
    *,
    force: bool = False,
    preview: str | Path | None = None,
    progress: Progress | None = None,
    **options: Any,
) -> BuildResult:
    """Build a PCD map from a drawing.

    ``recipe`` is a :class:`BuildRecipe`, or the drawing's path with the recipe's fields as keyword
    ``options`` (``build_map("plan.png", metres_per_pixel=0.02, gap_m=0.4)``). With ``output``, the map is
    written there (atomically; an existing file is kept unless ``force``) and its recipe beside it as
    ``<name>.yaml``; ``preview`` writes a PNG of what was taken as wall over the drawing.
    """
    if not isinstance(recipe, BuildRecipe):
        recipe = BuildRecipe.create(recipe, **options)
    elif options:
        raise ParameterError("give options either in the recipe or as keywords, not both")
    out_path = Path(output) if output is not None else None
    preview_path = Path(preview) if preview is not None else None
    targets = [p for p in (out_path, out_path and recipe_path_for(out_path), preview_path) if p is not None]
    if len({p.resolve() for p in targets}) < len(targets):
        raise ParameterError("the map, its recipe and the preview must be three different files")
    check_writable(targets, force)
    timings: dict[str, float] = {}

    @contextmanager
    def step(name: str) -> Iterator[None]:
        if progress is not None:
            progress(name)
        t0 = time.perf_counter()
        yield
        timings[name] = round(time.perf_counter() - t0, 4)

    drawing = Path(recipe.drawing)
    with step("read"):
        info = probe(drawing)
        digest = file_sha256(drawing)
        if recipe.drawing_sha256 is not None and recipe.drawing_sha256 != digest:
            raise InputError(
                f"{drawing} has changed since the recipe was written (sha256 {digest[:12]}..., "
                f"the recipe says {recipe.drawing_sha256[:12]}...)"
            )
        pre = recipe.preprocess
        crop = pre.crop or (0, 0, info.width, info.height)
        _check_rect_in_image(crop, info.width, info.height, "crop")
        image = read_drawing(drawing, colour=pre.wall_color is not None)
        x0, y0, x1, y1 = crop
        image = image[y0:y1, x0:x1]
    with step("walls"):
        mask = wall_mask(image, recipe, offset=(x0, y0))
        wall_pixels = check_wall_fraction(mask)
        scale = resolve_scale(recipe.scale, (info.width, info.height))
        origin = recipe.scale.origin_px if recipe.scale.origin_px is not None else (float(x0), float(y1))
        to_map = PixelToMap(scale.metres_per_pixel, origin, recipe.scale.rotate_deg)
        surface = outline(mask) if recipe.sampling.walls is WallMode.OUTLINE else mask
    gap = recipe.sampling.gap_m
    figures: dict[str, Any] = {}
    if recipe.sampling.walls is WallMode.SURVEY:
        from plan2pcd.survey import survey_points

        with step("sample"):
            points, figures = survey_points(mask, to_map, (x0, y0), recipe)
            points = jitter(points, recipe.sampling.jitter_m, recipe.sampling.seed)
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
    merge_figures: list[dict[str, Any]] = []
    update_figures: list[dict[str, Any]] = []
    if recipe.merges or recipe.updates:
        with step("merge"):
            points, merge_figures = apply_merges(points, recipe)
            if recipe.updates:
                from plan2pcd.update import apply_updates

                points, update_figures = apply_updates(points, recipe)
    merges = [
        m.model_copy(update={"scan_sha256": f["sha256"]}) for m, f in zip(recipe.merges, merge_figures, strict=True)
    ]
    saved_recipe = recipe.model_copy(update={"drawing_sha256": digest, "merges": merges})
    if update_figures:  # the steps with the hashes of their files
        saved_recipe = saved_recipe.model_copy(update={"updates": [f.pop("step") for f in update_figures]})
    report: dict[str, Any] = {
        "drawing": {"format": info.format, "width_px": info.width, "height_px": info.height, "crop_px": list(crop)},
        "scale": {
            "metres_per_pixel": scale.metres_per_pixel,
            "source": scale.source,
            "origin_px": list(origin),
            "pairs": [
                {"length_m": r.length_m, "pixels": r.pixels, "scaled_m": r.scaled_m, "residual_m": r.residual_m}
                for r in scale.residuals
            ],
        },
        "figures": {
            "wall_pixels": wall_pixels,
            **figures,
            "points": len(points),
            "merged_scans": merge_figures,
            "updates": update_figures,
            "bounds_min": points.min(axis=0).round(4).tolist(),
            "bounds_max": points.max(axis=0).round(4).tolist(),
        },
        "timings_s": timings,
    }
    result = BuildResult(points, wall_xy, to_map, scale, saved_recipe, report, mask, (x0, y0))
    if out_path is not None:
        with step("write"):
            data = encode_pcd(points, recipe.output.format, _intensity(recipe, len(points)))
            write_atomic(out_path, data, force)
            report["figures"]["encoding"] = data_encoding(data)
            report["map_sha256"] = hashlib.sha256(data).hexdigest()
            rpath = recipe_path_for(out_path)
            write_atomic(rpath, recipe_yaml(saved_recipe, report, rpath).encode("utf-8"), force)
        result.map_path, result.recipe_path = out_path, rpath
    if preview_path is not None:
        from plan2pcd.preview import write_preview

        write_preview(preview_path, image, result, force)
        result.preview_path = preview_path
    log.info("built %d points from %s", len(points), drawing)
    return result


def apply_merges(points: FloatArray, recipe: BuildRecipe) -> tuple[FloatArray, list[dict[str, Any]]]:
    """Merge the recipe's scans into the map points, each at its recorded pose."""
    from plan2pcd.merge import merge_points

    figures = []
    for m in recipe.merges:
        scan_map, digest = placed_scan(m, recipe)
        out = merge_points(points, scan_map, recipe.sampling.gap_m, m.keyframe_radius_m, m.replace_footprint,
                           recipe.extrusion.z_min_m)  # fmt: skip
        points = out.points
        figures.append({"scan": str(m.scan), "sha256": digest, "added": out.added,
                        "keyframe_dropped": out.keyframe_dropped, "map_removed": out.map_removed})  # fmt: skip
    return points, figures


def placed_scan(m: Any, recipe: BuildRecipe) -> tuple[FloatArray, str]:
    """A recipe's merged scan, read (its file checked against the recorded hash) and put at its pose."""
    from plan2pcd.scans import read_scan
    from plan2pcd.transforms import check_transform, transform_points

    digest = file_sha256(Path(m.scan))
    if m.scan_sha256 is not None and m.scan_sha256 != digest:
        raise InputError(f"{m.scan} has changed since the recipe was written (sha256 {digest[:12]}...)")
    scan = read_scan(m.scan, m.units, m.up, mesh_spacing_m=recipe.sampling.gap_m / 2, seed=m.mesh_seed)
    return transform_points(check_transform(m.T_map_scan, "T_map_scan"), scan.points), digest


def wall_mask(
    image: npt.NDArray[np.uint8], recipe: BuildRecipe, offset: tuple[int, int] = (0, 0)
) -> npt.NDArray[np.uint8]:
    """The wall-ink mask of a (cropped) drawing, by the recipe's preprocessing. Pure."""
    pre = recipe.preprocess
    if pre.wall_color is not None:
        mask = select_colour(image, pre.wall_color, pre.color_tolerance)
    else:
        mask = binarize(
            to_grey(image),
            Binarization(pre.binarization),
            threshold=pre.threshold,
            block_size_px=pre.block_size_px,
            adaptive_offset=pre.adaptive_offset,
            invert=pre.invert,
        )
    mask = clear_regions(mask, pre.ignore, offset)
    mask = remove_thin_strokes(mask, pre.min_thickness_px)
    return remove_small_components(mask, pre.min_area_px)


def resolve_scale(spec: Scale, image_size: tuple[int, int]) -> ScaleResult:
    """Metres per pixel from the recipe's scale section (``image_size``: width, height of the drawing)."""
    if spec.metres_per_pixel is not None:
        return ScaleResult(spec.metres_per_pixel, "metres per pixel")
    if spec.dpi is not None and spec.drawing_scale is not None:
        return scale_from_dpi(spec.dpi, spec.drawing_scale)
    pairs = [PairMeasurement(p.p1_px, p.p2_px, p.length_m) for p in spec.pairs]
    return scale_from_pairs(pairs, image_size)


def _check_rect_in_image(rect: tuple[int, int, int, int], w: int, h: int, name: str) -> None:
    x0, y0, x1, y1 = rect
    if not (0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h):
        raise ParameterError(f"{name} region {x0},{y0},{x1},{y1} is outside the {w} x {h} px drawing")


def _floor_points(samples: Any, recipe: BuildRecipe, offset: FloatArray, to_map: PixelToMap) -> FloatArray:
    occupied = np.zeros(samples.grid_shape, dtype=np.uint8)
    occupied[samples.cells[:, 1], samples.cells[:, 0]] = 1
    close = math.ceil(recipe.extrusion.floor_close_m / recipe.sampling.gap_m)
    inside = interior_cells(occupied, close)
    cy, cx = np.nonzero(inside)
    centres = (np.stack([cx, cy], axis=1) + 0.5) * samples.cell_px + offset
    return to_map.apply(centres)


def _intensity(recipe: BuildRecipe, n: int) -> npt.NDArray[np.float32] | None:
    if recipe.output.intensity is None:
        return None
    return np.full(n, recipe.output.intensity, dtype=np.float32)


def _relative(path: Path, recipe_path: Path) -> str:
    try:
        return os.path.relpath(path.resolve(), recipe_path.resolve().parent)
    except ValueError:  # another drive on Windows
        return str(path.resolve())


def recipe_yaml(recipe: BuildRecipe, report: dict[str, Any], recipe_path: Path) -> str:
    """The text of ``map.yaml``: the recipe (drawing path relative to the file where possible) and the report."""
    data: dict[str, Any] = recipe.to_yaml_dict()
    data["drawing"] = _relative(Path(recipe.drawing), recipe_path)
    for m, d in zip(recipe.merges, data["merges"], strict=True):
        d["scan"] = _relative(Path(m.scan), recipe_path)
    for u, d in zip(recipe.updates, data["updates"], strict=True):
        if u.drawing is not None:
            d["drawing"] = _relative(Path(u.drawing), recipe_path)
        if u.scan is not None:
            d["scan"]["scan"] = _relative(Path(u.scan.scan), recipe_path)
    doc = {"plan2pcd": __version__, "recipe": data, "report": report}
    header = "# plan2pcd build recipe and report. Rebuild the map with: plan2pcd build --recipe THIS_FILE -o MAP.pcd\n"
    return header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=110)
