"""``build_map``: a drawing in, an NDT-ready PCD map (and its recipe) out.

The steps follow the paper: binarize the drawing, keep one point per cell of the 2D voxel grid filter, scale
to metres, upsample along walls to the gap, optionally randomize, repeat in height and write a PCD file. The
edits the recipe records (merged scans, region updates) are replayed on the points before they are written.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from plan2pcd.errors import ParameterError
from plan2pcd.export.preview import build_preview_png
from plan2pcd.geometry.calibration import PairResidual, PixelToMap, ScaleResult
from plan2pcd.io.outputs import check_writable, write_files_atomic
from plan2pcd.io.pcd import data_encoding, encode_pcd
from plan2pcd.pipeline.heap import heap_for_builds
from plan2pcd.pipeline.points import drawing_points
from plan2pcd.pipeline.replay import apply_merges, apply_updates
from plan2pcd.pipeline.walls import Progress, StepTimer
from plan2pcd.recipe.files import recipe_path_for, recipe_yaml
from plan2pcd.recipe.model import BuildRecipe
from plan2pcd.validation import revised

log = logging.getLogger(__name__)
FloatArray = npt.NDArray[np.float64]

STEPS = ("read", "walls", "classify", "sheet", "sample", "extrude", "merge", "write")


@dataclass(frozen=True)
class ScaleReport:
    metres_per_pixel: float
    source: str  # how the scale was given
    origin_px: tuple[float, float]  # the pixel that became the map origin
    pairs: list[PairResidual] = field(default_factory=list)  # the known lengths and how they fit


@dataclass(frozen=True)
class DrawingReport:
    format: str
    width_px: int
    height_px: int
    crop_px: tuple[int, int, int, int]
    exif_orientation: int = 1  # the EXIF orientation applied: the drawing's pixels are those of the upright image


# What each EXIF orientation does to the stored image to show it upright.
EXIF_TURNS = {2: "mirrored left to right", 3: "turned 180°", 4: "mirrored top to bottom",
              5: "mirrored and turned 90° anticlockwise", 6: "turned 90° clockwise",
              7: "mirrored and turned 90° clockwise", 8: "turned 90° anticlockwise"}  # fmt: skip


@dataclass
class BuildReport:
    """What a build found and measured; ``to_dict`` is what ``map.yaml`` and ``--json`` hold."""

    drawing: DrawingReport
    scale: ScaleReport
    figures: dict[str, Any]  # counts of each step; which ones depends on the wall mode (see docs)
    timings_s: dict[str, float]
    options_changed_from_recipe: list[str] = field(default_factory=list)
    map_sha256: str | None = None  # of the PCD file written

    def to_dict(self) -> dict[str, Any]:
        d = self.drawing
        out: dict[str, Any] = {
            "drawing": {"format": d.format, "width_px": d.width_px, "height_px": d.height_px,
                        "crop_px": list(d.crop_px)},
            "scale": {"metres_per_pixel": self.scale.metres_per_pixel, "source": self.scale.source,
                      "origin_px": list(self.scale.origin_px),
                      "pairs": [asdict(p) for p in self.scale.pairs]},
            "figures": self.figures,
            "timings_s": self.timings_s,
        }  # fmt: skip
        if d.exif_orientation != 1:
            out["drawing"]["exif_orientation"] = d.exif_orientation
            out["drawing"]["exif_applied"] = (
                f"{EXIF_TURNS.get(d.exif_orientation, 'turned')} by its EXIF orientation: every pixel position "
                "(pairs, crop, ignore, origin) is of the upright image"
            )
        if self.options_changed_from_recipe:
            out["options_changed_from_recipe"] = list(self.options_changed_from_recipe)
        if self.map_sha256 is not None:
            out["map_sha256"] = self.map_sha256
        return out


@dataclass
class BuildResult:
    """A built map: its points (as written, float32 precision), the 2D wall points and what was measured."""

    points: FloatArray  # (N, 3) metres, map frame
    wall_points_xy: FloatArray  # (M, 2) wall points before extrusion (after upsampling and jitter is 3D)
    pixel_to_map: PixelToMap
    scale: ScaleResult
    recipe: BuildRecipe
    report: BuildReport
    wall_mask: npt.NDArray[np.uint8] | None = None  # what was taken as wall, in the (cropped) drawing
    crop_offset_px: tuple[int, int] = (0, 0)
    map_path: Path | None = None
    recipe_path: Path | None = None
    preview_path: Path | None = None
    survey_poses_xy: FloatArray = field(default_factory=lambda: np.empty((0, 2)))  # --walls survey: LiDAR poses


def build_map(
    recipe: BuildRecipe | str | Path,
    output: str | Path | None = None,
    *,
    force: bool = False,
    preview: str | Path | None = None,
    progress: Progress | None = None,
    changed_options: Sequence[str] = (),
    **options: Any,
) -> BuildResult:
    """Build a PCD map from a drawing.

    ``recipe`` is a :class:`BuildRecipe`, or the drawing's path with the recipe's fields as keyword
    ``options`` (``build_map("plan.png", metres_per_pixel=0.02, gap_m=0.4)``). With ``output``, the map is
    written there (atomically; an existing file is kept unless ``force``) and its recipe beside it as
    ``<name>.yaml``; ``preview`` writes a PNG of what was taken as wall over the drawing. ``changed_options``
    names the options that changed a loaded recipe (the report records them).

    With glibc, the build's large arrays come from the heap and are reused from step to step
    (:mod:`plan2pcd.pipeline.heap`); memory the build freed goes back to the system when it ends.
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
    inputs = {Path(recipe.drawing).resolve()}
    if hit := [p for p in targets if p.resolve() in inputs]:
        raise ParameterError(f"{hit[0]} is the drawing itself and would be overwritten by the build "
                             "(a map's recipe is the map's name with .yaml): choose another output name")  # fmt: skip
    check_writable(targets, force)
    with heap_for_builds():
        return _built(recipe, out_path, preview_path, force, progress, changed_options)


