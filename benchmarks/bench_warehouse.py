"""Benchmark: maps built from a site's 2D occupancy map, localized on by VLP-16 scans simulated in its 3D world.

The data is the AWS RoboMaker small warehouse (``../shared/data/warehouse_aws``: a Gazebo world with Collada
meshes in centimetres, and a Nav2 map, ``maps/005/map.yaml`` with the image it names). The steps:

1. The world (``worlds/no_roof_small_warehouse.world``, visual meshes, every model) becomes a scene.
2. The 2D map is checked against the world: the occupied cells (grey darker than the yaml's
   ``occupied_thresh``) placed by the yaml's resolution and origin, against a horizontal slice of the world's
   meshes at 0.3 to 1.5 m; the offset (and rotation) that best fits them is measured and printed.
3. Maps are built from the 2D map with ``plan2pcd.build_map`` (``metres_per_pixel`` the yaml's resolution, the
   origin pixel placed so that the map frame is the world frame, the yaml's threshold, ``--ink all``: every
   occupied cell is an obstacle), for ``--walls fill`` (with and without ``--floor``), ``outline --floor``,
   ``faces``, ``survey`` and ``auto``, every other option at its default.
   The same maps are built from ``map.yaml`` itself, as ``plan2pcd build map.yaml`` does (an occupancy input:
   its occupied cells are the walls, its known free cells the floor and the inside).
   With ``--aligned`` the same maps are built again with the measured offset taken out of the origin (and the
   rotation into ``rotate_deg``; a yaml's origin has no rotation here, so the yaml's maps are moved only) and
   their floor at the world's floor (``z_min``: the area-weighted median height of the world's upward faces below
   0.5 m), to tell the map's placement from the map's content. ``--height`` gives the walls' height above the
   floor (a site knows its own; the warehouse's walls are 9 m).
4. VLP-16 scans are simulated along a drive through the aisles (two loops, 0.6 m/s, rounded corners),
   and every scan is localized on each map with plan2pcd's NDT (Autoware's defaults), the first guess the first
   true pose, then constant velocity. Printed per map: the pose error (3D and horizontal) median and 95th
   percentile against the true poses, the heading error, the failures, beside the LiDAR map's (the scans at
   their true poses, voxel filtered at 0.2 m: the reference measured in the same run).

``--occupied-inside machines`` builds the maps from ``map.yaml`` with the occupied cells inside the building (away
from its outer walls) as machines, up to the machine height.

Run: ``.venv/bin/python benchmarks/bench_warehouse.py [--data DIR] [--aligned] [--height M] [--floor-z Z]
[--occupied-inside CLASS [--envelope-depth M]]`` (needs ``plan2pcd[gazebo]``).
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from PIL import Image
from scipy import ndimage
from scipy.spatial import cKDTree

from plan2pcd import build_map
from plan2pcd.evaluation.sequence import localize_sequence, summarize
from plan2pcd.localization.config import NdtConfig
from plan2pcd.localization.matcher import NdtMatcher, prepare_scan
from plan2pcd.modes import InsideClass, WallMode
from plan2pcd.recipe.model import Extrusion
from plan2pcd.simulation.gazebo import gazebo_scene
from plan2pcd.simulation.lidar import VLP16
from plan2pcd.simulation.run import lidar_map, simulate_scans
from plan2pcd.simulation.scene import Scene, scene_triangles
from plan2pcd.simulation.trajectory import PathTrajectory, Trajectory, ViaPoint, sample_trajectory

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "warehouse_aws"
SPEED_M_S = 0.6
CORNER_RADIUS_M = 0.8
# The drive, picked from the map's free space (world frame, metres): up the west corridor, across the north
# passage, down the shelf fronts (past the aisle mouths), back along the south; then across the middle and the
# same loop the other way round.
CORNERS = [(-3.5, -8.9), (-3.5, 6.8), (1.7, 6.8), (1.7, -8.9), (-3.5, -8.9), (-3.5, -2.2), (1.7, -2.2),
           (1.7, 6.8), (-3.5, 6.8), (-3.5, -8.9), (1.7, -8.9)]  # fmt: skip
SLICE_Z_M = np.arange(0.3, 1.51, 0.1)


def nav2_map(yaml_path: Path) -> tuple[Path, float, tuple[float, float, float], int, np.ndarray]:
    """The image a Nav2 map yaml names, its resolution, origin, the grey below which a cell is occupied,
    and the image as grey levels."""
    doc = yaml.safe_load(yaml_path.read_text())
    image = yaml_path.parent / doc["image"]
    res = float(doc["resolution"])
    ox, oy, oyaw = (float(v) for v in doc["origin"])
    if doc.get("negate", 0):
        raise SystemExit(f"{yaml_path}: negate: 1 maps are not handled here")
    # Nav2: occupied when (255 - grey) / 255 > occupied_thresh, i.e. grey < 255 * (1 - occupied_thresh).
    below = 255.0 * (1.0 - float(doc["occupied_thresh"]))
    threshold = math.floor(below) + 1 if below != math.floor(below) else int(below)  # "darker than threshold"
    grey = np.asarray(Image.open(image).convert("L"))
    return image, res, (ox, oy, oyaw), threshold, grey


def occupied_xy(grey: np.ndarray, threshold: int, res: float, origin: tuple[float, float, float]) -> np.ndarray:
    """The centres of the occupied cells in the world frame, as the yaml places them (Nav2: the origin is the
    bottom-left corner of the bottom-left cell)."""
    h = grey.shape[0]
    r, c = np.nonzero(grey < threshold)
    xy = np.stack([(c + 0.5) * res, (h - r - 0.5) * res], axis=1)
    ca, sa = math.cos(origin[2]), math.sin(origin[2])
    return xy @ np.array([[ca, -sa], [sa, ca]]).T + np.array(origin[:2])


def world_slice(scene: Scene, heights: np.ndarray, step_m: float = 0.01) -> np.ndarray:
    """Points every ``step_m`` along the outlines where horizontal planes at ``heights`` cut the scene."""
    v, f = scene_triangles(scene)
    tri = v[f]  # (M, 3 corners, xyz)
    pts = []
    for h in heights:
        side = tri[:, :, 2] - h
        cut = (side.min(axis=1) < 0) & (side.max(axis=1) > 0)
        t, s = tri[cut], side[cut]
        ends, crosses = [], []  # each cut triangle has two edges that cross the plane
        for i, j in ((0, 1), (1, 2), (2, 0)):
            a, b, sa, sb = t[:, i], t[:, j], s[:, i], s[:, j]
            with np.errstate(divide="ignore", invalid="ignore"):
                ends.append(a + (b - a) * (sa / (sa - sb))[:, None])
            crosses.append((sa < 0) != (sb < 0))
        pick = np.argsort(~np.stack(crosses, axis=1), axis=1, kind="stable")[:, :2]
        e = np.stack(ends, axis=1)[np.arange(len(t))[:, None], pick]  # (K, 2 ends, xyz)
        for a, b in e[:, :, :2]:
            n = max(2, int(np.linalg.norm(b - a) / step_m) + 1)
            pts.append(a[None] + (b - a)[None] * np.linspace(0, 1, n)[:, None])
    return np.concatenate(pts)


def floor_height(scene: Scene, below_m: float = 0.5) -> float:
    """The height of the world's floor: the area-weighted median z of the upward faces lower than ``below_m``."""
    v, f = scene_triangles(scene)
    tri = v[f]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(normal, axis=1)
    z = tri[:, :, 2].mean(axis=1)
    up = (normal[:, 2] > 0.99 * 2 * area) & (z < below_m) & (area > 0)
    order = np.argsort(z[up])
    cum = np.cumsum(area[up][order])
    return float(z[up][order][np.searchsorted(cum, cum[-1] / 2)])


