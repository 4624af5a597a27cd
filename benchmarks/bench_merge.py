"""Benchmark: placing a tablet scan (a machine with the room corner scanned with it) from rough starts.

Starts 1 m away in eight directions and 15 degrees off either way (16 starts); prints how many ``merge``
placements land within 2 cm and 0.5 degrees of the true pose, their verdicts, and the time per placement.
The scene is the one of ``tests/test_merge.py``: a 10 x 8 m room drawn with 0.2 m walls, built at a 0.1 m
gap with ``--walls outline``, and a scan of a 0.8 x 0.6 x 0.9 m machine with 2 m of each wall of the corner.

Run: ``.venv/bin/python benchmarks/bench_merge.py``.
"""

from __future__ import annotations

import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from tests.helpers import draw_walls  # noqa: E402
from tests.test_merge import MPP, ROOM, T_TRUE, _scan_in_map  # noqa: E402

from plan2pcd import build_map  # noqa: E402
from plan2pcd.edits.registration import register_scan  # noqa: E402
from plan2pcd.geometry.transforms import matrix_from_xyzrpy, pose_error, transform_points  # noqa: E402
from plan2pcd.io.pcd import read_pcd  # noqa: E402


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        draw_walls(tmp / "room.png", (1000, 800), ROOM)
        build_map(tmp / "room.png", tmp / "map.pcd", metres_per_pixel=MPP, gap_m=0.1, height_m=2.5, walls="outline")
        map_pts = read_pcd(tmp / "map.pcd").points
        scan = transform_points(np.linalg.inv(T_TRUE), _scan_in_map(np.random.default_rng(5)))
        ok, times, verdicts = 0, [], []
        for k in range(8):
            a = 2 * math.pi * k / 8
            for yaw in (-15.0, 15.0):
                start = T_TRUE @ matrix_from_xyzrpy(math.cos(a), math.sin(a), 0, 0, 0, math.radians(yaw))
                t = time.perf_counter()
                p = register_scan(map_pts, scan, start, 0.1)
                times.append(time.perf_counter() - t)
                dt, dr = pose_error(p.T_map_scan, T_TRUE)
                ok += dt < 0.02 and dr < 0.5
                verdicts.append(p.verdict)
        print(f"scan of {len(scan):,} points, map of {len(map_pts):,} points (0.1 m gap)")
        print(f"starts 1 m and 15 deg off: {ok} of 16 within 2 cm and 0.5 deg; verdicts: "
              + ", ".join(f"{v} {verdicts.count(v)}" for v in sorted(set(verdicts))))  # fmt: skip
        print(f"time per placement: median {statistics.median(times):.2f} s, max {max(times):.2f} s")


if __name__ == "__main__":
    main()
