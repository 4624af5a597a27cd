"""Replaying the edits a recipe records (merged scans, region updates) on a drawing's points, in their order.

Each edit was found once (a registration, a region the user drew) and is replayed exactly: the files it reads
are checked against the hashes recorded with it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from plan2pcd.edits.merging import merge_points
from plan2pcd.edits.region import RegionUpdate, inside, update_points
from plan2pcd.errors import InputError, ParameterError
from plan2pcd.geometry.transforms import check_transform, transform_points
from plan2pcd.io.images import file_sha256
from plan2pcd.io.scans import read_scan
from plan2pcd.modes import UpdateAction
from plan2pcd.pipeline.points import drawing_points
from plan2pcd.recipe.model import BuildRecipe, MergeStep, UpdateStep
from plan2pcd.validation import revised

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class MapFrame:
    """What an edit needs to know of the map it changes: its point spacing and its floor height."""

    gap_m: float
    z_min_m: float

    @classmethod
    def of(cls, recipe: BuildRecipe) -> MapFrame:
        return cls(recipe.sampling.gap_m, recipe.extrusion.z_min_m)


def placed_scan(step: MergeStep, gap_m: float) -> tuple[FloatArray, str]:
    """A recorded scan, read (its file checked against the recorded hash) and put at its pose in the map."""
    if not Path(step.scan).is_file():
        raise InputError(f"the recipe's merge step names the scan {step.scan}, which is not there: expected the "
                         "scan file the map was merged from (restore it, or rebuild without that step)")  # fmt: skip
    digest = file_sha256(Path(step.scan))
    if step.scan_sha256 is not None and step.scan_sha256 != digest:
        raise InputError(f"{step.scan} has changed since the recipe was written (sha256 {digest[:12]}...)")
    scan = read_scan(step.scan, step.units, step.up, mesh_spacing_m=gap_m / 2, seed=step.mesh_seed)
    return transform_points(check_transform(step.T_map_scan, "T_map_scan"), scan.points), digest


def apply_merges(points: FloatArray, recipe: BuildRecipe) -> tuple[FloatArray, list[dict[str, Any]], list[MergeStep]]:
    """Merge the recipe's scans into the map points, each at its recorded pose; the steps with their hashes."""
    frame = MapFrame.of(recipe)
    figures, steps = [], []
    for m in recipe.merges:
        scan_map, digest = placed_scan(m, frame.gap_m)
        out = merge_points(points, scan_map, frame.gap_m, m.keyframe_radius_m, m.replace_footprint, frame.z_min_m)
        points = out.points
        figures.append({"scan": str(m.scan), "sha256": digest, "added": out.added,
                        "keyframe_dropped": out.keyframe_dropped, "map_removed": out.map_removed})  # fmt: skip
        steps.append(revised(m, scan_sha256=digest))
    return points, figures, steps


def apply_update(
    points: FloatArray, step: UpdateStep, frame: MapFrame, recipe: BuildRecipe | None = None
) -> tuple[FloatArray, dict[str, Any], UpdateStep]:
    """Replay one update on map points: the points, its figures and the step with the hashes of its files.

    A drawing update rebuilds its region from the updated drawing by ``recipe`` (the map's own)."""
    if step.action is UpdateAction.MERGE:
        assert step.scan is not None  # the recipe model's rule
        scan_map, digest = placed_scan(step.scan, frame.gap_m)
        out = merge_points(points, scan_map, frame.gap_m, step.scan.keyframe_radius_m, step.scan.replace_footprint,
                           frame.z_min_m)  # fmt: skip
        done = revised(step, scan=revised(step.scan, scan_sha256=digest))
        return out.points, {"action": step.action.value, "added": out.added, "removed": out.map_removed}, done
    poly = np.asarray(step.region_m, dtype=np.float64)
    if step.action is UpdateAction.REMOVE:
        res = update_points(points, poly, None, check_overlap=False)
        done = step
    elif step.action is UpdateAction.DRAWING:
        assert step.drawing is not None
        if recipe is None:
            raise ParameterError("a drawing update needs the map's recipe (its scale and cleanup)")
        if not Path(step.drawing).is_file():
            raise InputError(f"the recipe's update step names the drawing {step.drawing}, which is not there: "
                             "expected the updated drawing the region was rebuilt from")  # fmt: skip
        digest = file_sha256(Path(step.drawing))
        if step.drawing_sha256 is not None and step.drawing_sha256 != digest:
            raise InputError(f"{step.drawing} has changed since the recipe was written (sha256 {digest[:12]}...)")
        sub = revised(recipe, drawing=Path(step.drawing), drawing_sha256=None, merges=[], updates=[])
        res = update_points(points, poly, drawing_points(sub).points, check_overlap=False)
        done = revised(step, drawing_sha256=digest)
    else:  # a scan inserted inside the region, without the points that duplicate the map
        assert step.scan is not None
        scan_map, digest = placed_scan(step.scan, frame.gap_m)
        region = inside(points, poly)
        merged = merge_points(points[region], scan_map[inside(scan_map, poly)], frame.gap_m,
                              step.scan.keyframe_radius_m, step.scan.replace_footprint, frame.z_min_m)  # fmt: skip
        res = RegionUpdate(np.concatenate([points[~region], merged.points]), merged.map_removed, merged.added,
                           int((~region).sum()))  # fmt: skip
        done = revised(step, scan=revised(step.scan, scan_sha256=digest))
    pts = res.points.astype(np.float32).astype(np.float64)
    return pts, {"action": step.action.value, "removed": res.removed, "added": res.added}, done


def apply_updates(points: FloatArray, recipe: BuildRecipe) -> tuple[FloatArray, list[dict[str, Any]], list[UpdateStep]]:
    """Replay a recipe's updates in order; the figures of each and the steps with their hashes."""
    frame = MapFrame.of(recipe)
    figures, steps = [], []
    for step in recipe.updates:
        points, fig, done = apply_update(points, step, frame, recipe)
        figures.append(fig)
        steps.append(done)
    return points, figures, steps