def fit_offset(cells: np.ndarray, slice_xy: np.ndarray, cell_m: float = 0.01) -> dict[str, float]:
    """The rigid 2D motion (dx, dy, rotation about the world origin) that brings the occupied cells onto the
    slice: the mean distance from a cell to the slice (capped at 0.3 m, read off a distance transform at
    ``cell_m``), searched over +-0.5 m and +-1 degree, then refined."""
    lo = slice_xy.min(axis=0) - 1.0
    ij = np.floor((slice_xy - lo) / cell_m).astype(np.int64)
    shape = tuple(ij.max(axis=0) + int(2.0 / cell_m))
    free = np.ones(shape, dtype=bool)
    free[ij[:, 0], ij[:, 1]] = False
    dist = ndimage.distance_transform_edt(free) * cell_m

    def distances(dx: float, dy: float, deg: float) -> np.ndarray:
        a = math.radians(deg)
        moved = cells @ np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]).T + (dx, dy)
        k = np.clip(np.floor((moved - lo) / cell_m).astype(np.int64), 0, np.array(shape) - 1)
        return np.asarray(dist[k[:, 0], k[:, 1]])

    def cost(dx: float, dy: float, deg: float) -> float:
        return float(np.minimum(distances(dx, dy, deg), 0.3).mean())

    best = min((cost(dx, dy, deg), dx, dy, deg) for deg in np.arange(-1.0, 1.01, 0.25)
               for dx in np.arange(-0.5, 0.51, 0.02) for dy in np.arange(-0.5, 0.51, 0.02))  # fmt: skip
    for step, deg_step in ((0.005, 0.1), (0.001, 0.025)):
        _, x0, y0, d0 = best
        best = min((cost(dx, dy, deg), dx, dy, deg) for deg in d0 + deg_step * np.arange(-3, 4)
                   for dx in x0 + step * np.arange(-5, 6) for dy in y0 + step * np.arange(-5, 6))  # fmt: skip
    c, dx, dy, deg = best
    before, after = distances(0.0, 0.0, 0.0), distances(dx, dy, deg)
    return {"dx_m": float(dx), "dy_m": float(dy), "rotation_deg": float(deg),
            "median_before_m": float(np.median(before)), "median_after_m": float(np.median(after)),
            "mean_capped_before_m": float(np.minimum(before, 0.3).mean()), "mean_capped_after_m": c}  # fmt: skip


