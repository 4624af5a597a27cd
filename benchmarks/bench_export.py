"""Benchmark: cutting a 10-million-point map into Autoware tiles of 20 m.

Prints the time of ``export_autoware`` (tiles, metadata, projector file) beside writing the same points as one
PCD file (``export_autoware`` with ``tile_size_m=None``), measured in the same run.

Run: ``.venv/bin/python benchmarks/bench_export.py [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from plan2pcd.export.autoware import export_autoware


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    n = 10_000_000
    pts = np.c_[rng.uniform(0, 300, n), rng.uniform(0, 200, n), rng.uniform(0, 5, n)].astype(np.float32)
    pts = pts.astype(np.float64)
    tiles, single = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeats):
            t = time.perf_counter()
            rep = export_autoware(pts, Path(tmp) / f"t{k}", tile_size_m=20)
            tiles.append(time.perf_counter() - t)
            t = time.perf_counter()
            export_autoware(pts, Path(tmp) / f"s{k}", tile_size_m=None)
            single.append(time.perf_counter() - t)
    print(f"{n:,} points over 300 x 200 m into {len(rep.tiles)} tiles of 20 m: median {statistics.median(tiles):.2f} s "
          f"(target <= 3 s); one PCD file of the same points: {statistics.median(single):.2f} s; "
          f"ratio {statistics.median(tiles) / statistics.median(single):.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
