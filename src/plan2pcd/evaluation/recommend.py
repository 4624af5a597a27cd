"""``recommend_gap``: the gap that localizes best, by simulation in the drawing's building.

For each candidate gap a map is built from the drawing; VLP-16 scans are simulated in the true building (a
scene file, or else the drawing's own extruded model) at places in its free space, each scan is aligned from a
start 0.3 m and 3 degrees off, and the gap whose map gives the smallest median error (then the highest TP) wins.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from plan2pcd.drawing.survey import survey_poses, wall_model
from plan2pcd.errors import InputError, ParameterError
from plan2pcd.geometry.transforms import matrix_from_xyzrpy, pose_error
from plan2pcd.localization.config import NdtConfig
from plan2pcd.localization.matcher import NdtMatcher
from plan2pcd.pipeline.build import build_map
from plan2pcd.pipeline.points import building_model, building_surface, drawing_walls
from plan2pcd.simulation.lidar import VLP16
from plan2pcd.simulation.raycast import Raycaster
from plan2pcd.validation import revised

if TYPE_CHECKING:
    from plan2pcd.recipe.model import BuildRecipe
    from plan2pcd.simulation.scene import Scene

FloatArray = npt.NDArray[np.float64]
CANDIDATES = (0.5, 0.4, 0.3, 0.2, 0.1)


@dataclass(frozen=True)
class GapRow:
    gap_m: float
    points: int
    error_m_median: float
    error_m_p95: float
    tp_mean: float
    failures: int


@dataclass(frozen=True)
class GapRecommendation:
    gap_m: float
    rows: list[GapRow]
    scans: int

    def to_dict(self) -> dict[str, Any]:
        return {"gap_m": self.gap_m, "scans": self.scans, "rows": [asdict(r) for r in self.rows]}

    def table(self) -> str:
        lines = [
            "| gap (m) | points | error median (cm) | error p95 (cm) | TP mean | failures |",
            "|---|---|---|---|---|---|",
        ]
        for r in self.rows:
            mark = " (best)" if r.gap_m == self.gap_m else ""
            med, p95 = r.error_m_median * 100, r.error_m_p95 * 100
            lines.append(
                f"| {r.gap_m:g}{mark} | {r.points:,} | {med:.1f} | {p95:.1f} | {r.tp_mean:.3f} | {r.failures} |"
            )
        return "\n".join(lines) + "\n"


def recommend_gap(recipe: BuildRecipe, scene: Scene | None = None, gaps: tuple[float, ...] = CANDIDATES,
                  places: int = 12, seed: int = 0, max_error_m: float = 0.5,
                  scheduler: str | None = None) -> GapRecommendation:  # fmt: skip
    """Build the recipe's map at each gap and judge it by simulated scans (see the module docstring). Each gap
    is independent of the others: ``scheduler`` (``"local"``, or a Dask scheduler's address) runs them on Dask
    workers, with the same rows as here."""

    if not gaps:
        raise ParameterError("expected at least one candidate gap")
    rng = np.random.default_rng(seed)
    probe = drawing_walls(recipe)  # the drawing's own walls: the building when no scene is given
    offset = (probe.crop_px[0], probe.crop_px[1])
    moved = None
    if scene is not None:
        rc = Raycaster(scene, VLP16)
        xy = np.array([p[:2] for p in scene.test_points.values()]) if scene.test_points else None
    else:  # windows, furniture and machines at their own heights, as the survey models the drawing
        v, f, grid, cell_px = building_model(probe, recipe)
        rc = Raycaster((v, f), VLP16)
        moved = building_surface(probe, recipe, grid, cell_px).move  # the hits where the surfaces lie
        xy = None
    if xy is None or len(xy) == 0:

        _, _, occ, cell = wall_model(probe.wall_mask, probe.pixel_to_map, offset, 0.0, 1.0, None)
        cand = survey_poses(occ, cell, probe.pixel_to_map, offset, 1.0, 1.0,
                            recipe.sampling.survey_close_m)  # fmt: skip
        if len(cand) == 0:
            raise ParameterError("no free space inside the building to place test scans in")
        xy = cand[rng.choice(len(cand), size=min(places, len(cand)), replace=False)]
    poses = [matrix_from_xyzrpy(x, y, VLP16.mount_height_m, 0, 0, rng.uniform(-math.pi, math.pi)) for x, y in xy]
    scans = [rc.scan(t, rng, moved=moved) for t in poses]
    offsets = []
    for _ in poses:
        dx, dy = rng.normal(0, 0.3, 2)
        offsets.append(matrix_from_xyzrpy(float(dx), float(dy), 0, 0, 0, math.radians(rng.normal(0, 3))))
    if scheduler is None:
        rows = [judge_gap(recipe, g, poses, scans, offsets, max_error_m) for g in gaps]
    else:
        from plan2pcd.evaluation.assess import dask_client

        with dask_client(scheduler) as client:
            shared = client.scatter([recipe, poses, scans, offsets], broadcast=True)
            futures = [client.submit(judge_gap, shared[0], g, *shared[1:], max_error_m, pure=False) for g in gaps]
            rows = [f.result() for f in futures]
    best = min(rows, key=lambda row: (row.error_m_median, -row.tp_mean))
    return GapRecommendation(best.gap_m, rows, len(scans))


def judge_gap(recipe: BuildRecipe, gap_m: float, poses: list[FloatArray], scans: list[FloatArray],
              offsets: list[FloatArray], max_error_m: float, threads: int = 0) -> GapRow:  # fmt: skip
    """The recipe's map at ``gap_m``, and how the scans align to it from their true poses times ``offsets``."""
    pts = build_map(revised(recipe, sampling={"gap_m": gap_m})).points
    try:
        m = NdtMatcher(pts, NdtConfig(threads=threads))
    except InputError:  # too sparse for one NDT voxel: this gap cannot localize at all
        return GapRow(gap_m, len(pts), math.inf, math.inf, 0.0, len(poses))
    errs, tps = [], []
    for t, s, off in zip(poses, scans, offsets, strict=True):
        res = m.align(s, t @ off)
        errs.append(pose_error(res.T_map_sensor, t)[0])
        tps.append(res.transformation_probability)
    e = np.array(errs)
    return GapRow(gap_m, len(pts), float(np.median(e)), float(np.percentile(e, 95)), float(np.mean(tps)),
                  int((e > max_error_m).sum()))  # fmt: skip
