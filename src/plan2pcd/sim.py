"""A simulated building and LiDAR: scenes (YAML), LiDAR models, trajectories, ray casting, bags and TUM poses.

The scene is what the drawing describes plus what it does not: walls extruded to their real heights, the
floor (and a ceiling), machines, shelving, stairways with open space below the flight, and meshes such as
tablet scans. Scans are cast with Open3D's ``RaycastingScene``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import numpy.typing as npt
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from plan2pcd.errors import InputError, ParameterError
from plan2pcd.transforms import matrix_from_xyzrpy

FloatArray = npt.NDArray[np.float64]
Rect = tuple[float, float, float, float]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _rect_ok(r: Rect) -> Rect:
    if not (r[2] > r[0] and r[3] > r[1]):
        raise ValueError(f"rect_m {list(r)} must be X0,Y0,X1,Y1 with X1 > X0 and Y1 > Y0")
    return r


class Wall(_Model):
    rect_m: Rect
    height_m: Annotated[float, Field(gt=0)] = 3.0
    name: str = ""

    @model_validator(mode="after")
    def _check(self) -> Wall:
        _rect_ok(self.rect_m)
        return self


class Box(_Model):
    """A machine or any block standing on the floor (or from ``z0_m``)."""

    rect_m: Rect
    height_m: Annotated[float, Field(gt=0)]
    z0_m: float = 0.0
    name: str = ""

    @model_validator(mode="after")
    def _check(self) -> Box:
        _rect_ok(self.rect_m)
        return self


class Shelving(_Model):
    """Shelving: four posts and ``levels`` boards; open between them."""

    rect_m: Rect
    height_m: Annotated[float, Field(gt=0)]
    levels: Annotated[int, Field(ge=1)] = 4
    name: str = ""

    @model_validator(mode="after")
    def _check(self) -> Shelving:
        _rect_ok(self.rect_m)
        return self


class Stairway(_Model):
    """A straight flight of ``steps`` treads rising ``rise_m`` in ``direction``, open below the flight."""

    rect_m: Rect
    steps: Annotated[int, Field(ge=1)]
    rise_m: Annotated[float, Field(gt=0)]
    direction: str = "+x"
    tread_thickness_m: Annotated[float, Field(gt=0)] = 0.15
    name: str = ""

    @model_validator(mode="after")
    def _check(self) -> Stairway:
        _rect_ok(self.rect_m)
        if self.direction not in ("+x", "-x", "+y", "-y"):
            raise ValueError(f"direction must be +x, -x, +y or -y, got {self.direction!r}")
        return self


class PlacedMesh(_Model):
    """A mesh or scan file (OBJ, PLY ...) placed at (x, y, z, yaw in degrees)."""

    path: Path
    units: str = "m"
    up: str = "z"
    pose: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)


class Scene(_Model):
    """The true building, for simulation."""

    walls: list[Wall] = []
    floor: bool = True
    ceiling_m: Annotated[float, Field(gt=0)] | None = None
    boxes: list[Box] = []
    shelving: list[Shelving] = []
    stairways: list[Stairway] = []
    meshes: list[PlacedMesh] = []
    test_points: dict[str, tuple[float, float, float]] = {}  # name: (x, y, yaw in degrees)


class Lidar(_Model):
    """A spinning multi-beam LiDAR."""

    name: str = "VLP-16"
    elevations_deg: list[float] = [-15.0 + 2.0 * k for k in range(16)]
    azimuth_step_deg: Annotated[float, Field(gt=0)] = 0.2
    rate_hz: Annotated[float, Field(gt=0)] = 10.0
    min_range_m: Annotated[float, Field(ge=0)] = 0.4
    max_range_m: Annotated[float, Field(gt=0)] = 100.0
    range_noise_m: Annotated[float, Field(ge=0)] = 0.03
    mount_height_m: float = 1.0

    def directions(self) -> tuple[FloatArray, npt.NDArray[np.uint16]]:
        """Unit ray directions in the sensor frame (x forward, z up) and the ring of each."""
        el = np.radians(np.asarray(self.elevations_deg, dtype=np.float64))
        az = np.radians(np.arange(0.0, 360.0, self.azimuth_step_deg))
        e, a = np.meshgrid(el, az, indexing="ij")
        d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1).reshape(-1, 3)
        ring = np.repeat(np.arange(len(el), dtype=np.uint16), len(az))
        return d, ring


VLP16 = Lidar()


def load_model(cls: type[_Model], path: str | Path, what: str) -> Any:
    """A scene, LiDAR or trajectory from YAML, validated; a bad file is one clear error."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{what} not found: {path}")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
        model = cls.model_validate(data)
    except yaml.YAMLError as exc:
        raise InputError(f"{path}: not valid YAML: {str(exc).splitlines()[0]}") from None
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"])
        raise InputError(f"{path}: invalid {what}: {loc}: {str(err['msg']).removeprefix('Value error, ')}") from None
    if isinstance(model, Scene):
        meshes = [
            m if m.path.is_absolute() else m.model_copy(update={"path": path.parent / m.path}) for m in model.meshes
        ]
        model = model.model_copy(update={"meshes": meshes})
        for m in meshes:
            if not m.path.is_file():
                raise InputError(f"{path}: the scene's mesh {m.path} does not exist")
    return model


