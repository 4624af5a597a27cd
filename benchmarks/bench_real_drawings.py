"""Benchmark: wall finding on real drawings, against the walls people traced on them.

Every level of the Open-RMF building maps that has traced walls (``floorplans_rmf``) and every floor of the
MLSTRUCT-FP file (``floorplans_mlstruct``) in ``../shared/data`` is built as a new user would build it:
``plan2pcd.build_map(drawing, metres_per_pixel=S, gap_m=0.1)``, S the drawing's own scale (the least-squares fit
of the RMF level's measurements, as ``--pair`` fits it; MLSTRUCT's ``scale`` field), every other option at its
default: Otsu binarization, no colour selection, no cleanup. The map's wall points above the floor
(``res.wall_points_xy``: for ``--walls survey`` the points above ``z_min + gap``) are scored by
``plan2pcd.evaluation.traced.wall_scores`` against the traced walls: precision (share of map points within the
tolerance of a traced wall) and recall (share of traced wall length within the tolerance of a map point).

Run: ``.venv/bin/python benchmarks/bench_real_drawings.py [--walls fill|outline|faces|survey|auto] [--ink all|classify]
[--scanned] [--json]`` (by default ``--walls fill --ink all``, the paper's method, the figures before any work on
wall finding, and build_map's default ink; ``--ink classify`` keeps only the ink told apart as walls and columns)
(``--walls survey`` needs Open3D; ``--accept-partial`` builds the surveys that cover too little of the building
instead of refusing them). Progress goes to stderr; the table (or JSON) to stdout.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import plan2pcd
from plan2pcd.errors import Plan2PcdError
from plan2pcd.evaluation.traced import (
    DEFAULT_SAMPLE_M,
    DEFAULT_TOLERANCE_M,
    TracedWalls,
    mlstruct_floors,
    read_mlstruct_floor,
    read_rmf_level,
    rmf_levels,
    wall_scores,
)
from plan2pcd.modes import Binarization, WallMode

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
GAP_M = 0.1
RMF_BUILDINGS = ("clinic", "airport_terminal", "hotel")
# Drawings whose walls are one colour of their own, as a user sees them (and picks them in the studio): the hotel
# draws its walls in one grey, its furniture, text and door swings in others. The clinic's walls are black like
# its furniture, the airport's grey like its zone borders, the MLSTRUCT sheets one colour throughout.
WALL_COLOUR_PLANS = ("rmf hotel",)
ZONE_PLANS = ("rmf airport_terminal",)  # colour-coded: zones of fill colour, their borders the walls


def wall_colour(drawing: Path) -> tuple[int, int, int]:
    """The drawing's most common colour that is not paper (every channel at 250 or more): its wall ink where the
    walls have a colour of their own."""
    import cv2

    bgr = cv2.imread(str(drawing), cv2.IMREAD_COLOR).reshape(-1, 3)
    ink = bgr[(bgr < 250).any(axis=1)]
    colours, counts = np.unique(ink, axis=0, return_counts=True)
    b, g, r = (int(v) for v in colours[int(np.argmax(counts))])
    return (r, g, b)


def user_options(name: str, tw: TracedWalls) -> dict[str, Any]:
    """What a user would give beyond the scale: the walls' colour on the plans that have one; on a colour-coded
    plan whose walls are its zones' borders, edge binarization, without the symbols' and labels' outlines (ink
    components under 800 px)."""
    if name.startswith(WALL_COLOUR_PLANS):
        return {"wall_color": wall_colour(tw.drawing)}
    if name.startswith(ZONE_PLANS):
        return {"binarization": "edges", "min_area_px": 800}
    return {}


# What docs/drawings.md tells a user of each kind of plan to give beyond the scale (--recommended): --ink classify
# for CAD plots with furniture, text and door swings (the clinic, the hotel, floor 302), the hotel's wall colour too;
# edges for the colour-coded airport; nothing for the sheets that show only wall outlines.
CAD_PLOTS = ("rmf clinic", "rmf hotel", "mlstruct 302")


def recommended(name: str, tw: TracedWalls) -> dict[str, Any]:
    """The options of ``--recommended`` for one drawing (see ``CAD_PLOTS``)."""
    out = user_options(name, tw)
    if name.startswith(CAD_PLOTS):
        out["ink"] = "classify"
    return out


def options_text(opts: dict[str, Any]) -> str:
    """Build options as the command line gives them."""
    words = []
    for k, v in opts.items():
        if k == "wall_color":
            words.append("--wall-color #{:02x}{:02x}{:02x}".format(*v))
        elif k == "min_area_px":
            words.append(f"--min-area {v}")
        else:
            words.append(f"--{k.replace('_', '-')} {v}")
    return " ".join(words) or "-"


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def drawings(data: Path) -> list[tuple[str, TracedWalls]]:
    """(name, traced walls) of every drawing with traced walls, RMF levels first."""
    out: list[tuple[str, TracedWalls]] = []
    for b in RMF_BUILDINGS:
        path = data / "floorplans_rmf" / f"{b}.building.yaml"
        if path.is_file():
            out += [(f"rmf {b} {lv}", read_rmf_level(path, lv)) for lv in rmf_levels(path)]
    fp = data / "floorplans_mlstruct" / "fp.json"
    if fp.is_file():
        out += [(f"mlstruct {f}", read_mlstruct_floor(fp, f)) for f in mlstruct_floors(fp)]
    return out


def warm_up(walls: str) -> None:
    """One tiny build first, so that one-off costs (numba's cached kernels, Open3D) stay out of the timings."""
    import cv2

    with tempfile.TemporaryDirectory() as tmp:
        img = np.full((200, 200), 255, np.uint8)
        cv2.rectangle(img, (20, 20), (180, 180), 0, 4)
        cv2.imwrite(f"{tmp}/box.png", img)
        plan2pcd.build_map(f"{tmp}/box.png", metres_per_pixel=0.05, gap_m=GAP_M, walls=walls)


def run_one(name: str, tw: TracedWalls, walls: str, tolerance: float, extra: dict[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {
        "drawing": name,
        "image": tw.drawing.name,
        "size_px": [tw.width_px, tw.height_px],
        "metres_per_pixel": tw.metres_per_pixel,
        "traced_segments": len(tw.segments),
        "traced_length_m": round(tw.total_length_m, 2),
        "clipped_length_m": round(tw.clipped_length_m, 2),
        "scale_args": tw.cli_scale_args(),
    }
    t0 = time.perf_counter()
    try:
        res = plan2pcd.build_map(tw.drawing, metres_per_pixel=tw.metres_per_pixel, gap_m=GAP_M, walls=walls, **extra)
    except Plan2PcdError as exc:
        row.update(error=str(exc), build_s=round(time.perf_counter() - t0, 2))
        return row
    row["build_s"] = round(time.perf_counter() - t0, 2)
    pts = res.wall_points_xy
    t1 = time.perf_counter()
    sc = wall_scores(pts, tw.segments, tolerance_m=tolerance, sample_m=DEFAULT_SAMPLE_M)
    row.update(
        map_points=len(res.points),
        wall_points_xy=len(pts),
        precision=round(sc.precision, 4),
        recall=round(sc.recall, 4),
        points_near=sc.points_near,
        found_length_m=round(sc.found_length_m, 2),
        score_s=round(time.perf_counter() - t1, 2),
        wall_pixels=res.report.figures.get("wall_pixels"),
        ink_classes_px=res.report.figures.get("ink_classes_px"),
        classify_s=res.report.timings_s.get("classify"),
        survey_coverage=res.report.figures.get("survey_coverage"),
        walls_chosen=res.report.figures.get("walls_chosen"),
    )
    return row


def table(rows: list[dict[str, Any]]) -> str:
    survey = any(r.get("survey_coverage") is not None for r in rows)
    chosen = any(r.get("walls_chosen") is not None for r in rows)
    given = any("user_options" in r for r in rows)
    head = "| drawing | size px | m/px | map points | wall points (2D) | precision | recall | build s |"
    head += " survey coverage |" if survey else ""
    head += " walls chosen |" if chosen else ""
    head += " options |" if given else ""
    lines = [head, "|---|---|---|---|---|---|---|---|" + ("---|" if survey else "") + ("---|" if chosen else "")
             + ("---|" if given else "")]
    refused = []
    for r in rows:
        size = f"{r['size_px'][0]} x {r['size_px'][1]}"
        extra = (" - |" if survey else "") + (" - |" if chosen else "")
        opts = f" {options_text(r.get('user_options', {}))} |" if given else ""
        if "error" in r:
            refused.append(f"{r['drawing']}: {r['error']}")
            lines.append(f"| {r['drawing']} | {size} | {r['metres_per_pixel']:.5f} | refused | - | - | - | "
                         f"{r['build_s']:.2f} |" + extra + opts)  # fmt: skip
            continue
        cov = r.get("survey_coverage")
        extra = (f" {cov:.3f} |" if cov is not None else " - |") if survey else ""
        extra += f" {r['walls_chosen']} |" if chosen else ""
        extra += opts
        lines.append(
            f"| {r['drawing']} | {size} | {r['metres_per_pixel']:.5f} | {r['map_points']:,} | {r['wall_points_xy']:,} "
            f"| {r['precision']:.3f} | {r['recall']:.3f} | {r['build_s']:.2f} |{extra}"
        )
    if refused:
        lines += ["", "refused:"] + [f"- {x}" for x in refused]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--walls", choices=[m.value for m in WallMode], default="fill",
                    help="wall mode (default fill)")
    ap.add_argument("--ink", choices=["all", "classify"], default="all",
                    help="all: every pixel of ink is wall (the default, build_map's too, as the paper's method); "
                         "classify: only walls and columns")
    ap.add_argument("--scanned", action="store_true", help="build with --scanned (paper light evened out)")
    ap.add_argument("--binarization", choices=[b.value for b in Binarization], default=None,
                    help="how ink is told from paper (default: build_map's, Otsu; edges: where the colour changes)")
    ap.add_argument("--min-area", type=int, default=None, help="drop ink components under this many pixels")
    ap.add_argument("--edge-step", type=int, default=None, help="with --binarization edges: the colour step (1-255)")
    ap.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE_M, help="metres (default 0.25)")
    ap.add_argument("--data", type=Path, default=DATA, help="the shared data folder (default ../shared/data)")
    ap.add_argument("--only", default=None, help="only drawings whose name contains this text")
    ap.add_argument(
        "--accept-partial",
        action="store_true",
        help="with --walls survey: build partial surveys instead of refusing them (not the default)",
    )
    ap.add_argument("--user-options", action="store_true",
                    help="also the options a user would give: the walls' colour where the plan has one (the hotel), "
                         "edge binarization on the colour-coded airport")
    ap.add_argument("--recommended", action="store_true",
                    help="each drawing with the options docs/drawings.md recommends for its kind of plan (--ink "
                         "classify on CAD plots, the --user-options); an options column in the table")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON instead of the table")
    args = ap.parse_args()
    if not args.data.is_dir():
        sys.exit(f"bench_real_drawings: no data at {args.data}")
    if args.accept_partial and args.walls != "survey":
        sys.exit("bench_real_drawings: --accept-partial goes with --walls survey")
    extra: dict[str, Any] = {"survey_accept_partial": True} if args.accept_partial else {}
    extra["ink"] = args.ink
    if args.scanned:
        extra["scanned"] = True
    if args.binarization is not None:
        extra["binarization"] = args.binarization
    if args.min_area is not None:
        extra["min_area_px"] = args.min_area
    if args.edge_step is not None:
        extra["edge_step"] = args.edge_step
    found = [(n, tw) for n, tw in drawings(args.data) if args.only is None or args.only in n]
    log(f"{len(found)} drawings; walls={args.walls}, ink={args.ink}, gap {GAP_M} m, tolerance {args.tolerance} m; "
        "warming up")
    warm_up(args.walls)
    rows = []
    t_all = time.perf_counter()
    for i, (name, tw) in enumerate(found, 1):
        log(f"[{i}/{len(found)}] {name}: {tw.width_px} x {tw.height_px} px at {tw.metres_per_pixel:.5f} m/px ...")
        mine = recommended(name, tw) if args.recommended else user_options(name, tw) if args.user_options else {}
        row = run_one(name, tw, args.walls, args.tolerance, {**extra, **mine})
        if mine:
            row["user_options"] = {k: list(v) if isinstance(v, tuple) else v for k, v in mine.items()}
        rows.append(row)
        if "error" in row:
            log(f"    refused after {row['build_s']:.2f} s: {row['error']}")
        else:
            log(f"    {row['map_points']:,} points in {row['build_s']:.2f} s: precision {row['precision']:.3f}, "
                f"recall {row['recall']:.3f}")  # fmt: skip
    options = {
        "walls": args.walls,
        "ink": args.ink,
        "scanned": args.scanned,
        "gap_m": GAP_M,
        "scale": "metres_per_pixel from the drawing's data (RMF: least squares over its measurements)",
        "binarization": args.binarization or "otsu",
        "min_area_px": args.min_area or 0,
        "other_options": "defaults (no min thickness, no ignore/crop; "
                         + ("the wall colour on " + ", ".join(WALL_COLOUR_PLANS) + "; edges, min area 800 px on "
                            + ", ".join(ZONE_PLANS) if args.user_options or args.recommended else "no wall colour")
                         + ("; --ink classify on " + ", ".join(CAD_PLOTS) if args.recommended else "") + ")",
        **({"survey_accept_partial": True} if args.accept_partial else {}),
        "tolerance_m": args.tolerance,
        "sample_m": DEFAULT_SAMPLE_M,
    }
    env = {"plan2pcd": plan2pcd.__version__, "python": platform.python_version(), "cpus": os.cpu_count(),
           "total_s": round(time.perf_counter() - t_all, 1)}  # fmt: skip
    if args.json:
        print(json.dumps({"options": options, "environment": env, "rows": rows}, indent=2))
        return
    partial = " (partial surveys accepted)" if args.accept_partial else ""
    scanned = ", scanned" if args.scanned else ""
    edges = f", binarization {args.binarization}" if args.binarization else ""
    edges += f", edge step {args.edge_step}" if args.edge_step else ""
    edges += f", min area {args.min_area} px" if args.min_area else ""
    print(f"walls={args.walls}{partial}, ink={args.ink}{scanned}{edges}, gap {GAP_M} m, scale from the drawing's data, "
          "every other option at its "
          f"default; tolerance {args.tolerance} m, traced walls sampled every {DEFAULT_SAMPLE_M} m")  # fmt: skip
    print()
    print(table(rows))
    print()
    print(f"total {env['total_s']} s on {env['cpus']} CPUs (plan2pcd {env['plan2pcd']}, Python {env['python']})")


if __name__ == "__main__":
    main()