def rounded(corners: list[tuple[float, float]], radius_m: float, step_deg: float = 2.0) -> list[tuple[float, float]]:
    """The corners' polyline with each inner corner replaced by an arc of ``radius_m`` through via points
    ``step_deg`` apart (a robot turns as it drives; the path trajectory turns on the spot at each via point,
    and takes at least one scan per via point, so the robot slows to about 0.3 m/s and 20 deg/s in a turn)."""
    out = [corners[0]]
    for prev, cur, nxt in zip(corners, corners[1:], corners[2:], strict=False):
        p, c, n = np.array(prev), np.array(cur), np.array(nxt)
        u, w = (c - p) / np.linalg.norm(c - p), (n - c) / np.linalg.norm(n - c)
        turn = math.atan2(u[0] * w[1] - u[1] * w[0], float(u @ w))
        if abs(turn) < 1e-6:
            out.append(cur)
            continue
        back = radius_m * math.tan(abs(turn) / 2)
        start = c - u * back
        left = np.array([-u[1], u[0]]) * math.copysign(1.0, turn)
        centre = start + left * radius_m
        a0 = math.atan2(*(start - centre)[::-1])
        k = max(2, math.ceil(abs(math.degrees(turn)) / step_deg))
        for i in range(k + 1):
            a = a0 + turn * i / k
            out.append((float(centre[0] + radius_m * math.cos(a)), float(centre[1] + radius_m * math.sin(a))))
    out.append(corners[-1])
    return out