def load_scene(path: str | Path) -> Scene:
    return load_model(Scene, path, "scene")  # type: ignore[no-any-return]


def load_lidar(spec: str | Path) -> Lidar:
    """``vlp16`` or a LiDAR YAML file."""
    if str(spec).lower() in ("vlp16", "vlp-16"):
        return VLP16
    return load_model(Lidar, spec, "LiDAR model")  # type: ignore[no-any-return]


# ---------------------------------------------------------------------------------------------- geometry


def _box_mesh(
    x0: float, y0: float, z0: float, x1: float, y1: float, z1: float
) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    v = np.array([[x, y, z] for z in (z0, z1) for y in (y0, y1) for x in (x0, x1)], dtype=np.float64)
    f = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4], [2, 6, 3], [3, 6, 7],
                  [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]], dtype=np.int64)  # fmt: skip
    return v, f


def scene_boxes(scene: Scene) -> list[tuple[float, float, float, float, float, float]]:
    """Every solid of the scene (but meshes) as an axis-aligned box (x0, y0, z0, x1, y1, z1)."""
    out = [(w.rect_m[0], w.rect_m[1], 0.0, w.rect_m[2], w.rect_m[3], w.height_m) for w in scene.walls]
    out += [(b.rect_m[0], b.rect_m[1], b.z0_m, b.rect_m[2], b.rect_m[3], b.z0_m + b.height_m) for b in scene.boxes]
    for s in scene.shelving:
        x0, y0, x1, y1 = s.rect_m
        p = 0.08
        for cx, cy in ((x0, y0), (x1 - p, y0), (x0, y1 - p), (x1 - p, y1 - p)):
            out.append((cx, cy, 0.0, cx + p, cy + p, s.height_m))
        for k in range(s.levels):
            z = 0.15 + (s.height_m - 0.15) * k / max(1, s.levels - 1)
            out.append((x0, y0, z - 0.03, x1, y1, z))
    for st in scene.stairways:
        x0, y0, x1, y1 = st.rect_m
        along_x = st.direction in ("+x", "-x")
        length = (x1 - x0) if along_x else (y1 - y0)
        for k in range(st.steps):
            top = st.rise_m * (k + 1) / st.steps
            a = length * k / st.steps
            b = length * (k + 1) / st.steps
            if st.direction in ("-x", "-y"):
                a, b = length - b, length - a
            z0 = max(0.0, top - st.tread_thickness_m)
            if along_x:
                out.append((x0 + a, y0, z0, x0 + b, y1, top))
            else:
                out.append((x0, y0 + a, z0, x1, y0 + b, top))
    return out


def scene_triangles(scene: Scene, pad_m: float = 5.0) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """The scene as one triangle mesh (vertices, faces): boxes, floor, ceiling and placed meshes."""
    verts: list[FloatArray] = []
    faces: list[npt.NDArray[np.int64]] = []
    n = 0

    def add(v: FloatArray, f: npt.NDArray[np.int64]) -> None:
        nonlocal n
        verts.append(v)
        faces.append(f + n)
        n += len(v)

    boxes = scene_boxes(scene)
    for b in boxes:
        add(*_box_mesh(*b))
    if boxes:
        arr = np.array(boxes)
        lo, hi = arr[:, :2].min(axis=0) - pad_m, arr[:, 3:5].max(axis=0) + pad_m
    else:
        lo, hi = np.array([-50.0, -50.0]), np.array([50.0, 50.0])
    if scene.floor:
        add(*_box_mesh(lo[0], lo[1], -0.05, hi[0], hi[1], 0.0))
    if scene.ceiling_m is not None:
        add(*_box_mesh(lo[0], lo[1], scene.ceiling_m, hi[0], hi[1], scene.ceiling_m + 0.05))
    for m in scene.meshes:
        v, f = _read_mesh(m)
        add(v, f)
    if not verts:
        raise InputError("the scene has nothing in it: no walls, floor, objects or meshes")
    return np.concatenate(verts), np.concatenate(faces)


