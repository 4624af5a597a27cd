"""Benchmark: plan2pcd's NDT against PCL's, on the same maps, scans and parameters, in the same run.

For every case it prints our figures beside PCL 1.13's (``../shared/tools/pcl_ndt_ref``): the final pose, the
difference between the two, the transformation probability (TP) and NVTL, iterations, and the times of
building the map's voxel Gaussians (PCL: ``setInputTarget``) and of the alignment (PCL: ``align``). Then the
real-time case: VLP-16 scans (2.0 m leaf) against a 100 x 60 m factory map built at 0.2 m gap.

Cases: the real scan pair (``../shared/data/lidar_scan_pair``), PCL's own tutorial room scans
(``../shared/data/pcl_room_scans``), and simulated VLP-16 scans against maps made by ``plan2pcd build``.
Both sides run at a tight epsilon (1e-6) so that both iterate to convergence (PCL 1.13 stops on the squared
translation of a step, plan2pcd on the parameter step). plan2pcd's runs and PCL's alternate, so that a slow spell
of the machine falls on both.

Last, the load case: the real scan pair at a 1.0 m leaf, first on the idle machine, then beside a busy process
that the script starts (a Python loop keeping one core busy) and stops (also on an error or Ctrl-C; it ends by
itself if the script is killed). It prints the alignment with the automatic thread count, one thread and all
cores (the count before ``NdtConfig.threads`` existed) beside the idle 1-thread time and PCL's ``align`` in the
same spell.

Run: ``.venv/bin/python benchmarks/bench_ndt.py [--repeats 5] [--load-only]``. PCL: ``INSTALL_DEPS=1
../shared/tools/pcl_ndt_ref/build.sh`` once (binary in /tmp/pcl_ndt_ref_build, or set PCL_NDT_REF).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np

from plan2pcd import build_map
from plan2pcd.geometry.transforms import matrix_from_xyzrpy, pose_error, xyzrpy_from_matrix
from plan2pcd.io.pcd import read_pcd, write_pcd
from plan2pcd.localization.config import NdtConfig
from plan2pcd.localization.matcher import NdtMatcher
from plan2pcd.localization.ndt import available_cores
from plan2pcd.sample import sample_path, sample_truth

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
TOOL = ROOT.parent / "shared" / "tools" / "pcl_ndt_ref"
EPS = 1e-6


def pcl_binary() -> Path | None:
    path = Path(os.environ.get("PCL_NDT_REF", "/tmp/pcl_ndt_ref_build/pcl_ndt_ref"))
    if path.is_file():
        return path
    if (TOOL / "build.sh").is_file():
        res = subprocess.run(["bash", str(TOOL / "build.sh"), str(path.parent)], capture_output=True, text=True)
        if res.returncode == 0 and path.is_file():
            return path
    return None


def run_pcl(exe: Path, target: Path, source: Path, init: np.ndarray, cfg: NdtConfig) -> dict:
    x, y, z, roll, pitch, yaw = xyzrpy_from_matrix(init)
    cmd = [str(exe), "--target", str(target), "--source", str(source),
           "--init", *map(repr, (x, y, z, roll, pitch, yaw)), "--resolution", str(cfg.resolution_m),
           "--step-size", str(cfg.step_size), "--epsilon", str(EPS), "--max-iter", str(cfg.max_iterations),
           "--leaf", str(cfg.leaf_m), "--outlier-ratio", str(cfg.outlier_ratio)]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def vlp16_scan(boxes: list[tuple[float, float, float, float, float, float]], T_map_sensor: np.ndarray,
               rng: np.random.Generator) -> np.ndarray:  # fmt: skip
    """A VLP-16 scan (16 rings, -15..15 deg, 0.2 deg azimuth, 100 m, 3 cm noise) of axis-aligned boxes
    (x0, y0, z0, x1, y1, z1), by Open3D's ray casting; points in the sensor frame."""
    import open3d as o3d

    mesh = o3d.geometry.TriangleMesh()
    for x0, y0, z0, x1, y1, z1 in boxes:
        b = o3d.geometry.TriangleMesh.create_box(x1 - x0, y1 - y0, z1 - z0)
        b.translate((x0, y0, z0))
        mesh += b
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    el = np.radians(np.linspace(-15, 15, 16))
    az = np.radians(np.arange(0, 360, 0.2))
    e, a = np.meshgrid(el, az, indexing="ij")
    d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1).reshape(-1, 3)
    origin = T_map_sensor[:3, 3]
    dirs = d @ T_map_sensor[:3, :3].T
    rays = np.hstack([np.broadcast_to(origin, dirs.shape), dirs]).astype(np.float32)
    t = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
    ok = np.isfinite(t) & (t < 100.0)
    r = t[ok] + rng.normal(0, 0.03, ok.sum())
    return d[ok] * r[:, None]


