"""Benchmark: how well maps built from real drawings localize a LiDAR in the building people traced on them.

The real drawings of ``../shared/data`` (``floorplans_rmf``, ``floorplans_mlstruct``) come without their buildings
in 3D, but with the walls people traced on them. Those tracings are the true building here
(``plan2pcd.evaluation.traced.traced_scene``): every traced wall a box along its centre line, as thick as the
drawing's ink across it (0.1 to 0.8 m), from the floor to 3 m, over a floor. What the drawing shows besides the
traced walls (furniture, text, untraced walls) is not in that building, so every map is judged against walls
alone.

Each drawing is built as a new user would (``build_map(drawing, metres_per_pixel=S, gap_m=0.2)``, the scale
from the data set) in each wall mode, and judged by ``plan2pcd.evaluation.assess.assess_map``: places over the
drawing's free space every ``--spacing`` m, a VLP-16 scan simulated in the traced building at each, NDT
started 0.3 m and 3 degrees off in ``--headings`` directions; a start passes within 10 cm and 1 degree. Printed
per drawing and mode: the share of starts that pass and the median error.

The mode ``lidar`` is the reference a drawing's map is held to: the map a LiDAR driven through the traced building
would make (``plan2pcd.simulation.run.lidar_map``: a VLP-16 scan at every ``--drive-spacing`` m of the drawing's
free space, each at a random heading, at its true pose, voxel filtered at the gap). Its scans are its own (another
grid of places, other headings), so no judged scan is one the map was made from.

Run: ``.venv/bin/python benchmarks/bench_real_localization.py [--only NAME] [--walls lidar,fill,outline+floor,...]
[--spacing 4] [--resolution 2] [--leaf 1]`` (needs Open3D; ``lidar`` is the reference; ``MODE+floor`` builds with
``--floor``, ``MODE+classify`` with ``--ink classify``, ``MODE+all`` with ``--ink all``, the default). Progress goes
to stderr; the table to stdout.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

import plan2pcd
from bench_real_drawings import drawings, recommended, user_options  # the same drawings, found the same way
from plan2pcd.errors import Plan2PcdError
from plan2pcd.evaluation.assess import AssessConfig, Assessment, assess_map, drawing_floor
from plan2pcd.evaluation.traced import TracedWalls, point_segment_distances, traced_scene, wall_thicknesses
from plan2pcd.geometry.transforms import matrix_from_xyzrpy
from plan2pcd.recipe.model import BuildRecipe
from plan2pcd.simulation.lidar import VLP16
from plan2pcd.simulation.raycast import Raycaster
from plan2pcd.simulation.run import Simulation, lidar_map
from plan2pcd.simulation.scene import Scene

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
GAP_M = 0.2
HEIGHT_M = 3.0


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def lidar_reference(tw: TracedWalls, scene: Scene, recipe: BuildRecipe, spacing_m: float, clearance_m: float,
                    seed: int = 0) -> npt.NDArray[np.float64]:
    """The map a LiDAR driven through the traced building would make: a VLP-16 scan at every ``spacing_m`` of the
    drawing's free space (outside the traced walls), each at a random heading, put together at the true poses and
    voxel filtered at the gap."""
    xy = drawing_floor(recipe, spacing_m, clearance_m)[0]
    half = wall_thicknesses(tw) / 2
    inside = np.zeros(len(xy), dtype=bool)
    for (a, b), h in zip(tw.segments, half, strict=True):
        inside |= point_segment_distances(xy, a[None], b[None]) <= h
    rng = np.random.default_rng(seed)
    poses = [matrix_from_xyzrpy(float(x), float(y), VLP16.mount_height_m, 0, 0, float(rng.uniform(-math.pi, math.pi)))
             for x, y in xy[~inside]]  # fmt: skip
    scans, rings = [], []
    for pts, ring in Raycaster(scene, VLP16).scans(poses, rng):
        scans.append(pts)
        rings.append(ring)
    return lidar_map(Simulation(np.arange(len(poses), dtype=np.float64), poses, scans, rings), GAP_M)


def run_one(name: str, tw: TracedWalls, modes: list[str], cfg: AssessConfig, more: dict[str, Any],
            drive_spacing_m: float) -> list[dict[str, Any]]:  # fmt: skip
    scene = traced_scene(tw, HEIGHT_M)
    rows = []
    for mode in modes:
        row: dict[str, Any] = {"drawing": name, "walls": mode}
        walls, *extra = mode.split("+")
        t = time.perf_counter()
        if walls == "lidar":  # the reference: the places of the drawing's plain build, the map from the scans
            res = plan2pcd.build_map(tw.drawing, metres_per_pixel=tw.metres_per_pixel, gap_m=GAP_M, walls="fill",
                                     height_m=HEIGHT_M, **more)  # fmt: skip
            ref = lidar_reference(tw, scene, res.recipe, drive_spacing_m, cfg.clearance_m)
            row["build_s"] = time.perf_counter() - t
            row["chosen"] = "lidar"
            a = assess_map(ref, res.recipe, scene, cfg)
            rows.append(_scored(row, a, name, mode))
            continue
        try:
            # the mode's own +classify or +all over the drawing's options
            opts = {**more, **({"ink": "classify"} if "classify" in extra else {}),
                    **({"ink": "all"} if "all" in extra else {})}  # fmt: skip
            res = plan2pcd.build_map(tw.drawing, metres_per_pixel=tw.metres_per_pixel, gap_m=GAP_M, walls=walls,
                                     height_m=HEIGHT_M, floor="floor" in extra, **opts)  # fmt: skip
            row["build_s"] = time.perf_counter() - t
            row["chosen"] = res.report.figures.get("walls_chosen", walls)
            a = assess_map(res.points, res.recipe, scene, cfg)
        except Plan2PcdError as exc:
            row["error"] = str(exc).split(":")[0][:60]
            rows.append(row)
            log(f"  {name} {mode}: {row['error']}")
            continue
        rows.append(_scored(row, a, name, mode))
    return rows


def _scored(row: dict[str, Any], a: Assessment, name: str, mode: str) -> dict[str, Any]:
    errors = [c.error_m_median for c in a.cells if math.isfinite(c.error_m_median)]
    s = a.summary()
    row.update(places=s["cells"], starts=s["starts"], passed=s["passes"] / max(1, s["starts"]),
               error_median_m=float(np.median(errors)) if errors else math.nan)  # fmt: skip
    log(f"  {name} {mode}: {row['passed']:.0%} of {row['starts']} starts, median {row['error_median_m']:.3f} m")
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--only", default="", help="only drawings whose name contains this")
    ap.add_argument("--walls", default="fill,fill+floor,outline+floor,faces,survey,auto",
                    help="wall modes, comma-separated; MODE+floor adds --floor, MODE+classify --ink classify, "
                         "MODE+all --ink all; lidar: the reference, the map of a LiDAR driven through the "
                         "traced building")
    ap.add_argument("--drive-spacing", type=float, default=3.0,
                    help="the lidar reference: a scan every this many metres of free space")
    ap.add_argument("--spacing", type=float, default=4.0, help="places every this many metres")
    ap.add_argument("--user-options", action="store_true",
                    help="also the options a user would give: the walls' colour where the plan has one (the hotel), "
                         "edge binarization on the colour-coded airport")
    ap.add_argument("--recommended", action="store_true",
                    help="each drawing with the options docs/drawings.md recommends for its kind of plan (--ink "
                         "classify on CAD plots, the --user-options)")
    ap.add_argument("--headings", type=int, default=2)
    ap.add_argument("--resolution", type=float, default=AssessConfig.resolution_m, help="NDT's voxel side, metres")
    ap.add_argument("--leaf", type=float, default=AssessConfig.leaf_m, help="the scans' voxel grid filter, metres")
    args = ap.parse_args()
    found = [(n, tw) for n, tw in drawings(args.data) if args.only in n]
    if not found:
        sys.exit(f"bench_real_localization: no drawings with traced walls under {args.data}")
    modes = args.walls.split(",")
    cfg = AssessConfig(spacing_m=args.spacing, headings=args.headings, trials=1, resolution_m=args.resolution,
                       leaf_m=args.leaf)
    t0 = time.perf_counter()
    rows = []
    for name, tw in found:
        mine = recommended(name, tw) if args.recommended else user_options(name, tw) if args.user_options else {}
        rows += run_one(name, tw, modes, cfg, mine, args.drive_spacing)
    print(f"gap {GAP_M} m, walls 0 to {HEIGHT_M:g} m, places every {args.spacing:g} m, {args.headings} headings, "
          f"starts {cfg.drift_m} m / {cfg.drift_deg:g} deg off, pass within {cfg.max_error_m} m / "
          f"{cfg.max_error_deg:g} deg; judge {cfg.judge} (resolution {cfg.resolution_m} m, leaf {cfg.leaf_m} m)"
          + (f"; lidar: a scan every {args.drive_spacing:g} m" if "lidar" in modes else "") + "\n")
    print("| drawing | " + " | ".join(modes) + " |")
    print("|---|" + "---|" * len(modes))
    by = {(r["drawing"], r["walls"]): r for r in rows}
    for name, _ in found:
        cells = []
        for m in modes:
            r = by[(name, m)]
            if "error" in r:
                cells.append("refused")
                continue
            chosen = f" ({r['chosen']})" if m.split("+")[0] == "auto" else ""
            cells.append(f"{r['passed']:.0%}, {100 * r['error_median_m']:.1f} cm{chosen}")
        print(f"| {name} | " + " | ".join(cells) + " |")
    print(f"\npass share of the starts, median error of the places' medians; {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
