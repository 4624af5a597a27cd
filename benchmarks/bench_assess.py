"""Benchmark: ``plan2pcd assess`` on the bundled factory, in one process and on a Dask cluster.

The sample factory built with ``--walls survey`` at gap 0.2 m; ``assess_map`` with the defaults (places every 2 m,
4 headings, 2 starts each, 0.3 m and 3 degrees off), or ``--spacing`` and ``--judge`` as given (the target: at most
60 s for places every 1 m, 4 headings, on 2 cores). Printed: the time in one process with NDT's score on one
thread (the reference) and on all cores, and on a Dask ``LocalCluster`` of ``--workers`` processes of one thread
each (its start timed apart); per start; and whether the cluster's cells are the same as one process's.

Run: ``.venv/bin/python benchmarks/bench_assess.py [--workers 2] [--spacing 2.0] [--judge pcl]``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

from plan2pcd import build_map
from plan2pcd.evaluation.assess import AssessConfig, assess_cells, assess_map, drawing_floor
from plan2pcd.recipe.model import load_recipe
from plan2pcd.sample import write_sample


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--spacing", type=float, default=2.0)
    ap.add_argument("--judge", choices=("pcl", "autoware"), default="pcl")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        write_sample(tmp)
        res = build_map(load_recipe(Path(tmp) / "factory_recipe.yaml").with_options(walls="survey"))
        run(res, args.workers, AssessConfig(spacing_m=args.spacing, judge=args.judge))


def run(res: Any, workers: int, cfg: AssessConfig) -> None:
    from distributed import LocalCluster

    xy, model, _, surface = drawing_floor(res.recipe, cfg.spacing_m, cfg.clearance_m)  # as assess_map casts
    starts = len(xy) * cfg.headings * cfg.trials
    print(f"factory survey map: {len(res.points):,} points; {len(xy)} places every {cfg.spacing_m:g} m, "
          f"{starts:,} starts; judge {cfg.judge}")  # fmt: skip
    times = {}
    for threads in (1, 0):
        t0 = time.perf_counter()
        cells = assess_cells(res.points, model, xy, cfg, list(range(len(xy))), threads, surface=surface)
        times[threads] = time.perf_counter() - t0
    print(f"one process, one thread:  {times[1]:.1f} s ({times[1] / starts * 1e3:.1f} ms per start; reference)")
    print(f"one process, all cores:   {times[0]:.1f} s ({times[1] / times[0]:.2f} x the reference)")
    t0 = time.perf_counter()
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        up = time.perf_counter() - t0
        t0 = time.perf_counter()
        a = assess_map(res.points, res.recipe, config=cfg, scheduler=cl.scheduler_address, chunks=workers)
        dt = time.perf_counter() - t0
    same = json.dumps([c.to_dict() for c in a.cells]) == json.dumps([c.to_dict() for c in cells])
    print(f"Dask, {workers} workers:         {dt:.1f} s ({times[1] / dt:.2f} x the reference; its start "
          f"{up:.1f} s apart); cells the same as one process's: {same}")


if __name__ == "__main__":
    main()