def wall_boxes(rects: list[list[float]], height: float, extent: tuple[float, float]) -> list[tuple]:
    boxes = [(x0, y0, 0.0, x1, y1, height) for x0, y0, x1, y1 in rects]
    boxes.append((-5.0, -5.0, -0.1, extent[0] + 5, extent[1] + 5, 0.0))  # the floor
    return boxes


def factory_rects(w: float = 100.0, h: float = 60.0) -> list[list[float]]:
    """A 100 x 60 m factory: 0.3 m outer walls, halls 20 m wide with 3 m doors, 0.5 m pillars every 10 m."""
    t, i = 0.3, 0.2
    rects = [[0, 0, w, t], [0, h - t, w, h], [0, t, t, h - t], [w - t, t, w, h - t]]
    for x in range(20, int(w), 20):
        rects += [[x, t, x + i, 25], [x, 28, x + i, h - t]]
    rects += [[t, 40, 45, 40 + i], [48, 40, w - t, 40 + i]]
    for x in range(10, int(w), 20):
        for y in (10, 20, 50):
            rects.append([x - 0.25, y - 0.25, x + 0.25, y + 0.25])
    return rects


def draw(rects: list[list[float]], size_m: tuple[float, float], path: Path, mpp: float = 0.02) -> None:
    w, h = round(size_m[0] / mpp), round(size_m[1] / mpp)
    img = np.full((h, w), 255, np.uint8)
    for x0, y0, x1, y1 in rects:
        img[h - round(y1 / mpp) : h - round(y0 / mpp), round(x0 / mpp) : round(x1 / mpp)] = 0
    cv2.imwrite(str(path), img)


def med(xs: list[float]) -> float:
    return float(statistics.median(xs))


def compare(name: str, exe: Path | None, target: Path, source: Path, init: np.ndarray, cfg: NdtConfig,
            repeats: int, truth: np.ndarray | None = None) -> None:  # fmt: skip
    map_pts, scan = read_pcd(target).points, read_pcd(source).points
    builds, aligns, d7_aligns, runs = [], [], [], []
    NdtMatcher(map_pts, cfg)  # warm-up: caches and allocator, not timed
    d7 = NdtMatcher(map_pts, cfg.model_copy(update={"trans_epsilon": EPS, "search": "direct7"}))
    # plan2pcd's runs and PCL's alternate, so that both meet the same spells of a noisy machine; each reads
    # the map before building on it, as the PCL program does.
    for _ in range(repeats):
        map_pts = read_pcd(target).points
        m = NdtMatcher(map_pts, cfg.model_copy(update={"trans_epsilon": EPS}))
        builds.append(m.build_ms)
        res = m.align(scan, init)
        aligns.append(res.elapsed_ms)
        d7_res = d7.align(scan, init)
        d7_aligns.append(d7_res.elapsed_ms)
        if exe is not None:
            runs.append(run_pcl(exe, target, source, init, cfg))
    x, y, z, _, _, yaw = xyzrpy_from_matrix(res.T_map_sensor)
    print(f"\n## {name}  ({res.scan_points_used:,} scan points after the {cfg.leaf_m:g} m leaf, "
          f"{len(m.voxels):,} voxels at {cfg.resolution_m:g} m)")  # fmt: skip
    d7_off = pose_error(d7_res.T_map_sensor, res.T_map_sensor)[0] * 100
    print(f"  plan2pcd: x {x:.4f} y {y:.4f} z {z:.4f} yaw {math.degrees(yaw):.4f} deg, "
          f"TP {res.transformation_probability:.4f}, NVTL {res.nvtl:.4f}, {res.iterations} iterations "
          f"(direct7: {d7_res.iterations} iterations, {d7_off:.2f} cm from kdtree)")  # fmt: skip
    if truth is not None:
        dt, dr = pose_error(res.T_map_sensor, truth)
        print(f"  plan2pcd vs ground truth: {dt * 100:.2f} cm, {dr:.3f} deg")
    if exe is None:
        print(f"  times: build {med(builds):.1f} ms, align {med(aligns):.1f} ms (kdtree), {med(d7_aligns):.1f} ms "
              "(direct7); PCL reference not available")  # fmt: skip
        return
    p = runs[0]
    t_pcl = np.array(p["transform"], dtype=float).reshape(4, 4)
    dt, dr = pose_error(res.T_map_sensor, t_pcl)
    print(f"  PCL 1.13: x {p['x']:.4f} y {p['y']:.4f} z {p['z']:.4f} yaw {math.degrees(p['yaw']):.4f} deg, "
          f"TP {p['transformation_probability']:.4f}, NVTL {p['nvtl']:.4f}, {p['iterations']} iterations")  # fmt: skip
    if truth is not None:
        pdt, pdr = pose_error(t_pcl, truth)
        print(f"  PCL vs ground truth: {pdt * 100:.2f} cm, {pdr:.3f} deg")
    tp_rel = abs(res.transformation_probability / p["transformation_probability"] - 1)
    print(f"  plan2pcd vs PCL: pose {dt * 100:.3f} cm, {dr:.4f} deg (targets 1 cm, 0.05 deg); "
          f"TP {tp_rel * 100:.2f}% apart (target 1%)")  # fmt: skip
    b_pcl, a_pcl = med([r["set_input_target_ms"] for r in runs]), med([r["align_ms"] for r in runs])
    print(f"  voxel Gaussians: plan2pcd {med(builds):.1f} ms, PCL setInputTarget {b_pcl:.1f} ms, ratio "
          f"{med(builds) / b_pcl:.2f} (target <= 1.0)")  # fmt: skip
    per_it = (med(d7_aligns) / d7_res.iterations) / (a_pcl / p["iterations"])
    print(f"  align: plan2pcd kdtree {med(aligns):.1f} ms, direct7 {med(d7_aligns):.1f} ms; PCL {a_pcl:.1f} ms; "
          f"ratios {med(aligns) / a_pcl:.2f} (target <= 1.0) and {med(d7_aligns) / a_pcl:.2f} (target <= 0.5; "
          f"per iteration {per_it:.2f})")  # fmt: skip


