"""``assess_map``: where on the floor a robot's NDT holds on a map, and where it will not.

At every place of a grid over the building's free space (the drawing's, found as the survey finds it: rooms
joined by door openings), for each of ``headings`` headings, a VLP-16 scan is simulated in the building (the
scene when there is one, else the drawing's own extruded model; with the LiDAR's range noise), and NDT (PCL's,
:class:`~plan2pcd.localization.matcher.NdtMatcher`, at ``resolution_m`` with the scan filtered at ``leaf_m``)
aligns it to the map from ``trials`` starts ``drift_m`` and ``drift_deg`` off the truth (each in a seeded random
direction): the odometry drift the robot must survive.

A start **passes** when NDT converged within the iteration limit and ends within ``max_error_m`` and
``max_error_deg`` of the truth. With ``judge`` ``"autoware"`` the scan goes through Autoware Universe's
ndt_scan_matcher instead (:mod:`plan2pcd.localization.judge`): autoware_launch's preprocessing (``leaf_m`` does
not apply), ``required_distance`` (a skipped scan fails), ndt_omp's multigrid NDT, and a start passes when
Autoware would publish the pose (NVTL above 2.3, iterations below the limit) and it lies within the error limits;
the ellipse is Autoware's Laplace estimate. With ``initial_particles`` each place also tries the initial pose
search (``ndt_align_srv``'s random and TPE particles) from a guess ``initial_radius_m`` / 2 off with any
heading. Per cell: the pass rate, the median and worst error, the mean TP and NVTL, and the
covariance ellipse of the position (the x, y block of the inverse of the negated Hessian at the result, averaged
over the cell's passing starts: its long axis is a corridor's weak direction). A cell **localizes** when at least
``cell_pass`` of its starts pass; the summary is the share of cells (of the floor) that do, the worst cells, and
what would help there.

Each cell draws its scans and starts from its own seed (``seed`` and the cell's index), so a run split over
workers (``scheduler``: Dask's ``distributed``, a local cluster or a scheduler's address) gives the same cells as
one process.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from plan2pcd.errors import InputError, ParameterError
from plan2pcd.geometry.transforms import matrix_from_xyzrpy, pose_error

if TYPE_CHECKING:
    from plan2pcd.drawing.survey import Surfaces
    from plan2pcd.recipe.model import BuildRecipe
    from plan2pcd.simulation.scene import Scene

FloatArray = npt.NDArray[np.float64]
Model = tuple[FloatArray, npt.NDArray[np.int64]]
SCENE_PX_M = 0.05  # the raster of a scene's solids that its free space is found on


@dataclass(frozen=True)
class Floor:
    """The building seen from above, for the heat map's background: a wall mask (pixels), its pixel-to-map
    transform, and the mask's offset in the pixels of that transform."""

    mask: npt.NDArray[np.uint8]
    to_map: Any  # PixelToMap
    offset: tuple[int, int]

    def extent(self) -> tuple[float, float, float, float]:
        """(x0, x1, y0, y1) of the mask in map metres, as matplotlib's imshow takes it."""
        h, w = self.mask.shape
        x0, y0 = self.offset
        c = self.to_map.apply(np.array([[x0, y0 + h], [x0 + w, y0]], dtype=np.float64))
        return (float(c[0, 0]), float(c[1, 0]), float(c[0, 1]), float(c[1, 1]))