def evaluate(name: str, points: np.ndarray, prepared: list[np.ndarray], sim: Any, cfg: NdtConfig) -> dict[str, Any]:
    t0 = time.perf_counter()
    fr = localize_sequence(NdtMatcher(points, cfg), prepared, sim.stamps, sim.poses[0], sim.poses, name=name)
    out = summarize(fr, time.perf_counter() - t0)
    out["points"] = len(points)
    lost = [f.stamp - fr[0].stamp for f in fr if f.error_m > 0.5]
    out["lost_s"] = lost[0] if lost else None  # the first frame more than 0.5 m from the true pose
    out["far"] = len(lost)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA, help="the warehouse_aws folder")
    ap.add_argument("--aligned", action="store_true",
                    help="also build the maps with the measured offset removed and their floor at the world's")
    ap.add_argument("--floor-z", type=float, default=None,
                    help="with --aligned: the maps' floor at this height instead of the measured one (metres)")
    ap.add_argument("--height", type=float, default=None,
                    help="the walls' height above the floor (default: build_map's, 3 m; the warehouse's are 9 m)")
    ap.add_argument("--occupied-inside", choices=[c.value for c in InsideClass], default=None,
                    help="the maps built from map.yaml: the class of the occupied cells inside the building "
                         "(default: build_map's, walls; machines stand to --machine-height, 2 m)")
    ap.add_argument("--envelope-depth", type=float, default=None,
                    help="with --occupied-inside: the outer walls' depth (m; default build_map's, 0.2)")
    args = ap.parse_args()
    data: Path = args.data
    world_path = data / "worlds" / "no_roof_small_warehouse.world"
    t = time.perf_counter()
    scene = gazebo_scene(world_path)
    print(f"world: {world_path.name}, {len(scene.triangles)} models, "
          f"{sum(len(m.faces) for m in scene.triangles):,} triangles (visual meshes), read in "
          f"{time.perf_counter() - t:.1f} s")  # fmt: skip

    image, res, origin, threshold, grey = nav2_map(data / "maps" / "005" / "map.yaml")
    cells = occupied_xy(grey, threshold, res, origin)
    slice_xy = world_slice(scene, SLICE_Z_M)
    fit = fit_offset(cells, slice_xy)
    print(f"2D map: {image.name} ({grey.shape[1]} x {grey.shape[0]} px at {res} m, origin {origin}), "
          f"{len(cells):,} occupied cells (grey < {threshold})")  # fmt: skip
    floor_z = floor_height(scene) if args.floor_z is None else args.floor_z
    print(f"alignment (map cells onto the world slice at {SLICE_Z_M[0]:.1f}..{SLICE_Z_M[-1]:.1f} m): "
          f"dx {fit['dx_m']:+.3f} m, dy {fit['dy_m']:+.3f} m, rotation {fit['rotation_deg']:+.3f} deg; "
          f"median distance {fit['median_before_m']:.3f} m as placed, {fit['median_after_m']:.3f} m moved; "
          f"the maps' floor (aligned) at z = {floor_z:+.4f} m"
          f"{' (given)' if args.floor_z is not None else ', the world floor'}")  # fmt: skip

    via = rounded(CORNERS, CORNER_RADIUS_M)
    traj = Trajectory(path=PathTrajectory(via=[ViaPoint(x=x, y=y, speed_m_s=SPEED_M_S) for x, y in via]))
    _, planar = sample_trajectory(traj, scene, VLP16.rate_hz)
    low = world_slice(scene, np.arange(0.1, 1.51, 0.1))
    clear = cKDTree(low).query(planar[:, :2])[0]
    if clear.min() < 0.25:
        k = int(np.argmin(clear))
        raise SystemExit(f"the drive passes {clear.min():.2f} m from the world's meshes at {planar[k, :2]}")
    t = time.perf_counter()
    sim = simulate_scans(scene, VLP16, traj, seed=0)
    length = float(np.sum(np.hypot(*np.diff(planar[:, :2], axis=0).T)))
    print(f"drive: {length:.0f} m at {SPEED_M_S} m/s, {sim.stamps[-1]:.0f} s, {len(sim.scans):,} VLP-16 scans "
          f"({np.mean([len(s) for s in sim.scans]):,.0f} points each), closest to the meshes "
          f"{clear.min():.2f} m; simulated in {time.perf_counter() - t:.0f} s")  # fmt: skip

    modes = [("fill", {"walls": "fill"}), ("fill --floor", {"walls": "fill", "floor": True}),
             ("outline --floor", {"walls": "outline", "floor": True}),
             ("faces", {"walls": "faces"}), ("survey", {"walls": "survey"})]  # fmt: skip
    if "auto" in {m.value for m in WallMode}:
        modes.append(("auto", {"walls": "auto"}))
    h = grey.shape[0]
    placed = {"yaml origin": (-origin[0] / res, h + origin[1] / res, math.degrees(origin[2]), 0.0)}
    if args.aligned:
        # world = R(rot) @ map_as_placed + (dx, dy); the origin pixel moves by R^T (dx, dy), the rotation adds.
        a = math.radians(fit["rotation_deg"])
        d = np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]]) @ (fit["dx_m"], fit["dy_m"])
        ox, oy, deg, _ = placed["yaml origin"]
        placed["measured alignment"] = (ox - d[0] / res, oy + d[1] / res, deg + fit["rotation_deg"], floor_z)
    cfg = NdtConfig()
    prepared = [prepare_scan(s.astype(np.float64), cfg) for s in sim.scans]
    rows = [("LiDAR map (reference)", "-", "-", evaluate("lidar", lidar_map(sim, 0.2), prepared, sim, cfg))]
    yaml_path = data / "maps" / "005" / "map.yaml"
    with tempfile.TemporaryDirectory() as tmp:
        for where, (ox, oy, deg, z0) in placed.items():
            wall_m = Extrusion.model_fields["height_m"].default if args.height is None else args.height
            heights = {"z_min_m": z0, "height_m": z0 + wall_m}
            # the yaml as placed, or a copy of it whose origin takes the measured offset out (the image named by
            # its absolute path)
            source = yaml_path if where == "yaml origin" else moved_yaml(yaml_path, fit, Path(tmp) / "moved.yaml")
            inputs = [
                # every occupied cell an obstacle (--ink all): a SLAM map's cells are not a drawing's ink
                ("image", image, {"metres_per_pixel": res, "origin_px": (ox, oy), "rotate_deg": deg,
                                  "threshold": threshold, "ink": "all"}),
                ("map.yaml", source, {} if args.occupied_inside is None else
                 {"occupied_inside": args.occupied_inside,
                  **({} if args.envelope_depth is None else {"envelope_m": args.envelope_depth})}),
            ]  # fmt: skip
            for read, drawing, read_opts in inputs:
                if args.occupied_inside is not None and read == "image":
                    continue  # the option is an occupancy map's: the image's maps are those of a run without it
                for label, opts in modes:
                    t = time.perf_counter()
                    try:
                        built = build_map(drawing, Path(tmp) / "map.pcd", force=True, **read_opts, **heights,
                                          **opts)  # fmt: skip
                    except Exception as exc:  # a refused build is a result too
                        print(f"{label} ({read}, {where}): build refused: {exc}")
                        continue
                    build_s = time.perf_counter() - t
                    row = evaluate(label, built.points, prepared, sim, cfg)
                    row["build_s"] = build_s
                    rows.append((label, read, where, row))
    print()
    print("| map | read from | placed by | points | error median / p95 (m) | horizontal median / p95 (m) | heading "
          "median (deg) | TP mean | frames > 0.5 m off (first at) | failures |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for label, read, where, r in rows:
        lost = f"{r['far']} ({r['lost_s']:.0f} s)" if r["lost_s"] is not None else "0"
        print(f"| {label} | {read} | {where} | {r['points']:,} | {r['error_m_median']:.3f} / {r['error_m_p95']:.3f} "
              f"| {r['error_xy_m_median']:.3f} / {r['error_xy_m_p95']:.3f} | {r['error_deg_median']:.2f} "
              f"| {r['tp_mean']:.2f} | {lost} | {r['failures']} / {r['frames']} |")  # fmt: skip


def moved_yaml(path: Path, fit: dict[str, float], out: Path) -> Path:
    """A copy of a map_server yaml whose origin is moved by the measured offset (the rotation left out: the
    origin's yaw is not applied to a map), naming its image by the absolute path."""
    doc = yaml.safe_load(path.read_text())
    ox, oy = float(doc["origin"][0]), float(doc["origin"][1])
    doc["origin"] = [ox + fit["dx_m"], oy + fit["dy_m"], 0.0]
    doc["image"] = str((path.parent / doc["image"]).resolve())
    out.write_text(yaml.safe_dump(doc))
    return out


if __name__ == "__main__":
    main()
