"""``recommend_gap``: the gap that localizes best, by simulation in the drawing's building.

For each candidate gap a map is built from the drawing; VLP-16 scans are simulated in the true building (a
scene file, or else the drawing's own extruded model) at places in its free space, each scan is aligned from a
start 0.3 m and 3 degrees off, and the gap whose map gives the smallest median error (then the highest TP) wins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from plan2pcd.errors import ParameterError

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


def recommend_gap(recipe: Any, scene: Any = None, gaps: tuple[float, ...] = CANDIDATES, places: int = 12,
                  seed: int = 0, max_error_m: float = 0.5) -> GapRecommendation:  # fmt: skip
    """Build the recipe's map at each gap and judge it by simulated scans (see the module docstring)."""
    from plan2pcd.build import build_map
    from plan2pcd.localize import NdtConfig, NdtMatcher
    from plan2pcd.sim import VLP16, Raycaster
    from plan2pcd.transforms import matrix_from_xyzrpy, pose_error

    if not gaps:
        raise ParameterError("expected at least one candidate gap")
    rng = np.random.default_rng(seed)
    probe = build_map(recipe.model_copy(update={"sampling": recipe.sampling.model_copy(update={"walls": "survey"})}))
    if scene is not None:
        rc = Raycaster(scene, VLP16)
        xy = np.array([p[:2] for p in scene.test_points.values()]) if scene.test_points else None
    else:
        from plan2pcd.survey import wall_model

        assert probe.wall_mask is not None
        v, f, _, _ = wall_model(probe.wall_mask, probe.pixel_to_map, probe.crop_offset_px, recipe.extrusion.z_min_m,
                                recipe.extrusion.height_m, recipe.extrusion.ceiling_m)  # fmt: skip
        rc = Raycaster((v, f), VLP16)
        xy = None
    if xy is None or len(xy) == 0:
        from plan2pcd.survey import survey_poses, wall_model

        assert probe.wall_mask is not None
        _, _, occ, cell = wall_model(probe.wall_mask, probe.pixel_to_map, probe.crop_offset_px, 0.0, 1.0, None)
        cand = survey_poses(occ, cell, probe.pixel_to_map, probe.crop_offset_px, 1.0, 1.0,
                            recipe.sampling.survey_close_m)  # fmt: skip
        if len(cand) == 0:
            raise ParameterError("no free space inside the building to place test scans in")
        xy = cand[rng.choice(len(cand), size=min(places, len(cand)), replace=False)]
    poses = [matrix_from_xyzrpy(x, y, VLP16.mount_height_m, 0, 0, rng.uniform(-math.pi, math.pi)) for x, y in xy]
    scans = [rc.scan(t, rng) for t in poses]
    offsets = []
    for _ in poses:
        dx, dy = rng.normal(0, 0.3, 2)
        offsets.append(matrix_from_xyzrpy(float(dx), float(dy), 0, 0, 0, math.radians(rng.normal(0, 3))))
    rows = []
    for g in gaps:
        r = recipe.model_copy(update={"sampling": recipe.sampling.model_copy(update={"gap_m": g})})
        pts = build_map(r).points
        m = NdtMatcher(pts, NdtConfig())
        errs, tps = [], []
        for t, s, off in zip(poses, scans, offsets, strict=True):
            res = m.align(s, t @ off)
            errs.append(pose_error(res.T_map_sensor, t)[0])
            tps.append(res.transformation_probability)
        e = np.array(errs)
        rows.append(GapRow(g, len(pts), float(np.median(e)), float(np.percentile(e, 95)), float(np.mean(tps)),
                           int((e > max_error_m).sum())))  # fmt: skip
    best = min(rows, key=lambda row: (row.error_m_median, -row.tp_mean))
    return GapRecommendation(best.gap_m, rows, len(scans))