@dataclass(frozen=True)
class AssessConfig:
    """How the floor is sampled and what counts as localized."""

    spacing_m: float = 2.0  # the grid of places
    clearance_m: float = 0.5  # a place's least distance from walls
    headings: int = 4  # per place, evenly spread
    trials: int = 2  # starts per heading
    drift_m: float = 0.3  # each start this far off the truth ...
    drift_deg: float = 3.0  # ... and turned by this much
    max_error_m: float = 0.1  # a start passes within these of the truth
    max_error_deg: float = 1.0
    cell_pass: float = 0.9  # a cell localizes when this share of its starts pass
    resolution_m: float = 2.0  # NDT's voxel side (Autoware's ndt_scan_matcher default) ...
    leaf_m: float = 1.0  # ... and the scan's voxel grid filter (judge pcl; autoware preprocesses as Autoware does)
    seed: int = 0
    judge: str = "pcl"  # pcl: PCL's NDT and the rule above; autoware: ndt_scan_matcher's NDT, preprocessing, rules
    autoware_leaf_m: float = 3.0  # judge autoware: the voxel grid of its preprocessing (autoware_launch: 3.0 m) ...
    required_distance_m: float = 10.0  # ... and ndt_scan_matcher's required_distance
    initial_particles: int = 0  # > 0: per place, the initial pose search from a rough guess, with this many ...
    initial_radius_m: float = 2.0  # ... particles within this radius (the guess lies half of it off, any yaw)

    def __post_init__(self) -> None:
        checks = [(self.spacing_m > 0, "spacing_m > 0"), (self.clearance_m >= 0, "clearance_m >= 0"),
                  (self.headings >= 1, "headings >= 1"), (self.trials >= 1, "trials >= 1"),
                  (self.drift_m >= 0 and self.drift_deg >= 0, "a drift >= 0"),
                  (self.max_error_m > 0 and self.max_error_deg > 0, "positive error limits"),
                  (0 < self.cell_pass <= 1, "cell_pass in (0, 1]"),
                  (self.resolution_m > 0 and self.leaf_m > 0, "a positive resolution and leaf"),
                  (self.judge in ("pcl", "autoware"), "judge pcl or autoware"),
                  (self.autoware_leaf_m >= 0 and self.required_distance_m >= 0, "autoware_leaf_m >= 0 and "
                                                                                 "required_distance_m >= 0"),
                  (self.initial_particles >= 0 and self.initial_radius_m > 0, "initial_particles >= 0 and a "
                                                                              "positive initial_radius_m")]  # fmt: skip
        numbers = [v for v in asdict(self).values() if not isinstance(v, str)]
        for ok, what in checks:
            if not (ok and all(math.isfinite(v) for v in numbers)):
                raise ParameterError(f"expected {what} (and finite values), got {asdict(self)}")


@dataclass(frozen=True)
class Cell:
    """One place of the grid and how NDT did there."""

    x: float
    y: float
    starts: int
    passes: int
    error_m_median: float
    error_m_max: float
    tp_mean: float
    nvtl_mean: float
    scan_points: int  # the scans' points, on average
    ellipse_m: tuple[float, float, float]  # 1-sigma semi-axes (major, minor) in metres, major axis angle (deg)
    skipped: int = 0  # starts not matched at all (autoware: the scan nearer than required_distance)
    initial_found: float = math.nan  # 1: the initial pose search found the pose from a rough guess, 0: not; nan: off

    @property
    def pass_rate(self) -> float:
        return self.passes / self.starts if self.starts else 0.0

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["pass_rate"] = self.pass_rate
        d["ellipse_m"] = list(self.ellipse_m)
        return d


