"""Benchmark: building a map from an A0 sheet scanned at 300 dpi (14,000 x 10,000 px).

Prints each figure beside a reference measured in the same run:
- the whole build (``build_map``, drawing to PCD file) in a fresh process, wall time and peak memory, beside
  decoding the same PNG alone (``cv2.imread``);
- the same build with ``--ink classify`` (ink classes told apart by shape), and with ``--walls fill`` (the
  paper's method; the default is ``auto``, which takes the faces map on this sheet), run alternately with the
  default build, with the classification step's own time;
- the 2D voxel grid filter (``voxel_grid_2d`` on the wall mask) beside Open3D's ``voxel_down_sample`` (C++)
  on the same wall pixels as 3D points;
- what large arrays cost in a fresh process: filling a new one the first time and again, and OpenCV's dilation
  over its input beside into another array.

Run: ``.venv/bin/python benchmarks/bench_build.py [--repeats 5]`` (needs the ``bench`` extra for Open3D).
``--against CHECKOUT`` only compares the default and ``--ink classify`` builds with another revision's working tree
(``git worktree add /tmp/before REV``), the two run alternately.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

WIDTH, HEIGHT = 14_000, 10_000
DPI, SCALE = 300, 100
MPP = 0.0254 / DPI * SCALE  # 0.00847 m/px: the sheet shows 118 x 85 m
GAP = 0.2


def make_drawing(path: Path) -> dict[str, float]:
    """A factory-like plan: thick outer walls, a grid of rooms with doors, pillars, text and dimension lines."""
    img = np.full((HEIGHT, WIDTH), 255, dtype=np.uint8)
    px = lambda m: round(m / MPP)  # noqa: E731
    m0, outer, inner = px(2.0), px(0.3), px(0.15)
    x_end, y_end = WIDTH - m0, HEIGHT - m0
    img[m0 : m0 + outer, m0:x_end] = 0
    img[y_end - outer : y_end, m0:x_end] = 0
    img[m0:y_end, m0 : m0 + outer] = 0
    img[m0:y_end, x_end - outer : x_end] = 0
    room_w, room_h, door = px(8.0), px(6.0), px(1.0)
    for x in range(m0 + room_w, x_end - outer, room_w):  # vertical walls with a door per room
        for y in range(m0, y_end, room_h):
            img[y : min(y + room_h - door, y_end), x : x + inner] = 0
    for y in range(m0 + room_h, y_end - outer, room_h):  # horizontal walls with a door per room
        for x in range(m0, x_end, room_w):
            img[y : y + inner, x + door : min(x + room_w, x_end)] = 0
    for x in range(m0 + room_w // 2, x_end, room_w):  # pillars, text and dimension lines
        for y in range(m0 + room_h // 2, y_end, room_h):
            img[y - px(0.25) : y + px(0.25), x - px(0.25) : x + px(0.25)] = 0
            cv2.putText(img, "ROOM 12.5 m2", (x - 300, y - 200), cv2.FONT_HERSHEY_SIMPLEX, 3, 0, 4)
            cv2.line(img, (x - 400, y + 250), (x + 400, y + 250), 0, 2)
    cv2.imwrite(str(path), img)
    return {"wall_fraction": float((img == 0).mean())}


CHILD = r"""
import json, resource, sys, time
t0 = time.perf_counter()
from plan2pcd import build_map
import cv2, numpy as np
# numba kernels load here, outside the timed build: a small room built the same way first
room = np.full((300, 400), 255, np.uint8)
cv2.rectangle(room, (20, 20), (380, 280), 0, 8)
cv2.putText(room, "ROOM 12", (120, 150), cv2.FONT_HERSHEY_SIMPLEX, 1, 0, 2)
cv2.imwrite(sys.argv[2] + ".room.png", room)
build_map(sys.argv[2] + ".room.png", sys.argv[2] + ".room.pcd", force=True, metres_per_pixel=0.02, gap_m=0.2,
          ink=sys.argv[5], walls=sys.argv[6])
t1 = time.perf_counter()
res = build_map(sys.argv[1], sys.argv[2], force=True, metres_per_pixel=float(sys.argv[3]), gap_m=float(sys.argv[4]),
                min_thickness_px=8, ink=sys.argv[5], walls=sys.argv[6])
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "build_s": t2 - t1, "points": len(res.points),
                  "walls_chosen": res.report.figures.get("walls_chosen"),
                  "peak_rss_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20,
                  "timings": res.report.timings_s}))