def _built(recipe: BuildRecipe, out_path: Path | None, preview_path: Path | None, force: bool,
           progress: Progress | None, changed_options: Sequence[str]) -> BuildResult:  # fmt: skip
    step = StepTimer(progress)
    drawn = drawing_points(recipe, step)
    points = drawn.points
    merge_figures: list[dict[str, Any]] = []
    update_figures: list[dict[str, Any]] = []
    merges, updates = list(recipe.merges), list(recipe.updates)
    if recipe.merges or recipe.updates:
        with step("merge"):
            points, merge_figures, merges = apply_merges(points, recipe)
            points, update_figures, updates = apply_updates(points, recipe)
    # saved with the hashes of every file read, so that a rebuild refuses changed inputs
    saved_recipe = revised(recipe, drawing_sha256=drawn.drawing_sha256, merges=merges, updates=updates)
    info, scale, crop = drawn.info, drawn.scale, drawn.crop_px
    report = BuildReport(
        DrawingReport(info.format, info.width, info.height, crop, info.orientation),
        ScaleReport(scale.metres_per_pixel, scale.source, drawn.pixel_to_map.origin_px,
                    list(scale.residuals)),
        {
            "wall_pixels": drawn.wall_pixels,
            **drawn.figures,
            "points": len(points),
            "merged_scans": merge_figures,
            "updates": update_figures,
            "bounds_min": points.min(axis=0).round(4).tolist(),
            "bounds_max": points.max(axis=0).round(4).tolist(),
        },
        step.timings_s,
        list(changed_options),
    )  # fmt: skip
    result = BuildResult(points, drawn.wall_points_xy, drawn.pixel_to_map, scale, saved_recipe, report,
                         drawn.wall_mask, (crop[0], crop[1]), survey_poses_xy=drawn.survey_poses_xy)  # fmt: skip
    files: list[tuple[Path, bytes]] = []  # written as one: all of them, or none
    if out_path is not None or preview_path is not None:
        with step("write"):
            if out_path is not None:
                data = encode_pcd(points, recipe.output.format, _intensity(recipe, len(points)))
                report.figures["encoding"] = data_encoding(data)
                report.map_sha256 = hashlib.sha256(data).hexdigest()
                rpath = recipe_path_for(out_path)
                files += [(out_path, data), (rpath, recipe_yaml(saved_recipe, report.to_dict(), rpath).encode())]
                result.map_path, result.recipe_path = out_path, rpath
            if preview_path is not None:
                labels = drawn.ink_classes.labels if drawn.ink_classes is not None else None
                png = build_preview_png(drawn.preview_image(), result.wall_mask, result.wall_points_xy,
                                        result.pixel_to_map, result.crop_offset_px, result.survey_poses_xy,
                                        labels)  # fmt: skip
                files.append((preview_path, png))
                result.preview_path = preview_path
            write_files_atomic(files, force)
    log.info("built %d points from %s", len(points), recipe.drawing)
    return result


def _intensity(recipe: BuildRecipe, n: int) -> npt.NDArray[np.float32] | None:
    if recipe.output.intensity is None:
        return None
    return np.full(n, recipe.output.intensity, dtype=np.float32)