@dataclass
class Assessment:
    """The localizability of a map over the floor."""

    cells: list[Cell]
    config: AssessConfig
    judge: str = "pcl"
    figures: dict[str, Any] = field(default_factory=dict)
    walls: str = ""  # the wall mode of the map's recipe ("" when assessed from a scene alone)
    floor: Floor | None = field(default=None, repr=False, compare=False)  # the heat map's background

    def localizes(self, c: Cell) -> bool:
        return c.pass_rate >= self.config.cell_pass

    @property
    def share_localized(self) -> float:
        return sum(self.localizes(c) for c in self.cells) / len(self.cells) if self.cells else 0.0

    def worst(self, n: int = 5) -> list[Cell]:
        return sorted(self.cells, key=lambda c: (c.pass_rate, -c.error_m_median))[:n]

    def advice(self, c: Cell) -> str:
        """What would help at a cell that does not localize."""
        major, minor, angle = c.ellipse_m
        if c.skipped and c.skipped >= c.starts / 2:
            return ("Autoware skips these scans: nothing lies 10 m away (sensor_points.required_distance); lower it "
                    "for this site, or let another localizer take over here")  # fmt: skip
        if c.scan_points < 500:
            return "little in LiDAR range: a tablet scan of what stands there (plan2pcd merge)"
        if minor > 0 and major / minor > 3:
            return (f"a corridor: NDT is weak along {angle:.0f} deg; a tablet scan of doors, pillars or fittings "
                    "along it gives it features")  # fmt: skip
        if self.walls and self.walls != "survey":
            return f"a map of the faces a LiDAR sees (--walls survey; this one is --walls {self.walls})"
        return "a tablet scan of what stands there (plan2pcd merge), or a smaller gap"

    def summary(self) -> dict[str, Any]:
        bad = [c for c in self.cells if not self.localizes(c)]
        return {
            "judge": self.judge, "cells": len(self.cells), "share_localized": round(self.share_localized, 4),
            "starts": sum(c.starts for c in self.cells), "passes": sum(c.passes for c in self.cells),
            "config": asdict(self.config),
            "worst": [{"x": round(c.x, 2), "y": round(c.y, 2), "pass_rate": round(c.pass_rate, 3),
                       "error_m_median": round(c.error_m_median, 4), "advice": self.advice(c)}
                      for c in self.worst() if not self.localizes(c)],
            "not_localized": len(bad), "skipped_starts": sum(c.skipped for c in self.cells),
            "initial_pose_found": self.initial_found_share(), **self.figures,
        }  # fmt: skip

    def initial_found_share(self) -> float | None:
        """The share of places where the initial pose search found the pose (None: it was not run)."""
        runs = [c.initial_found for c in self.cells if not math.isnan(c.initial_found)]
        return round(sum(runs) / len(runs), 4) if runs else None

    def to_csv(self) -> str:
        out = io.StringIO()
        cols = ["x", "y", "starts", "passes", "pass_rate", "error_m_median", "error_m_max", "tp_mean", "nvtl_mean",
                "scan_points", "ellipse_major_m", "ellipse_minor_m", "ellipse_angle_deg", "skipped", "initial_found",
                "localizes"]
        w = csv.writer(out, lineterminator="\n")
        w.writerow(cols)
        for c in self.cells:
            w.writerow([f"{c.x:.3f}", f"{c.y:.3f}", c.starts, c.passes, f"{c.pass_rate:.4f}", f"{c.error_m_median:.5f}",
                        f"{c.error_m_max:.5f}", f"{c.tp_mean:.5f}", f"{c.nvtl_mean:.5f}", c.scan_points,
                        *(f"{v:.5f}" for v in c.ellipse_m), c.skipped,
                        "" if math.isnan(c.initial_found) else int(c.initial_found),
                        int(self.localizes(c))])  # fmt: skip
        return out.getvalue()

    def to_geojson(self) -> dict[str, Any]:
        """Each cell as a square polygon in the map frame (metres, x right, y up; not WGS 84)."""
        h = self.config.spacing_m / 2
        feats = []
        for c in self.cells:
            ring = [[c.x - h, c.y - h], [c.x + h, c.y - h], [c.x + h, c.y + h], [c.x - h, c.y + h], [c.x - h, c.y - h]]
            feats.append({"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [ring]},
                          "properties": {**c.to_dict(), "localizes": self.localizes(c)}})  # fmt: skip
        return {"type": "FeatureCollection", "name": "plan2pcd assess (map frame, metres)", "features": feats}


# --- the work ---------------------------------------------------------------------------------------------------


def floor_places(recipe: BuildRecipe, spacing_m: float, clearance_m: float) -> tuple[FloatArray, Model]:
    """The grid of places over the drawing's free space (as the survey finds it), and the drawing's extruded
    walls as triangles (the building when no scene is given)."""
    xy, model, _, _ = drawing_floor(recipe, spacing_m, clearance_m)
    return xy, model