"""

# What the build's large arrays cost on this machine, in a fresh process: filling a new array of the sheet's size
# the first time and again (once the process has used that much memory), and OpenCV's dilation of the sheet's ink
# over its input and into another array.
MEMORY_CHILD = r"""
import json, sys, time
import cv2, numpy as np
n = int(sys.argv[1])
t0 = time.perf_counter(); a = np.ones(n, np.uint8); t1 = time.perf_counter()
del a
t2 = time.perf_counter(); b = np.ones(n, np.uint8); t3 = time.perf_counter()
image = cv2.imread(sys.argv[2], cv2.IMREAD_GRAYSCALE)
ink = np.empty_like(image); cv2.threshold(image, 127, 1, cv2.THRESH_BINARY_INV, dst=ink)
kernel = np.ones((8, 8), np.uint8)
eroded = np.empty_like(ink); other = np.empty_like(ink); other[:] = 0
over, into = [], []
for _ in range(3):
    cv2.erode(ink, kernel, dst=eroded)
    t = time.perf_counter(); cv2.dilate(eroded, kernel, dst=eroded); over.append(time.perf_counter() - t)
    cv2.erode(ink, kernel, dst=eroded)
    t = time.perf_counter(); cv2.dilate(eroded, kernel, dst=other); into.append(time.perf_counter() - t)
print(json.dumps({"first_s": t1 - t0, "again_s": t3 - t2, "over_s": sorted(over)[1], "into_s": sorted(into)[1],
                  "threads": cv2.getNumThreads()}))
