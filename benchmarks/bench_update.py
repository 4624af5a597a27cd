"""Benchmark: a region update on a map of about 2 million points.

Prints the time of removing the points in a 10 x 10 m region (``update_points``, in memory) and of the whole
``update_map`` call (read the PCD, check its recipe, update, write the PCD and its recipe), beside the time of
just reading and writing the same PCD file, measured in the same run.

Run: ``.venv/bin/python benchmarks/bench_update.py [--repeats 5]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_ndt import draw, factory_rects
from plan2pcd import build_map
from plan2pcd.edits.region import update_points
from plan2pcd.io.pcd import encode_pcd, read_pcd
from plan2pcd.pipeline.edit import update_map

REGION = np.array([[40.0, 20.0], [50.0, 20.0], [50.0, 30.0], [40.0, 30.0]])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        draw(factory_rects(), (100.0, 60.0), tmp / "f.png")
        res = build_map(tmp / "f.png", tmp / "map.pcd", metres_per_pixel=0.02, gap_m=0.07, height_m=4.5)
        n = len(res.points)
        print(f"map: 100 x 60 m factory at 0.07 m gap, {n:,} points, {(tmp / 'map.pcd').stat().st_size / 1e6:.1f} MB")
        pts = read_pcd(tmp / "map.pcd").points
        mem, whole, io = [], [], []
        for k in range(args.repeats):
            t = time.perf_counter()
            r = update_points(pts, REGION)
            mem.append(time.perf_counter() - t)
            t = time.perf_counter()
            rep = update_map(tmp / "map.pcd", tmp / f"out{k}.pcd", REGION, action="remove")
            whole.append(time.perf_counter() - t)
            t = time.perf_counter()
            (tmp / "copy.pcd").write_bytes(encode_pcd(read_pcd(tmp / "map.pcd").points))
            io.append(time.perf_counter() - t)
        print(f"region of 10 x 10 m: {r.removed:,} points removed, {r.kept:,} kept")
        print(f"update_points (in memory): median {statistics.median(mem) * 1e3:.0f} ms")
        print(f"update_map (file to file, recipe checked and extended): median {statistics.median(whole):.2f} s "
              f"(target <= 0.5 s); reading and writing the same PCD alone: {statistics.median(io):.2f} s; "
              f"ratio {statistics.median(whole) / statistics.median(io):.2f}")  # fmt: skip
        assert rep.removed == r.removed


if __name__ == "__main__":
    main()