def drawing_floor(recipe: BuildRecipe, spacing_m: float,
                  clearance_m: float) -> tuple[FloatArray, Model, Floor, Surfaces | None]:  # fmt: skip
    """:func:`floor_places`, the drawing's walls as the heat map's background, and where the model's surfaces lie
    when not on its faces (an occupancy map's, at its cells' centres: the simulated scans' hits move there)."""
    from plan2pcd.drawing.survey import survey_poses
    from plan2pcd.pipeline.points import building_model, building_surface, drawing_walls

    probe = drawing_walls(recipe)
    offset = (probe.crop_px[0], probe.crop_px[1])
    v, f, occ, cell = building_model(probe, recipe)  # windows, furniture and machines at their own heights
    xy = survey_poses(occ, cell, probe.pixel_to_map, offset, spacing_m, clearance_m, recipe.sampling.survey_close_m,
                      list(recipe.sampling.survey_seeds_m) or None)  # fmt: skip
    if len(xy) == 0:
        raise ParameterError("no free space inside the building to assess: expected a drawing whose walls enclose "
                             "rooms (give --survey-seed X,Y in the recipe for open drawings)")  # fmt: skip
    floor = Floor(probe.wall_mask, probe.pixel_to_map, offset)
    return np.asarray(xy, dtype=np.float64), (v, f), floor, building_surface(probe, recipe, occ, cell)


def scene_floor(scene: Scene, spacing_m: float, clearance_m: float, close_m: float = 6.0) -> tuple[FloatArray, Floor]:
    """The grid of places over a scene's free space, found as the survey finds it in a drawing: the scene's
    solids at the LiDAR's height, rastered at 5 cm, are the walls; openings up to ``close_m`` close the
    building."""
    from plan2pcd.drawing.survey import survey_poses, wall_model
    from plan2pcd.geometry.calibration import PixelToMap
    from plan2pcd.simulation.lidar import VLP16
    from plan2pcd.simulation.scene import scene_boxes

    z = VLP16.mount_height_m
    solids = [b for b in scene_boxes(scene) if b[2] <= z <= b[5]]
    if not solids:
        raise InputError(f"the scene has no walls or solids at the LiDAR's height ({z:.2f} m): expected a building "
                         "to assess")  # fmt: skip
    arr = np.array(solids)
    lo, hi = arr[:, :2].min(axis=0) - 1.0, arr[:, 3:5].max(axis=0) + 1.0
    w, h = (math.ceil(v / SCENE_PX_M) for v in hi - lo)
    if w * h > 40_000_000:
        raise InputError(f"the scene spans {hi[0] - lo[0]:.0f} x {hi[1] - lo[1]:.0f} m: expected a building of at "
                         "most about 300 x 300 m to assess from its scene")  # fmt: skip
    to_map = PixelToMap(SCENE_PX_M, (-lo[0] / SCENE_PX_M, hi[1] / SCENE_PX_M))
    mask = np.zeros((h, w), dtype=np.uint8)
    for x0, y0, _, x1, y1, _ in solids:
        (u0, v0), (u1, v1) = to_map.inverse(np.array([[x0, y1], [x1, y0]]))
        mask[max(0, math.floor(v0)) : math.ceil(v1), max(0, math.floor(u0)) : math.ceil(u1)] = 255
    _, _, occ, cell = wall_model(mask, to_map, (0, 0), 0.0, 3.0, None)
    xy = survey_poses(occ, cell, to_map, (0, 0), spacing_m, clearance_m, close_m, None)
    if len(xy) == 0:
        raise InputError("the scene has no free space enclosed by its walls to assess: expected a building whose "
                         f"walls enclose rooms (openings up to {close_m:g} m close it)")  # fmt: skip
    return np.asarray(xy, dtype=np.float64), Floor(mask, to_map, (0, 0))


