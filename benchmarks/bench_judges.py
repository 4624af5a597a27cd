"""Benchmark: the two NDT judges against the programs they follow, on the same inputs, in the same run.

``--judge autoware`` against tier4 ndt_omp's ``MultiGridNormalDistributionsTransform`` (Autoware Universe's
NDT), run by ``tools/ndt_omp_ref`` with one thread; ``--judge pcl`` against PCL 1.13's
``NormalDistributionsTransform`` (``../shared/tools/pcl_ndt_ref``). For each case: the difference of the final
poses, TP and NVTL of both, iterations, and the alignment's time (medians of ``--repeats``; ndt_omp times its
own ``align`` calls, plan2pcd's are timed around ``NdtMatcher.align``, both on one thread).

Cases: the real scan pair (``../shared/data/lidar_scan_pair``), PCL's tutorial room scans
(``../shared/data/pcl_room_scans``), and two simulated VLP-16 scans against maps of the sample drawing (``--walls
fill --floor`` and ``--walls outline --floor``). The autoware cases run at ndt_scan_matcher's settings
(resolution 2.0 m, step 0.1, epsilon 0.01, 30 iterations) with the scan's voxel leaf of each case; the pcl cases
at epsilon 1e-6, so that both run to convergence under their different stopping rules.

Last, the sensitivity of PCL's own result on the real pair (resolution 1.0, leaf 1.0): PCL started at the
identity and at guesses 1 micrometre away, and plan2pcd's pcl judge from the same guesses.

Run: ``.venv/bin/python benchmarks/bench_judges.py [--repeats 11]``. References: ``INSTALL_DEPS=1
../shared/tools/pcl_ndt_ref/build.sh`` and ``NDT_OMP_SRC=<checkout of tier4/ndt_omp> tools/ndt_omp_ref/build.sh``
(binaries in /tmp, or set PCL_NDT_REF and NDT_OMP_REF). A missing reference leaves its lines out.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench_ndt import DATA, pcl_binary, vlp16_scan, wall_boxes
from plan2pcd import build_map
from plan2pcd.geometry.transforms import matrix_from_xyzrpy, pose_error, xyzrpy_from_matrix
from plan2pcd.io.pcd import read_pcd, write_pcd
from plan2pcd.localization.config import NdtConfig
from plan2pcd.localization.matcher import NdtMatcher
from plan2pcd.sample import sample_path, sample_truth


def omp_binary() -> Path | None:
    path = Path(os.environ.get("NDT_OMP_REF", "/tmp/ndt_omp_ref_build/ndt_omp_ref"))
    return path if path.is_file() else None


def run_ref(exe: Path, target: Path, source: Path, init: np.ndarray, cfg: NdtConfig, repeats: int = 1) -> dict:
    x, y, z, roll, pitch, yaw = xyzrpy_from_matrix(init)
    cmd = [str(exe), "--target", str(target), "--source", str(source), "--init",
           *map(repr, (x, y, z, roll, pitch, yaw)), "--resolution", str(cfg.resolution_m), "--step-size",
           str(cfg.step_size), "--epsilon", str(cfg.trans_epsilon), "--max-iter", str(cfg.max_iterations),
           "--leaf", str(cfg.leaf_m)]  # fmt: skip
    if "ndt_omp" in exe.name:
        cmd += ["--threads", "1", "--repeats", str(repeats)]
    return json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout)


def compare(name: str, exe: Path | None, target: Path, source: Path, init: np.ndarray, cfg: NdtConfig,
            repeats: int) -> None:  # fmt: skip
    if exe is None:
        return
    map_pts, scan = read_pcd(target).points, read_pcd(source).points
    matcher = NdtMatcher(map_pts, cfg)
    matcher.align(scan, init)  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = matcher.align(scan, init)
        times.append((time.perf_counter() - t0) * 1e3)
    ref = run_ref(exe, target, source, init, cfg, repeats)
    dt, dr = pose_error(res.T_map_sensor, np.array(ref["transform"]).reshape(4, 4))
    tp, ref_tp = res.transformation_probability, ref["transformation_probability"]
    nvtl, ref_nvtl = res.nvtl, ref["nvtl"]
    print(f"\n## {name}: judge {cfg.judge.value}, resolution {cfg.resolution_m:g}, leaf {cfg.leaf_m:g}, epsilon "
          f"{cfg.trans_epsilon:g} ({res.scan_points_used:,} scan points, {len(matcher.voxels):,} voxels)")  # fmt: skip
    print(f"  pose: {dt * 100:.3f} cm, {dr:.4f} deg apart (target 1 cm, 0.05 deg)")
    print(f"  TP {tp:.4f} / {ref_tp:.4f} ({abs(tp / ref_tp - 1) * 100:.2f} %), NVTL {nvtl:.4f} / {ref_nvtl:.4f} "
          f"({abs(nvtl / ref_nvtl - 1) * 100:.2f} %); iterations {res.iterations} / {ref['iterations']}")  # fmt: skip
    if "ndt_omp" in exe.name:
        ours = statistics.median(times)
        print(f"  align, one thread: plan2pcd {ours:.1f} ms, ndt_omp {ref['align_ms']:.1f} ms, ratio "
              f"{ours / ref['align_ms']:.2f} (target <= 1.0)")  # fmt: skip


def sensitivity(exe: Path | None) -> None:
    pair = DATA / "lidar_scan_pair"
    if exe is None or not pair.is_dir():
        return
    target, source = pair / "251370668.pcd", pair / "251371071.pcd"
    cfg = NdtConfig(resolution_m=1.0, leaf_m=1.0, trans_epsilon=1e-6, threads=1)
    matcher = NdtMatcher(read_pcd(target).points, cfg)
    scan = read_pcd(source).points
    print("\n## sensitivity: the real pair, judge pcl, resolution 1.0, leaf 1.0, epsilon 1e-6, from guesses 1 um "
          "apart")  # fmt: skip
    print("  guess (x, y, z offset)     PCL: x, y, z (m), TP, iterations      plan2pcd: x, y, z (m), TP, iterations")
    for off in ((0, 0, 0), (1e-6, 0, 0), (-1e-6, 0, 0), (0, 1e-6, 0), (0, 0, 1e-6)):
        init = matrix_from_xyzrpy(*off, 0, 0, 0)
        ref = run_ref(exe, target, source, init, cfg)
        res = matcher.align(scan, init)
        t = res.T_map_sensor[:3, 3]
        print(f"  {off!s:26s} {ref['x']:.4f} {ref['y']:.4f} {ref['z']:.4f} {ref['transformation_probability']:.4f} "
              f"{ref['iterations']:3d}      {t[0]:.4f} {t[1]:.4f} {t[2]:.4f} {res.transformation_probability:.4f} "
              f"{res.iterations:3d}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=11)
    args = ap.parse_args()
    omp, pcl = omp_binary(), pcl_binary()
    print("ndt_omp reference:", omp or "not available (NDT_OMP_SRC=... tools/ndt_omp_ref/build.sh)")
    print("PCL reference:", pcl or "not available (INSTALL_DEPS=1 ../shared/tools/pcl_ndt_ref/build.sh)")
    print(f"machine: {os.cpu_count()} cores; medians of {args.repeats} alignments")
    aw = NdtConfig.create(judge="autoware", threads=1)
    pc = NdtConfig.create(judge="pcl", trans_epsilon=1e-6, max_iterations=100, threads=1)
    cases: list[tuple[str, Path, Path, np.ndarray, float, float]] = []
    pair = DATA / "lidar_scan_pair"
    if pair.is_dir():
        cases.append(("real scan pair, init identity", pair / "251370668.pcd", pair / "251371071.pcd", np.eye(4),
                      1.0, 0.5))  # fmt: skip
    room = DATA / "pcl_room_scans"
    if room.is_dir():
        cases.append(("PCL tutorial room scans, the tutorial's guess", room / "room_scan1.pcd",
                      room / "room_scan2.pcd", matrix_from_xyzrpy(1.79387, 0.720047, 0.0, 0.0, 0.0, 0.6931), 0.2,
                      0.2))  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        truth = sample_truth()
        boxes = wall_boxes([w["rect_m"] for w in truth["walls"]], 3.0, tuple(truth["building_m"]))
        rng = np.random.default_rng(0)
        T = matrix_from_xyzrpy(16.0, 13.0, 1.0, 0.0, 0.0, math.radians(20))
        write_pcd(tmp / "scan.pcd", vlp16_scan(boxes, T, rng), force=True)
        init = T @ matrix_from_xyzrpy(0.3, -0.2, 0.0, 0.0, 0.0, math.radians(2))
        for walls in ("fill", "outline"):
            build_map(sample_path("factory_recipe.yaml").parent / "factory.png", tmp / f"sample_{walls}.pcd",
                      walls=walls, gap_m=0.2, min_thickness_px=4, min_area_px=200,
                      ignore=[tuple(truth["title_block_px"])], metres_per_pixel=truth["metres_per_pixel"],
                      origin_px=tuple(truth["origin_px"]), floor=True)  # fmt: skip
            cases.append((f"simulated VLP-16 scan, sample factory --walls {walls} --floor", tmp / f"sample_{walls}.pcd",
                          tmp / "scan.pcd", init, 1.0, 1.0))  # fmt: skip
        for name, target, source, guess, aw_leaf, pcl_leaf in cases:
            compare(name, omp, target, source, guess, aw.model_copy(update={"leaf_m": aw_leaf}), args.repeats)
            compare(name, pcl, target, source, guess, pc.model_copy(update={"leaf_m": pcl_leaf}), 1)
        sensitivity(pcl)


if __name__ == "__main__":
    sys.exit(main())