def _read_mesh(m: PlacedMesh) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    import open3d as o3d

    from plan2pcd.scans import UNITS, UpAxis, _to_z_up

    mesh = o3d.io.read_triangle_mesh(m.path)
    v = np.asarray(mesh.vertices, dtype=np.float64) * UNITS[m.units]
    f = np.asarray(mesh.triangles, dtype=np.int64)
    if len(f) == 0:
        raise InputError(f"{m.path}: the scene's mesh has no faces")
    v = _to_z_up(v, UpAxis(m.up))
    x, y, z, yaw = m.pose
    t = matrix_from_xyzrpy(x, y, z, 0, 0, math.radians(yaw))
    return v @ t[:3, :3].T + t[:3, 3], f


class Raycaster:
    """Casts LiDAR scans in a scene (or in a triangle mesh given as vertices and faces)."""

    def __init__(self, scene: Scene | tuple[FloatArray, npt.NDArray[np.int64]], lidar: Lidar = VLP16) -> None:
        import open3d as o3d

        v, f = scene_triangles(scene) if isinstance(scene, Scene) else scene
        mesh = o3d.t.geometry.TriangleMesh()
        mesh.vertex.positions = o3d.core.Tensor(v.astype(np.float32))  # type: ignore[call-overload]
        mesh.triangle.indices = o3d.core.Tensor(f.astype(np.int32))  # type: ignore[call-overload]
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(mesh)
        self._o3c = o3d.core
        self.lidar = lidar
        self.directions, self.rings = lidar.directions()
        self._d32 = self.directions.astype(np.float32)

    def scans(
        self, poses: Sequence[FloatArray], rng: np.random.Generator, batch: int = 16
    ) -> Iterator[tuple[npt.NDArray[np.float32], npt.NDArray[np.uint16]]]:
        """For each ``T_map_sensor``, the scan's points in the sensor frame (float32) and their rings."""
        d = self._d32
        n = len(d)
        lo, hi = np.float32(self.lidar.min_range_m), np.float32(self.lidar.max_range_m)
        sigma = np.float32(self.lidar.range_noise_m)

        def cast(chunk: Sequence[FloatArray]) -> npt.NDArray[np.float32]:
            rays = np.empty((len(chunk), n, 6), dtype=np.float32)
            for k, t in enumerate(chunk):
                rays[k, :, :3] = t[:3, 3]
                rays[k, :, 3:] = d @ t[:3, :3].T.astype(np.float32)
            out: Any = self._scene.cast_rays(self._o3c.Tensor(rays.reshape(-1, 6)))  # type: ignore[call-overload]
            return np.asarray(out["t_hit"].numpy().reshape(len(chunk), n))

        # The next batch is cast in a worker thread while this one's hits become points.
        from concurrent.futures import ThreadPoolExecutor

        chunks = [poses[s : s + batch] for s in range(0, len(poses), batch)]
        with ThreadPoolExecutor(max_workers=1) as pool:
            pending = pool.submit(cast, chunks[0]) if chunks else None
            for i in range(len(chunks)):
                assert pending is not None
                hit = pending.result()
                pending = pool.submit(cast, chunks[i + 1]) if i + 1 < len(chunks) else None
                for k in range(len(hit)):
                    r = hit[k]
                    idx = np.flatnonzero((r >= lo) & (r <= hi))  # misses are inf
                    rr = r[idx] + rng.standard_normal(len(idx), dtype=np.float32) * sigma
                    yield d[idx] * rr[:, None], self.rings[idx]

    def scan(self, T_map_sensor: FloatArray, rng: np.random.Generator) -> FloatArray:
        return np.asarray(next(self.scans([T_map_sensor], rng))[0], dtype=np.float64)


# ---------------------------------------------------------------------------------------------- trajectories


class TestPointsTrajectory(_Model):
    """Visit the scene's test points in ``order``, staying ``dwell_s`` at each, moving at ``speed_m_s``."""

    __test__ = False  # not a test class, despite its name

    order: list[str]
    dwell_s: Annotated[float, Field(ge=0)] = 10.0
    speed_m_s: Annotated[float, Field(gt=0)] = 0.5