def assess_cells(map_points: FloatArray, model: Model | Scene, xy: FloatArray, config: AssessConfig,
                 indices: Sequence[int], threads: int = 0, progress: Callable[[int], None] | None = None,
                 surface: Surfaces | None = None) -> list[Cell]:  # fmt: skip
    """The cells ``indices`` of the places ``xy``: their scans simulated in ``model``, aligned to the map (NDT's
    score on ``threads`` threads, 0: all cores; the result does not depend on it). ``progress`` is called with
    the number of cells done after each. ``surface``: where the model's surfaces lie when not on its faces (the
    scans' hits are moved there)."""
    from plan2pcd.localization.config import AutowareRules, NdtConfig
    from plan2pcd.localization.matcher import NdtMatcher
    from plan2pcd.modes import CovarianceEstimation
    from plan2pcd.simulation.lidar import VLP16
    from plan2pcd.simulation.raycast import Raycaster

    autoware = config.judge == "autoware"
    if autoware:
        from plan2pcd.localization.judge import autoware_align

        # Autoware's rules, with the Laplace estimate of the covariance: its fixed default shows no direction.
        rules = AutowareRules(covariance=CovarianceEstimation.LAPLACE, voxel_leaf_m=config.autoware_leaf_m,
                              required_distance_m=config.required_distance_m)  # fmt: skip
        ndt = NdtConfig.create(judge="autoware", resolution_m=config.resolution_m, threads=threads)
    else:
        ndt = NdtConfig(resolution_m=config.resolution_m, leaf_m=config.leaf_m, threads=threads)
    matcher = NdtMatcher(map_points, ndt)
    rc = Raycaster(model, VLP16)
    out = []
    for i in indices:
        rng = np.random.default_rng([config.seed, int(i)])
        x, y = (float(v) for v in xy[i])
        errors, tps, nvtls, npts, covs, passes, skipped = [], [], [], [], [], 0, 0
        first_scan, first_truth = None, None
        for h in range(config.headings):
            yaw = 2 * math.pi * h / config.headings + rng.uniform(0, 2 * math.pi / config.headings)
            truth = matrix_from_xyzrpy(x, y, VLP16.mount_height_m, 0, 0, yaw)
            scan = rc.scan(truth, rng, moved=None if surface is None else surface.move)
            npts.append(len(scan))
            if first_scan is None:
                first_scan, first_truth = scan, truth
            for _ in range(config.trials):
                a = rng.uniform(-math.pi, math.pi)
                off = matrix_from_xyzrpy(config.drift_m * math.cos(a), config.drift_m * math.sin(a), 0, 0, 0,
                                         math.radians(config.drift_deg) * rng.choice([-1.0, 1.0]))  # fmt: skip
                if len(scan) < 10:
                    errors.append(math.inf)
                    continue
                if autoware:
                    res, verdict = autoware_align(matcher, scan, truth @ off, rules, seed=rng)
                    if res is None:
                        skipped += 1
                        errors.append(math.inf)
                        continue
                    accepted = verdict.accepted
                    cov = np.array(verdict.covariance_xy)
                else:
                    res = matcher.align(scan, truth @ off)
                    accepted = res.converged and not res.hit_max_iterations
                    cov = res.covariance[:2, :2]
                dt, dr = pose_error(res.T_map_sensor, truth)
                errors.append(dt)
                tps.append(res.transformation_probability)
                nvtls.append(res.nvtl)
                if accepted and dt <= config.max_error_m and dr <= config.max_error_deg:
                    passes += 1
                    covs.append(cov)
        found = math.nan
        if config.initial_particles > 0 and first_scan is not None and len(first_scan) >= 10:
            if autoware:  # ndt_align_srv aligns the preprocessed scan, as the scan matcher does
                from plan2pcd.localization.judge import preprocess

                first_scan = preprocess(first_scan, rules, rng)
            found = _initial_found(matcher, first_scan, first_truth, config, rng)
        e = np.array(errors)
        out.append(Cell(x, y, len(errors), passes, float(np.median(e)), float(e.max()),
                        float(np.mean(tps)) if tps else 0.0, float(np.mean(nvtls)) if nvtls else 0.0,
                        int(np.mean(npts)), _ellipse(covs), skipped, found))  # fmt: skip
        if progress is not None:
            progress(len(out))
    return out


