"""Benchmark: peak memory of ``simulate`` against the length of the drive.

Simulates the bundled factory's drive (the README's: test points C,F,B,E,A,D, 10 s at each, 0.5 m/s) and a
drive about ten times as long (on from D back to C and out again, ``--back-and-forth`` times: D to C straight
would cross a wall), each in a fresh process, writing a ROS 2 bag and the LiDAR map, and prints each
process's peak resident memory beside the other's (the target: the long drive within 1.2 times the short one's
peak), with the scans, the seconds and the bag's size.

Run: ``.venv/bin/python benchmarks/bench_sim_memory.py [--back-and-forth 5] [--keep]``. The long drive's bag takes about
13 GB on disk while it runs; it is deleted at the end unless ``--keep``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = """
import json, resource, sys, time
from plan2pcd.sample import sample_path
from plan2pcd.simulation.run import simulate
from plan2pcd.simulation.trajectory import TestPointsTrajectory, Trajectory
repeat, out = int(sys.argv[1]), sys.argv[2]
order = list("CFBEAD") + list("AEBFCFBEAD") * repeat
traj = Trajectory(test_points=TestPointsTrajectory(order=order, dwell_s=10.0, speed_m_s=0.5))
t = time.perf_counter()
rep = simulate(sample_path("factory_scene.yaml"), out, trajectory=traj, fmt="bag")
seconds = time.perf_counter() - t
print(json.dumps({"scans": rep.scans, "seconds": seconds,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def run(repeat: int, out: Path) -> dict[str, float]:
    done = subprocess.run([sys.executable, "-c", CHILD, str(repeat), str(out)], capture_output=True, text=True)
    if done.returncode:
        sys.exit(f"the simulation of {repeat} returns failed:\n{done.stderr}")
    figures: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    figures["bag_gb"] = sum(f.stat().st_size for f in (out / "bag").rglob("*") if f.is_file()) / 1e9
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--back-and-forth", type=int, default=5, help="returns to C and back in the long run")
    parser.add_argument("--keep", action="store_true", help="keep the runs' folders")
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="bench_sim_memory_"))
    try:
        short = run(0, root / "x1")
        if not args.keep:
            shutil.rmtree(root / "x1")
        long = run(args.back_and_forth, root / f"x{args.back_and_forth}")
    finally:
        if not args.keep:
            shutil.rmtree(root, ignore_errors=True)
    for name, f in (("sample drive", short), (f"with {args.back_and_forth} returns", long)):
        print(f"{name}: {f['scans']:,.0f} scans in {f['seconds']:.0f} s ({f['scans'] / f['seconds']:.0f} scans/s), "
              f"bag {f['bag_gb']:.2f} GB, peak memory {f['peak_mb']:,.0f} MB")  # fmt: skip
    print(f"peak memory, the long drive / the sample drive: {long['peak_mb'] / short['peak_mb']:.2f} "
          f"(target <= 1.2) for {long['scans'] / short['scans']:.1f} times the scans")  # fmt: skip
    if args.keep:
        print(f"runs kept in {root}")


if __name__ == "__main__":
    main()