class ViaPoint(_Model):
    x: float
    y: float
    speed_m_s: Annotated[float, Field(gt=0)]


class PathTrajectory(_Model):
    """Drive through via points (heading along the path), at the speed given at each, interpolated."""

    via: list[ViaPoint]

    @model_validator(mode="after")
    def _check(self) -> PathTrajectory:
        if len(self.via) < 2:
            raise ValueError("a path needs two or more via points")
        return self


class Trajectory(_Model):
    test_points: TestPointsTrajectory | None = None
    path: PathTrajectory | None = None

    @model_validator(mode="after")
    def _one(self) -> Trajectory:
        if (self.test_points is None) == (self.path is None):
            raise ValueError("give either test_points or path")
        return self


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def sample_trajectory(traj: Trajectory, scene: Scene, rate_hz: float) -> tuple[FloatArray, FloatArray]:
    """Times (s from 0) and planar poses (x, y, yaw in radians) of the robot at ``rate_hz``."""
    dt = 1.0 / rate_hz
    out: list[tuple[float, float, float]] = []
    if traj.test_points is not None:
        tp = traj.test_points
        missing = [n for n in tp.order if n not in scene.test_points]
        if missing:
            have = ", ".join(scene.test_points) or "none"
            raise ParameterError(f"test points {', '.join(missing)} are not in the scene (it has {have})")
        pts = [scene.test_points[n] for n in tp.order]
        for k, (x, y, yaw_deg) in enumerate(pts):
            yaw = math.radians(yaw_deg)
            out += [(x, y, yaw)] * max(1, round(tp.dwell_s * rate_hz))
            if k + 1 < len(pts):
                nx, ny, nyaw_deg = pts[k + 1]
                dist = math.hypot(nx - x, ny - y)
                steps = max(1, round(dist / tp.speed_m_s * rate_hz))
                dyaw = _wrap(math.radians(nyaw_deg) - yaw)
                for s in range(1, steps):
                    f = s / steps
                    out.append((x + (nx - x) * f, y + (ny - y) * f, yaw + dyaw * f))
    else:
        assert traj.path is not None
        via = traj.path.via
        for a, b in itertools.pairwise(via):
            seg = math.hypot(b.x - a.x, b.y - a.y)
            yaw = math.atan2(b.y - a.y, b.x - a.x)
            along = 0.0
            while along < seg:
                f = along / seg
                out.append((a.x + (b.x - a.x) * f, a.y + (b.y - a.y) * f, yaw))
                along += (a.speed_m_s + (b.speed_m_s - a.speed_m_s) * f) * dt
        out.append((via[-1].x, via[-1].y, out[-1][2]))
    arr = np.array(out, dtype=np.float64)
    return np.arange(len(arr), dtype=np.float64) * dt, arr


def check_clear(scene: Scene, times: FloatArray, planar: FloatArray, height_m: float, margin_m: float = 0.1) -> None:
    """Refuse a trajectory whose sensor passes through a solid of the scene (a wall, a machine ...)."""
    solids = [(w.name or "a wall", w.rect_m, 0.0, w.height_m) for w in scene.walls]
    solids += [(b.name or "a box", b.rect_m, b.z0_m, b.z0_m + b.height_m) for b in scene.boxes]
    names = {tuple(v): k for k, v in scene.test_points.items()}
    for name, (x0, y0, x1, y1), z0, z1 in solids:
        if not z0 <= height_m <= z1:
            continue
        hit = ((planar[:, 0] > x0 - margin_m) & (planar[:, 0] < x1 + margin_m) & (planar[:, 1] > y0 - margin_m)
               & (planar[:, 1] < y1 + margin_m))  # fmt: skip
        if hit.any():
            k = int(np.argmax(hit))
            x, y, yaw = planar[k]
            tp = names.get((float(x), float(y), round(math.degrees(yaw), 9)))
            where = f"test point {tp}" if tp else f"the trajectory at t = {times[k]:.1f} s"
            raise ParameterError(f"{where} ({x:.2f}, {y:.2f}) is inside {name} ({x0:g}..{x1:g}, {y0:g}..{y1:g} m)")


def sensor_poses(planar: FloatArray, lidar: Lidar) -> list[FloatArray]:
    """``T_map_sensor`` of each planar robot pose, the sensor ``mount_height_m`` above the floor."""
    return [matrix_from_xyzrpy(x, y, lidar.mount_height_m, 0.0, 0.0, yaw) for x, y, yaw in planar]