def _initial_found(matcher: Any, scan: FloatArray, truth: Any, config: AssessConfig, rng: np.random.Generator
                   ) -> float:  # fmt: skip
    """1.0 when the initial pose search (random, then TPE particles; the best NVTL wins) finds ``truth`` within
    the error limits from a guess half its radius off in a random direction, with a random heading; else 0.0."""
    from plan2pcd.localization.initial import search_initial

    a = rng.uniform(-math.pi, math.pi)
    r = config.initial_radius_m / 2
    guess = matrix_from_xyzrpy(truth[0, 3] + r * math.cos(a), truth[1, 3] + r * math.sin(a), truth[2, 3], 0, 0,
                               rng.uniform(-math.pi, math.pi))  # fmt: skip
    n = config.initial_particles
    best = search_initial(matcher, scan, guess, particles=n, startup=max(1, n // 2), radius_m=config.initial_radius_m,
                          seed=int(rng.integers(2**31))).best  # fmt: skip
    dt, dr = pose_error(best.T_map_sensor, truth)
    return 1.0 if dt <= config.max_error_m and dr <= config.max_error_deg else 0.0


def _ellipse(covs: list[FloatArray]) -> tuple[float, float, float]:
    if not covs:
        return (math.nan, math.nan, math.nan)
    c = np.mean(covs, axis=0)
    c = (c + c.T) / 2
    w, v = np.linalg.eigh(c)
    w = np.clip(w, 0, None)
    angle = math.degrees(math.atan2(v[1, 1], v[0, 1])) % 180.0
    return (float(math.sqrt(w[1])), float(math.sqrt(w[0])), angle)


def assess_map(map_points: npt.ArrayLike, recipe: BuildRecipe | None, scene: Scene | None = None,
               config: AssessConfig | None = None, scheduler: str | None = None,
               chunks: int | None = None,
               progress: Callable[[int, int], None] | None = None) -> Assessment:  # fmt: skip
    """The localizability of ``map_points`` over the floor of ``recipe``'s drawing, or without a recipe of
    ``scene``'s free space (see the module docstring).
    ``scheduler``: None runs here; ``"local"`` starts a Dask local cluster of the machine's cores; an address
    (``tcp://host:8786``) uses that cluster. ``progress(done, total)`` follows the places (on a cluster, by
    chunks as they finish)."""
    cfg = config or AssessConfig()
    pts = np.asarray(map_points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] < 3 or len(pts) < 10:
        raise InputError(f"expected a map of at least 10 points (x, y, z), got an array of shape {pts.shape}")
    if cfg.judge == "autoware":
        from plan2pcd.localization.config import AutowareRules, NdtConfig
        from plan2pcd.localization.judge import check_threshold

        check_threshold(NdtConfig.create(judge="autoware", resolution_m=cfg.resolution_m), AutowareRules())
    surface = None
    if recipe is not None:
        xy, drawn, floor, surface = drawing_floor(recipe, cfg.spacing_m, cfg.clearance_m)
        model: Model | Scene = scene if scene is not None else drawn
        surface = None if scene is not None else surface  # a scene's surfaces are its faces
        _check_overlap(pts, xy, drawn[0])
        if scene is not None:
            _check_scene(scene, xy)
    elif scene is not None:
        xy, floor = scene_floor(scene, cfg.spacing_m, cfg.clearance_m)
        model = scene
        lo, hi = floor.extent()[0::2], floor.extent()[1::2]
        _check_overlap(pts, xy, np.array([lo, hi]))
    else:
        raise ParameterError("expected the map's recipe (--drawing) or the building's scene (--scene), got neither")
    idx = list(range(len(xy)))
    if scheduler is None:
        step = None if progress is None else (lambda done: progress(done, len(idx)))
        cells = assess_cells(pts, model, xy, cfg, idx, 0, step, surface)
    else:
        cells = _distributed(pts, model, xy, cfg, idx, scheduler, chunks, progress, surface)
    truth = "the scene" if scene is not None else "the drawing's extruded walls"
    walls = recipe.sampling.walls.value if recipe is not None else ""
    return Assessment(cells, cfg, judge=cfg.judge, walls=walls, floor=floor,
                      figures={"places": len(xy), "truth": truth, "map_walls": walls or None,
                               "floor": "the drawing" if recipe is not None else "the scene"})  # fmt: skip


def _check_overlap(map_points: FloatArray, places: FloatArray, walls: FloatArray) -> None:
    """An error naming both extents when the map and the drawing's floor do not overlap (another origin or
    scale): otherwise every place would fail for a reason that is not the map's."""
    lo, hi = map_points[:, :2].min(axis=0), map_points[:, :2].max(axis=0)
    inside = ((places >= lo) & (places <= hi)).all(axis=1).mean()
    if inside < 0.5:
        dlo, dhi = walls[:, :2].min(axis=0), walls[:, :2].max(axis=0)
        raise InputError(
            f"the map and the drawing do not overlap: the map spans x {lo[0]:.1f}..{hi[0]:.1f}, "
            f"y {lo[1]:.1f}..{hi[1]:.1f} m, the drawing's walls x {dlo[0]:.1f}..{dhi[0]:.1f}, "
            f"y {dlo[1]:.1f}..{dhi[1]:.1f} m ({inside:.0%} of its places inside the map): expected the recipe the "
            "map was built from (the map.yaml beside it)"
        )


def _check_scene(scene: Scene, places: FloatArray) -> None:
    """An error when the scene has no free space at the drawing's places (each inside one of its solids), or
    gives a LiDAR nothing to see from them (another frame, or an empty scene)."""
    from plan2pcd.simulation.lidar import VLP16
    from plan2pcd.simulation.raycast import Raycaster
    from plan2pcd.simulation.scene import scene_boxes

    z = VLP16.mount_height_m
    solids = np.array([b for b in scene_boxes(scene) if b[2] <= z <= b[5]]).reshape(-1, 6)
    inside = np.zeros(len(places), dtype=bool)
    for x0, y0, _, x1, y1, _ in solids:
        inside |= (places[:, 0] >= x0) & (places[:, 0] <= x1) & (places[:, 1] >= y0) & (places[:, 1] <= y1)
    if inside.all():
        raise InputError(f"the scene has no free space at the drawing's places: all {len(places)} lie inside its "
                         "walls or boxes; expected the scene of this drawing's building, in the map's "
                         "frame")  # fmt: skip
    rc = Raycaster(scene, VLP16)
    free = places[~inside][:5]
    rng = np.random.default_rng(0)
    if all(len(rc.scan(matrix_from_xyzrpy(x, y, z, 0, 0, 0), rng)) < 10 for x, y in free):
        raise InputError(f"the scene gives a LiDAR nothing to see at the drawing's places (none of the {len(free)} "
                         "tried returns 10 points): expected the scene of this drawing's building, in the map's "
                         "frame")  # fmt: skip


@contextmanager
def dask_client(scheduler: str) -> Iterator[Any]:
    """A Dask client: of a local cluster of this machine's cores (one single-threaded process each) for
    ``"local"``, else of the scheduler at that address; closed (with its local cluster) after."""
    from distributed import Client, LocalCluster

    cluster = None
    if scheduler == "local":
        cluster = LocalCluster(n_workers=os.cpu_count() or 1, threads_per_worker=1, processes=True,
                               dashboard_address=None)  # fmt: skip
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _distributed(pts: FloatArray, model: Model | Scene, xy: FloatArray, cfg: AssessConfig, idx: list[int],
                 scheduler: str, chunks: int | None, progress: Callable[[int, int], None] | None = None,
                 surface: Surfaces | None = None) -> list[Cell]:  # fmt: skip
    """The cells computed by Dask workers, in chunks of places; results in the order of the places."""
    from distributed import as_completed

    with dask_client(scheduler) as client:
        n = chunks or max(1, 2 * len(client.scheduler_info().get("workers", {})))
        parts = [idx[k::n] for k in range(n) if idx[k::n]]
        shared = client.scatter([pts, model, xy, cfg], broadcast=True)
        # One thread per task: the workers are the parallelism.
        futures = [client.submit(assess_cells, *shared, part, 1, None, surface, pure=False) for part in parts]
        part_of = {f.key: part for f, part in zip(futures, parts, strict=True)}
        by_index: dict[int, Cell] = {}
        for fut in as_completed(futures):
            for i, c in zip(part_of[fut.key], fut.result(), strict=True):
                by_index[i] = c
            if progress is not None:
                progress(len(by_index), len(idx))
        return [by_index[i] for i in idx]


# --- outputs --------------------------------------------------------------------------------------------------------


def json_safe(value: Any) -> Any:
    """``value`` with every NaN or infinite float as None: JSON has no such numbers (a cell without a passing
    start has no ellipse; one whose starts were all skipped, no finite error)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value


def write_assessment(out: str | Path, a: Assessment, recipe: BuildRecipe | None = None,
                     force: bool = False) -> list[Path]:  # fmt: skip
    """``heatmap.png`` (the pass rate over the drawing, with the ellipses), ``cells.csv``, ``cells.geojson`` and
    ``summary.json`` in the folder ``out``, written together."""
    from plan2pcd.io.outputs import make_folder, write_files_atomic

    folder = Path(out)
    make_folder(folder, parents=True)
    files = [
        (folder / "heatmap.png", heatmap_png(a, recipe)),
        (folder / "cells.csv", a.to_csv().encode()),
        (folder / "cells.geojson", json.dumps(json_safe(a.to_geojson()), indent=1, allow_nan=False).encode()),
        (folder / "summary.json", json.dumps(json_safe(a.summary()), indent=1, allow_nan=False).encode()),
    ]
    write_files_atomic(files, force)
    return [p for p, _ in files]


def heatmap_png(a: Assessment, recipe: BuildRecipe | None = None) -> bytes:
    """The cells coloured by pass rate over the building's walls (the assessment's floor, else the recipe's
    drawing), each passing cell's 1-sigma ellipse (scaled so that the largest is most of a cell), a legend and a
    metre grid."""
    from matplotlib.patches import Ellipse, Rectangle

    from plan2pcd.io.figures import figure_png, pyplot

    floor = a.floor
    if floor is None:
        if recipe is None:
            raise ParameterError("expected the recipe of the map's drawing for the heat map's background")
        floor = drawing_floor(recipe, a.config.spacing_m, a.config.clearance_m)[2]
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(11, 8), constrained_layout=True)
    ax.imshow(floor.mask > 0, cmap="Greys", extent=floor.extent(), origin="upper", interpolation="nearest",
              alpha=0.8)  # fmt: skip
    cmap = plt.get_cmap("RdYlGn")
    s = a.config.spacing_m
    majors = [c.ellipse_m[0] for c in a.cells if math.isfinite(c.ellipse_m[0])]
    k = 0.45 * s / max(majors) if majors and max(majors) > 0 else 1.0
    for c in a.cells:
        ax.add_patch(Rectangle((c.x - s / 2, c.y - s / 2), s, s, color=cmap(c.pass_rate), alpha=0.55, lw=0))
        major, minor, angle = c.ellipse_m
        if math.isfinite(major):
            ax.add_patch(Ellipse((c.x, c.y), 2 * k * major, 2 * k * minor, angle=angle, fill=False, lw=0.8,
                                 color="black"))  # fmt: skip
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, 1))
    fig.colorbar(sm, ax=ax, shrink=0.7, label="share of starts that localize")
    ax.set_aspect("equal")
    ax.grid(True, lw=0.3, color="#888")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{a.share_localized:.0%} of {len(a.cells)} places localize ({a.judge} NDT, starts "
                 f"{a.config.drift_m:g} m / {a.config.drift_deg:g} deg off; ellipses: 1-sigma x {k:.3g})")  # fmt: skip
    return figure_png(fig)