"""


def median(xs: list[float]) -> float:
    return float(statistics.median(xs))


def compare(child: Any, checkout: Path, repeats: int) -> None:
    """The default and the --ink classify builds with this code and with a checkout's, run alternately (so that
    both see the same load), each in a fresh process as above."""
    src = (checkout / "src").resolve()
    if not (src / "plan2pcd").is_dir():
        raise SystemExit(f"--against: expected a checkout of plan2pcd (with src/plan2pcd), got {checkout}")
    for ink in ("all", "classify"):
        child(ink, src=src)  # untimed: numba compiles and caches the checkout's kernels if it has not yet
        child(ink)
        ours, theirs = [], []
        for _ in range(repeats):
            theirs.append(child(ink, src=src)["build_s"])
            ours.append(child(ink)["build_s"])
        print(f"build_map --ink {ink}: median {median(ours):.2f} s over {repeats} runs, beside {median(theirs):.2f} s "
              f"with {checkout}'s code in the same run; ratio {median(ours) / median(theirs):.2f}x")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument(
        "--against", type=Path, default=None, metavar="CHECKOUT",
        help="only compare: the default and --ink classify builds, alternately with this code and with the code of "
             "CHECKOUT (another revision's working tree: its src/ first on the path)",
    )  # fmt: skip
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        drawing = Path(tmp) / "a0_300dpi.png"
        facts = make_drawing(drawing)
        print(f"drawing: {WIDTH} x {HEIGHT} px at {MPP:.5f} m/px, {facts['wall_fraction']:.1%} ink, gap {GAP} m")

        decode = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            cv2.imread(str(drawing), cv2.IMREAD_GRAYSCALE)
            decode.append(time.perf_counter() - t)

        def child(ink: str, walls: str = "auto", src: Path | None = None) -> dict[str, Any]:
            env = dict(os.environ)
            if src is not None:
                env["PYTHONPATH"] = os.pathsep.join([str(src), *filter(None, [env.get("PYTHONPATH")])])
            out = subprocess.run(
                [sys.executable, "-c", CHILD, str(drawing), str(Path(tmp) / "map.pcd"), str(MPP), str(GAP), ink,
                 walls],
                capture_output=True,
                text=True,
                check=True,
                env=env,
            )
            return dict(json.loads(out.stdout))

        if args.against is not None:
            compare(child, args.against, args.repeats)
            return

        child("classify")  # untimed: numba compiles and caches its kernels if it has not yet
        runs, classified, faced = [], [], []
        for _ in range(args.repeats):  # alternately, so that the builds see the same load
            runs.append(child("all"))
            classified.append(child("classify"))
            faced.append(child("all", "fill"))
        build = median([r["build_s"] for r in runs])
        peak = max(r["peak_rss_gb"] for r in runs)
        steps = {k: median([r["timings"][k] for r in runs]) for k in runs[0]["timings"]}
        print(
            f"build_map, drawing to PCD: median {build:.2f} s over {args.repeats} runs (target <= 2.0 s); "
            f"decoding the PNG alone: {median(decode):.2f} s; ratio {build / median(decode):.2f}x"
        )
        print("  steps (median s): " + ", ".join(f"{k} {v:.2f}" for k, v in steps.items()))
        build_c = median([r["build_s"] for r in classified])
        steps_c = {k: median([r["timings"][k] for r in classified]) for k in classified[0]["timings"]}
        print(
            f"build_map with --ink classify: median {build_c:.2f} s over {args.repeats} runs (target <= 2.0 s), "
            f"beside {build:.2f} s for the default build in the same run; ratio {build_c / build:.2f}x; "
            f"the classify step: median {steps_c['classify']:.2f} s"
        )
        print("  steps (median s): " + ", ".join(f"{k} {v:.2f}" for k, v in steps_c.items()))
        print(
            f"  peak memory {max(r['peak_rss_gb'] for r in classified):.2f} GB (target <= 2.5 GB); "
            f"points {classified[0]['points']:,}"
        )
        build_f = median([r["build_s"] for r in faced])
        print(
            f"build_map with --walls fill (the paper's method): median {build_f:.2f} s over {args.repeats} runs, "
            f"beside {build:.2f} s for the default build (auto: {runs[0]['walls_chosen']}) in the same run; ratio "
            f"{build / build_f:.2f}x; peak memory {max(r['peak_rss_gb'] for r in faced):.2f} GB; "
            f"points {faced[0]['points']:,}"
        )
        cli = []
        exe = Path(sys.executable).with_name("plan2pcd")
        for _ in range(args.repeats):
            t = time.perf_counter()
            subprocess.run(
                [
                    str(exe),
                    "build",
                    str(drawing),
                    "-o",
                    str(Path(tmp) / "cli.pcd"),
                    "--force",
                    "-q",
                    "--metres-per-pixel",
                    str(MPP),
                    "--gap",
                    str(GAP),
                    "--min-thickness",
                    "8",
                ],
                check=True,
            )
            cli.append(time.perf_counter() - t)
        print(
            f"the whole command, process start to exit (imports, numba kernels loaded from cache): "
            f"median {median(cli):.2f} s"
        )
        print(f"peak memory of the build process: {peak:.2f} GB (target <= 2.5 GB); points {runs[0]['points']:,}")

        from plan2pcd.drawing.cleanup import wall_mask
        from plan2pcd.drawing.sampling import voxel_grid_2d
        from plan2pcd.recipe.model import BuildRecipe

        image = cv2.imread(str(drawing), cv2.IMREAD_GRAYSCALE)
        mask = wall_mask(image, BuildRecipe.create(drawing, metres_per_pixel=MPP, min_thickness_px=8).preprocess)
        cell = GAP / MPP
        voxel_grid_2d(mask, cell)  # compiled and loaded before timing
        ours, theirs = [], []
        rows, cols = np.nonzero(mask)
        pts = np.stack([cols + 0.5, rows + 0.5, np.zeros(len(rows))], axis=1)
        try:
            import open3d as o3d
        except ImportError:
            o3d = None
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)) if o3d else None
        for _ in range(args.repeats):
            t = time.perf_counter()
            s = voxel_grid_2d(mask, cell)
            ours.append(time.perf_counter() - t)
            if cloud is not None:
                t = time.perf_counter()
                down = cloud.voxel_down_sample(cell)
                theirs.append(time.perf_counter() - t)
        line = (
            f"2D voxel grid filter on {len(rows):,} wall pixels: "
            f"plan2pcd {median(ours) * 1e3:.0f} ms ({len(s.cells):,} cells)"
        )
        if theirs:
            line += (
                f"; Open3D voxel_down_sample {median(theirs) * 1e3:.0f} ms ({len(down.points):,} voxels); "
                f"ratio plan2pcd/Open3D {median(ours) / median(theirs):.2f} (target <= 1.0)"
            )
        print(line)

        out = subprocess.run([sys.executable, "-c", MEMORY_CHILD, str(WIDTH * HEIGHT), str(drawing)],
                             capture_output=True, text=True, check=True)  # fmt: skip
        mem = json.loads(out.stdout)
        print(
            f"a new {WIDTH * HEIGHT / 1e6:.0f} MB array, filled in a fresh process: the first time "
            f"{mem['first_s']:.3f} s, again after it was freed {mem['again_s']:.3f} s; OpenCV's 8 x 8 dilation of the "
            "sheet's ink "
            f"({mem['threads']} threads): over its input {mem['over_s']:.3f} s, into another array "
            f"{mem['into_s']:.3f} s (medians of 3)"
        )


if __name__ == "__main__":
    main()