@dataclass(frozen=True)
class Simulation:
    """Scans (sensor frame), their stamps (s) and true poses."""

    stamps: FloatArray
    poses: list[FloatArray]
    scans: list[npt.NDArray[np.float32]]
    rings: list[npt.NDArray[np.uint16]]


def simulate_scans(scene: Scene, lidar: Lidar, traj: Trajectory, seed: int = 0) -> Simulation:
    """Cast a scan at every pose of the trajectory."""
    times, planar = sample_trajectory(traj, scene, lidar.rate_hz)
    check_clear(scene, times, planar, lidar.mount_height_m)
    poses = sensor_poses(planar, lidar)
    rc = Raycaster(scene, lidar)
    rng = np.random.default_rng(seed)
    scans, rings = [], []
    for pts, ring in rc.scans(poses, rng):
        scans.append(pts)
        rings.append(ring)
    return Simulation(times, poses, scans, rings)


def lidar_map(sim: Simulation, voxel_m: float = 0.2) -> FloatArray:
    """The map a robot driving the trajectory would make: scans at their true poses, voxel filtered."""
    from plan2pcd.ndt import voxel_filter
    from plan2pcd.transforms import transform_points

    pts = np.concatenate([transform_points(t, s.astype(np.float64)) for t, s in zip(sim.poses, sim.scans, strict=True)])
    return voxel_filter(pts, voxel_m)


@dataclass(frozen=True)
class SimulationReport:
    """What ``simulate`` wrote."""

    scans: int
    duration_s: float
    scans_per_s: float
    output: Path
    ground_truth: Path
    lidar_map: Path | None


def simulate(
    scene: Scene | str | Path,
    out_dir: str | Path,
    *,
    trajectory: Trajectory,
    lidar: Lidar = VLP16,
    fmt: str = "bag",
    seed: int = 0,
    lidar_map_voxel_m: float | None = 0.2,
    topic: str = "/points_raw",
    force: bool = False,
    progress: Any = None,
) -> SimulationReport:
    """Simulate scans along a trajectory and write them: a ROS 2 bag (mcap) with PointCloud2 on ``topic``
    (``fmt="bag"``) or a folder of PCD files (``fmt="pcd"``), the true poses as ``ground_truth.tum``, and the
    map a robot would have made (``lidar_map.pcd``, scans at their true poses voxel filtered)."""
    import time

    from plan2pcd.bags import T0_S, write_bag, write_pcd_folder, write_tum
    from plan2pcd.pcd import write_pcd

    if fmt not in ("bag", "pcd"):
        raise ParameterError(f"expected the output format bag or pcd, got {fmt!r}")
    sc = load_scene(scene) if not isinstance(scene, Scene) else scene
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data_path = out / ("scans" if fmt == "pcd" else "bag")
    gt_path, map_path = out / "ground_truth.tum", out / "lidar_map.pcd"
    for p in (data_path, gt_path) + ((map_path,) if lidar_map_voxel_m else ()):
        if p.exists() and not force:
            raise InputError(f"{p} exists; use --force to overwrite it")
    t0 = time.perf_counter()
    sim = simulate_scans(sc, lidar, trajectory, seed)
    elapsed = time.perf_counter() - t0
    stamps = T0_S + sim.stamps
    if fmt == "bag":
        write_bag(data_path, stamps, sim.scans, sim.rings, topic=topic, force=force)
    else:
        write_pcd_folder(data_path, stamps, sim.scans, force=force)
    write_tum(gt_path, stamps, sim.poses)
    if lidar_map_voxel_m:
        write_pcd(map_path, lidar_map(sim, lidar_map_voxel_m), force=force)
    return SimulationReport(len(sim.scans), float(sim.stamps[-1]) if len(sim.stamps) else 0.0,
                            len(sim.scans) / elapsed if elapsed else 0.0, data_path, gt_path,
                            map_path if lidar_map_voxel_m else None)  # fmt: skip


def trajectory_from_options(order: str | None, dwell_s: float, speed_m_s: float, path: str | Path | None) -> Trajectory:
    """A trajectory from the command line: test points in order (``C,F,B,E,A,D``) or a trajectory YAML."""
    if (order is None) == (path is None):
        raise ParameterError("expected --test-points ORDER or --trajectory FILE (one of them)")
    if path is not None:
        return load_model(Trajectory, path, "trajectory")  # type: ignore[no-any-return]
    names = [n.strip() for n in str(order).split(",") if n.strip()]
    return Trajectory(test_points=TestPointsTrajectory(order=names, dwell_s=dwell_s, speed_m_s=speed_m_s))