# A busy process: a Python loop on one core, which ends by itself once its parent is gone.
BUSY_LOOP = (
    "import os\nparent = os.getppid()\nwhile os.getppid() == parent:\n    for _ in range(1_000_000):\n        pass\n"
)


def cpu_seconds(pid: int) -> float | None:
    """User and system CPU time of a process so far (Linux), or None."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            stat = f.read()
    except OSError:
        return None
    fields = stat[stat.rindex(b")") + 2 :].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@contextmanager
def busy_process() -> Iterator[subprocess.Popen]:
    """A busy process for the duration of the block; stopped on the way out, whatever ends the block."""
    proc = subprocess.Popen([sys.executable, "-c", BUSY_LOOP])
    try:
        time.sleep(0.5)  # started and spinning
        yield proc
    finally:
        proc.kill()
        proc.wait()


def load_case(exe: Path | None, repeats: int, per_repeat: int = 3) -> None:
    """The real scan pair (leaf 1.0) on the idle machine and beside a busy process: the automatic thread count,
    one thread and all cores (the count before NdtConfig.threads, numba's default), and PCL in the same spell."""
    pair = DATA / "lidar_scan_pair"
    if not pair.is_dir():
        print("\n## under load: skipped (no ../shared/data/lidar_scan_pair)")
        return
    target, source = pair / "251370668.pcd", pair / "251371071.pcd"
    map_pts, scan = read_pcd(target).points, read_pcd(source).points
    cfg = NdtConfig(leaf_m=1.0, trans_epsilon=EPS, max_iterations=100)
    cores = available_cores()
    matchers = {"auto": NdtMatcher(map_pts, cfg), "one": NdtMatcher(map_pts, cfg.model_copy(update={"threads": 1})),
                "all": NdtMatcher(map_pts, cfg.model_copy(update={"threads": cores}))}  # fmt: skip
    for m in matchers.values():  # warm-up, not timed
        m.align(scan, np.eye(4))

    def phase() -> tuple[dict[str, list[float]], dict[str, list[int]], list[float]]:
        times: dict[str, list[float]] = {k: [] for k in matchers}
        threads: dict[str, list[int]] = {k: [] for k in matchers}
        pcl: list[float] = []
        for _ in range(repeats):  # the variants alternate, so that a slow spell falls on all of them
            for key, m in matchers.items():
                for _ in range(per_repeat):
                    r = m.align(scan, np.eye(4))
                    times[key].append(r.elapsed_ms)
                    threads[key].append(r.threads)
            if exe is not None:
                pcl.append(run_pcl(exe, target, source, np.eye(4), cfg)["align_ms"])
        return times, threads, pcl

    idle, idle_threads, idle_pcl = phase()
    with busy_process() as proc:
        cpu0, t0 = cpu_seconds(proc.pid), time.perf_counter()
        loaded, loaded_threads, loaded_pcl = phase()
        cpu1, t1 = cpu_seconds(proc.pid), time.perf_counter()
        if proc.poll() is not None:
            raise RuntimeError("the busy process ended early")
    points = len(matchers["one"].prepare_scan(scan))

    def used(ts: list[int]) -> str:
        counts = {k: ts.count(k) for k in sorted(set(ts))}
        return ", ".join(f"{k} thread{'s' if k > 1 else ''} in {n} of {len(ts)}" for k, n in counts.items())

    ref = med(idle["one"])
    n = repeats * per_repeat
    print(f"\n## under load: real scan pair, leaf 1.0 ({points:,} scan points), init identity, epsilon 1e-6; "
          f"{cores} cores; medians of {n} alignments (PCL: of {repeats})")  # fmt: skip
    line = (f"  idle:   1 thread {ref:.1f} ms (the reference); automatic {med(idle['auto']):.1f} ms "
            f"({used(idle_threads['auto'])}), ratio {med(idle['auto']) / ref:.2f}; all {cores} cores "
            f"{med(idle['all']):.1f} ms, ratio {med(idle['all']) / ref:.2f}")  # fmt: skip
    if idle_pcl:
        line += f"; PCL align {med(idle_pcl):.1f} ms"
    print(line)
    if cpu0 is not None and cpu1 is not None:
        print(f"  loaded: a busy process beside it, which ran {(cpu1 - cpu0) / (t1 - t0) * 100:.0f}% of a core")
    auto = med(loaded["auto"])
    line = (f"  loaded: automatic {auto:.1f} ms ({used(loaded_threads['auto'])}), ratio to idle 1 thread "
            f"{auto / ref:.2f} (target <= 1.2)")  # fmt: skip
    if loaded_pcl:
        line += f"; PCL align {med(loaded_pcl):.1f} ms, ratio {auto / med(loaded_pcl):.2f} (target <= 1.0)"
    print(line)
    print(f"  loaded: 1 thread {med(loaded['one']):.1f} ms, ratio to idle 1 thread {med(loaded['one']) / ref:.2f}; "
          f"all {cores} cores (numba's default, as before NdtConfig.threads) {med(loaded['all']):.1f} ms, ratio "
          f"{med(loaded['all']) / ref:.2f}, slowest {max(loaded['all']):.1f} ms (automatic: slowest "
          f"{max(loaded['auto']):.1f} ms)")  # fmt: skip


def _stop(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)  # unwinds, so that the busy process is stopped


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scans", type=int, default=20, help="scans in the real-time case")
    ap.add_argument("--load-only", action="store_true", help="only the load case")
    args = ap.parse_args()
    signal.signal(signal.SIGTERM, _stop)
    exe = pcl_binary()
    print("PCL reference:", exe or "not available (INSTALL_DEPS=1 ../shared/tools/pcl_ndt_ref/build.sh)")
    print(f"machine: {os.cpu_count()} cores; median of {args.repeats} runs each")
    if args.load_only:
        load_case(exe, args.repeats)
        return
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        pair = DATA / "lidar_scan_pair"
        if pair.is_dir():
            compare("real scan pair (lidar_scan_pair), init identity", exe, pair / "251370668.pcd",
                    pair / "251371071.pcd", np.eye(4), NdtConfig(leaf_m=0.5, max_iterations=100), args.repeats,
                    np.loadtxt(pair / "T_target_source.txt"))  # fmt: skip
        room = DATA / "pcl_room_scans"
        if room.is_dir():  # PCL's NDT tutorial: its initial guess, its ApproximateVoxelGrid leaf of 0.2 m
            init = matrix_from_xyzrpy(1.79387, 0.720047, 0.0, 0.0, 0.0, 0.6931)
            compare("PCL tutorial room scans, the tutorial's initial guess", exe, room / "room_scan1.pcd",
                    room / "room_scan2.pcd", init, NdtConfig(leaf_m=0.2, max_iterations=35), args.repeats)  # fmt: skip
        # Simulated VLP-16 scans against maps built from the sample drawing.
        truth = sample_truth()
        boxes = wall_boxes([w["rect_m"] for w in truth["walls"]], 3.0, tuple(truth["building_m"]))
        for walls in ("fill", "outline"):
            res = build_map(sample_path("factory_recipe.yaml").parent / "factory.png", tmp / f"sample_{walls}.pcd",
                            walls=walls, ink="all", gap_m=0.2, min_thickness_px=4, min_area_px=200,
                            ignore=[tuple(truth["title_block_px"])], metres_per_pixel=truth["metres_per_pixel"],
                            origin_px=tuple(truth["origin_px"]), floor=True)  # fmt: skip
            del res
            T = matrix_from_xyzrpy(16.0, 13.0, 1.0, 0.0, 0.0, math.radians(20))
            write_pcd(tmp / "scan.pcd", vlp16_scan(boxes, T, rng), force=True)
            init = T @ matrix_from_xyzrpy(0.3, -0.2, 0.0, 0.0, 0.0, math.radians(2))
            compare(f"simulated VLP-16 scan on the sample factory, map built with --walls {walls} --floor", exe,
                    tmp / f"sample_{walls}.pcd", tmp / "scan.pcd", init, NdtConfig(leaf_m=1.0), args.repeats,
                    T)  # fmt: skip

        # Real time: a 100 x 60 m factory built at 0.2 m gap, VLP-16 scans with Autoware's 2.0 m leaf.
        rects = factory_rects()
        draw(rects, (100.0, 60.0), tmp / "factory100.png")
        build_map(tmp / "factory100.png", tmp / "factory100.pcd", metres_per_pixel=0.02, gap_m=0.2, floor=True,
                  walls="fill", ink="all")
        boxes = wall_boxes(rects, 4.0, (100.0, 60.0))
        map_pts = read_pcd(tmp / "factory100.pcd").points
        matcher = NdtMatcher(map_pts, NdtConfig())
        builds = [NdtMatcher(map_pts, NdtConfig()).build_ms for _ in range(args.repeats)]
        ours, theirs, theirs_build, errs, tps = [], [], [], [], []
        poses = [(10.0 + 20 * (k % 5) + rng.uniform(-3, 3), (15.0 if k < 10 else 33.0) + rng.uniform(-3, 3))
                 for k in range(args.scans)]  # fmt: skip
        for k, (x, y) in enumerate(poses):
            T = matrix_from_xyzrpy(x, y, 1.0, 0.0, 0.0, rng.uniform(-math.pi, math.pi))
            scan = vlp16_scan(boxes, T, rng)
            init = T @ matrix_from_xyzrpy(rng.normal(0, 0.1), rng.normal(0, 0.1), 0, 0, 0, rng.normal(0, 0.01))
            r = matcher.align(scan, init)
            ours.append(r.elapsed_ms)
            errs.append(pose_error(r.T_map_sensor, T)[0])
            tps.append(r.transformation_probability)
            if exe is not None and k < 5:
                write_pcd(tmp / "rt_scan.pcd", scan, force=True)
                pcl = run_pcl(exe, tmp / "factory100.pcd", tmp / "rt_scan.pcd", init,
                              NdtConfig().model_copy(update={"trans_epsilon": 0.01}))  # fmt: skip
                theirs.append(pcl["align_ms"])
                theirs_build.append(pcl["set_input_target_ms"])
        print(f"\n## real time: {args.scans} VLP-16 scans on a 100 x 60 m factory map ({len(map_pts):,} points, "
              f"0.2 m gap, {len(matcher.voxels):,} voxels), Autoware defaults (leaf 2.0 m, epsilon 0.01)")  # fmt: skip
        line = f"  plan2pcd align: median {med(ours):.1f} ms, max {max(ours):.1f} ms (target: median <= 20 ms)"
        if theirs:
            line += f"; PCL align on 5 of them: median {med(theirs):.1f} ms"
        print(line)
        print(f"  pose error: median {med(errs) * 100:.2f} cm, max {max(errs) * 100:.2f} cm; TP median {med(tps):.3f}")
        line = f"  voxel Gaussians of this map: plan2pcd {med(builds):.1f} ms"
        if theirs_build:
            line += (f", PCL setInputTarget {med(theirs_build):.1f} ms, ratio {med(builds) / med(theirs_build):.2f} "
                     "(target <= 1.0)")  # fmt: skip
        print(line)
    load_case(exe, args.repeats)


if __name__ == "__main__":
    sys.exit(main())
