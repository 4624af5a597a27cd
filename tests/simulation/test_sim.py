from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("open3d")

from plan2pcd.errors import InputError, OutputError, ParameterError
from plan2pcd.geometry.transforms import matrix_from_xyzrpy, transform_points
from plan2pcd.io.recordings import read_scans, read_tum, write_tum
from plan2pcd.modes import LengthUnit, RecordingFormat, UpAxis
from plan2pcd.sample import sample_path
from plan2pcd.simulation.lidar import VLP16, Lidar
from plan2pcd.simulation.raycast import Raycaster
from plan2pcd.simulation.run import simulate, simulate_scans
from plan2pcd.simulation.scene import Box, PlacedMesh, Rect, Scene, Shelving, Stairway, Wall, load_scene
from plan2pcd.simulation.trajectory import (
    PathTrajectory,
    TestPointsTrajectory,
    Trajectory,
    ViaPoint,
    sample_trajectory,
)
from plan2pcd.validation import revised

ROOM = Scene(
    walls=[Wall(rect_m=(0, 0, 10, 0.2), height_m=3), Wall(rect_m=(0, 7.8, 10, 8), height_m=3),
           Wall(rect_m=(0, 0.2, 0.2, 7.8), height_m=3), Wall(rect_m=(9.8, 0.2, 10, 7.8), height_m=3)],
    test_points={"A": (5.0, 4.0, 0.0), "B": (2.0, 2.0, 90.0)},
)  # fmt: skip


def test_vlp16_model() -> None:
    d, ring = VLP16.directions()
    assert len(d) == 16 * 1800 and ring.max() == 15
    el = np.degrees(np.arcsin(d[:, 2]))
    assert el.min() == pytest.approx(-15) and el.max() == pytest.approx(15)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)


def test_ranges_against_known_walls() -> None:
    lidar = Lidar(elevations_deg=[0.0], azimuth_step_deg=90.0, range_noise_m=0.0)
    rc = Raycaster(ROOM, lidar)
    pts = rc.scan(matrix_from_xyzrpy(5.0, 4.0, 1.0, 0, 0, 0), np.random.default_rng(0))
    # Rays along +x, +y, -x, -y from (5, 4) hit the inner faces at x = 9.8, y = 7.8, x = 0.2, y = 0.2.
    np.testing.assert_allclose(pts, [[4.8, 0, 0], [0, 3.8, 0], [-4.8, 0, 0], [0, -3.8, 0]], atol=1e-4)
    yawed = rc.scan(matrix_from_xyzrpy(5.0, 4.0, 1.0, 0, 0, math.pi / 2), np.random.default_rng(0))
    np.testing.assert_allclose(yawed, [[3.8, 0, 0], [0, 4.8, 0], [-3.8, 0, 0], [0, -4.8, 0]], atol=1e-4)


def test_floor_noise_and_stairway_open_below() -> None:
    scene = revised(ROOM, stairways=[Stairway(rect_m=(3, 3, 6, 4), steps=6, rise_m=1.8)])
    lidar = Lidar(elevations_deg=[-90.0 + 1e-6], azimuth_step_deg=120.0, range_noise_m=0.03)
    rc = Raycaster(scene, lidar)
    rng = np.random.default_rng(1)
    down = np.concatenate([rc.scan(matrix_from_xyzrpy(2.0, 6.0, 1.0, 0, 0, 0), rng) for _ in range(300)])
    assert abs(down[:, 2].mean() + 1.0) < 0.005 and abs(down[:, 2].std() - 0.03) < 0.005  # floor 1 m down
    # Under the top tread (z 1.65..1.8) a sensor at 1.0 m sees the floor: the space below the flight is open.
    under = rc.scan(matrix_from_xyzrpy(5.8, 3.5, 1.0, 0, 0, 0), np.random.default_rng(2))
    assert abs(under[:, 2].mean() + 1.0) < 0.1
    up = Raycaster(scene, Lidar(elevations_deg=[90.0 - 1e-6], azimuth_step_deg=120.0, range_noise_m=0.0))
    above = up.scan(matrix_from_xyzrpy(5.8, 3.5, 1.0, 0, 0, 0), np.random.default_rng(2))
    assert np.allclose(above[:, 2], 1.8 - 0.15 - 1.0, atol=1e-4)  # the underside of the top tread


def test_trajectories() -> None:
    t, p = sample_trajectory(Trajectory(test_points=TestPointsTrajectory(order=["A", "B"], dwell_s=2, speed_m_s=1.0)),
                             ROOM, 10.0)  # fmt: skip
    assert np.allclose(p[:20], [5.0, 4.0, 0.0]) and np.allclose(p[-20:], [2.0, 2.0, math.pi / 2])
    moving = p[20:-20]
    step = np.hypot(*np.diff(moving[:, :2], axis=0).T)
    assert np.allclose(step, 0.1, atol=0.01)  # 1 m/s at 10 Hz
    assert np.allclose(np.diff(t), 0.1)
    path = Trajectory(path=PathTrajectory(via=[ViaPoint(x=0, y=0, speed_m_s=1.0), ViaPoint(x=10, y=0, speed_m_s=1.0)]))
    _, q = sample_trajectory(path, ROOM, 10.0)
    assert len(q) == pytest.approx(101, abs=1) and np.allclose(q[:, 2], 0.0)
    with pytest.raises(ParameterError, match="not in the scene"):
        sample_trajectory(Trajectory(test_points=TestPointsTrajectory(order=["Z"])), ROOM, 10.0)


def test_simulate_bag_and_pcd_round_trip(tmp_path: Path) -> None:
    traj = Trajectory(test_points=TestPointsTrajectory(order=["A", "B"], dwell_s=0.3, speed_m_s=2.0))
    for fmt in ("bag", "pcd"):
        rep = simulate(ROOM, tmp_path / fmt, trajectory=traj, fmt=fmt, seed=3)
        stamps, poses = read_tum(rep.ground_truth)
        scans = list(read_scans(rep.output))
        assert len(scans) == len(stamps) == rep.scans > 5
        np.testing.assert_allclose([s for s, _ in scans], stamps, atol=1e-6)
        # Every scan point, put at its true pose, lies on a wall face or the floor.
        for (_, pts), pose in zip(scans[::3], poses[::3], strict=True):
            m = transform_points(pose, pts)
            on_floor = np.abs(m[:, 2]) < 0.12
            on_wall = (np.minimum.reduce([np.abs(m[:, 0] - 0.2), np.abs(m[:, 0] - 9.8), np.abs(m[:, 1] - 0.2),
                                          np.abs(m[:, 1] - 7.8)]) < 0.12)  # fmt: skip
            assert (on_floor | on_wall).mean() > 0.99
    assert (tmp_path / "bag" / "lidar_map.pcd").is_file()
    with pytest.raises(OutputError, match="exists"):
        simulate(ROOM, tmp_path / "bag", trajectory=traj)


def test_tum_round_trip(tmp_path: Path) -> None:
    poses = [matrix_from_xyzrpy(1, 2, 3, 0.1, -0.2, 0.3), matrix_from_xyzrpy(-1, 0, 0.5, 0, 0, 3.0)]
    write_tum(tmp_path / "p.tum", [0.0, 0.1], poses)
    t, back = read_tum(tmp_path / "p.tum")
    np.testing.assert_allclose(t, [0.0, 0.1])
    for a, b in zip(poses, back, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-6)


def test_bundled_scene_and_bad_scenes(tmp_path: Path) -> None:
    scene = load_scene(sample_path("factory_scene.yaml"))
    assert set(scene.test_points) == set("ABCDEF") and scene.stairways and scene.boxes and scene.shelving
    (tmp_path / "s.yaml").write_text("walls: []\nmeshes:\n  - {path: missing.obj}\n")
    with pytest.raises(InputError, match="does not exist"):
        load_scene(tmp_path / "s.yaml")
    (tmp_path / "t.yaml").write_text("boxes:\n  - {rect_m: [0, 0, -1, 1], height_m: 1}\n")
    with pytest.raises(InputError, match="X1 > X0"):
        load_scene(tmp_path / "t.yaml")
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="greater than 0"):
        Box(rect_m=(0, 0, 1, 1), height_m=-1)


def test_survey_map_holds_what_a_lidar_sees(tmp_path: Path) -> None:
    from plan2pcd import build_map
    from tests.helpers import draw_walls

    # A 10 x 8 m room with 0.2 m walls and a 0.4 m pillar in the middle.
    rects = [(0, 0, 1000, 20), (0, 780, 1000, 800), (0, 20, 20, 780), (980, 20, 1000, 780), (480, 380, 520, 420)]
    draw_walls(tmp_path / "room.png", (1000, 800), rects)
    res = build_map(tmp_path / "room.png", metres_per_pixel=0.01, gap_m=0.2, walls="survey", height_m=3.0,
                    survey_spacing_m=2.0)  # fmt: skip
    p = res.points
    fig = res.report.figures
    assert fig["survey_poses"] >= 8
    floor = np.abs(p[:, 2]) < 0.05
    # Wall points lie on the faces that face the room: x = 0.2 or 9.8, y = 0.2 or 7.8, or the pillar's faces;
    # none inside a wall, none on the outer faces.
    walls = p[~floor]
    d = np.minimum.reduce([np.abs(walls[:, 0] - 0.2), np.abs(walls[:, 0] - 9.8), np.abs(walls[:, 1] - 0.2),
                           np.abs(walls[:, 1] - 7.8), np.maximum(np.abs(walls[:, 0] - 5.0), np.abs(walls[:, 1] - 4.0))
                           - 0.2])  # fmt: skip
    assert np.abs(d).max() < 0.12 and walls[:, 2].max() <= 3.0
    inside_room = (p[:, 0] > 0.2) & (p[:, 0] < 9.8) & (p[:, 1] > 0.2) & (p[:, 1] < 7.8)
    assert floor[inside_room].sum() > 0.5 * (9.6 * 7.6 / 0.2**2)  # the floor is there, at the gap's density
    assert (p[:, 0] > 0.0).all() and (p[:, 0] < 10.0).all()  # a closed room: nothing outside it


@pytest.mark.parametrize("kind", ["ros1", "sqlite3"])
def test_reads_ros1_and_sqlite3_bags(tmp_path: Path, kind: str) -> None:
    from rosbags.typesys import Stores, get_typestore

    from plan2pcd.io.recordings import read_scans

    pts = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [np.nan, 0.0, 0.0]], dtype=np.float32)
    store = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
    pc2, pf = store.types["sensor_msgs/msg/PointCloud2"], store.types["sensor_msgs/msg/PointField"]
    header_t, time_t = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    fields = [pf(name=n, offset=4 * k, datatype=7, count=1) for k, n in enumerate("xyz")]
    header = (header_t(seq=0, stamp=time_t(sec=5, nanosec=500_000_000), frame_id="velodyne") if kind == "ros1"
              else header_t(stamp=time_t(sec=5, nanosec=500_000_000), frame_id="velodyne"))  # fmt: skip
    msg = pc2(header=header, height=1, width=3, fields=fields, is_bigendian=False, point_step=12, row_step=36,
              data=np.frombuffer(pts.tobytes(), dtype=np.uint8), is_dense=False)  # fmt: skip
    if kind == "ros1":
        from rosbags.rosbag1 import Writer as Ros1Writer

        path = tmp_path / "scans.bag"
        with Ros1Writer(path) as w:
            conn = w.add_connection("/velodyne_points", pc2.__msgtype__, typestore=store)
            w.write(conn, 5_500_000_000, store.serialize_ros1(msg, pc2.__msgtype__))
    else:
        from rosbags.rosbag2 import Writer as Ros2Writer

        path = tmp_path / "bag"
        with Ros2Writer(path, version=8) as w:
            conn = w.add_connection("/velodyne_points", pc2.__msgtype__, typestore=store)
            w.write(conn, 5_500_000_000, store.serialize_cdr(msg, pc2.__msgtype__))
    ((stamp, got),) = list(read_scans(path))
    assert stamp == pytest.approx(5.5)
    np.testing.assert_array_equal(got, pts[:2].astype(np.float64))  # the NaN point dropped


def test_survey_seeds_choose_the_free_space(tmp_path: Path) -> None:
    from plan2pcd import build_map
    from plan2pcd.errors import DrawingError
    from tests.helpers import draw_walls

    # An open plan: an L of walls that encloses nothing; only a seed tells where to survey.
    draw_walls(tmp_path / "l.png", (800, 600), [(0, 0, 800, 20), (0, 20, 20, 600)])
    with pytest.raises(DrawingError, match="no free space"):
        build_map(tmp_path / "l.png", metres_per_pixel=0.01, walls="survey")
    res = build_map(tmp_path / "l.png", metres_per_pixel=0.01, walls="survey", survey_seeds_m=[(4.0, 3.0)],
                    survey_spacing_m=2.0)  # fmt: skip
    assert res.report.figures["survey_poses"] > 4
    with pytest.raises(DrawingError, match="in a wall"):
        build_map(tmp_path / "l.png", metres_per_pixel=0.01, walls="survey", survey_seeds_m=[(4.0, 5.9)])


def test_a_placed_mesh_is_seen(tmp_path: Path) -> None:
    import open3d as o3d

    # open3d's stub types the file name as os.PathLike only; the binding takes str as well.
    o3d.io.write_triangle_mesh(
        str(tmp_path / "crate.obj"),  # type: ignore[arg-type]
        o3d.geometry.TriangleMesh.create_box(1.0, 1.0, 2.0),
    )
    scene = revised(ROOM, meshes=[PlacedMesh(path=tmp_path / "crate.obj", pose=(7.0, 3.5, 0.0, 0.0))])
    rc = Raycaster(scene, Lidar(elevations_deg=[0.0], azimuth_step_deg=90.0, range_noise_m=0.0))
    pts = rc.scan(matrix_from_xyzrpy(5.0, 4.0, 1.0, 0, 0, 0), np.random.default_rng(0))
    np.testing.assert_allclose(pts[0], [2.0, 0.0, 0.0], atol=1e-4)  # +x now hits the crate's face at x = 7


def test_one_rectangle_rule_for_every_solid() -> None:
    from pydantic import TypeAdapter, ValidationError

    # The rule belongs to the Rect type: every model with a Rect field checks it, on that field.
    with pytest.raises(ValidationError, match="X1 > X0"):
        TypeAdapter(Rect).validate_python((0, 0, -1, 1))
    solids: list[tuple[type, dict[str, float]]] = [(Wall, {}), (Box, {"height_m": 1}), (Shelving, {"height_m": 1}),
                                                   (Stairway, {"steps": 2, "rise_m": 0.4})]  # fmt: skip
    for cls, extra in solids:
        with pytest.raises(ValidationError, match="Y1 > Y0") as exc:
            cls(rect_m=(0, 0, 1, -1), **extra)
        assert [e["loc"] for e in exc.value.errors()] == [("rect_m",)]


def test_a_bad_scene_file_is_one_line_with_every_error(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("boxes:\n  - {rect_m: [0, 0, 1, 1], height_m: -1}\nwals: []\n")
    with pytest.raises(InputError) as exc:
        load_scene(path)
    msg = str(exc.value)
    assert msg.startswith(f"{path}: invalid scene: ") and "\n" not in msg
    assert "boxes.0.height_m: Input should be greater than 0, got -1" in msg
    assert "wals: unknown key (misspelled?)" in msg


def test_placed_mesh_units_and_up_axis_are_enums(tmp_path: Path) -> None:
    import open3d as o3d

    # A 1 x 2 x 1 m crate in centimetres, y up: 2 m tall once z is up.
    (tmp_path / "meshes").mkdir()
    box = o3d.geometry.TriangleMesh.create_box(100.0, 200.0, 100.0)
    # open3d's stub types the file name as os.PathLike only; the binding takes str as well.
    o3d.io.write_triangle_mesh(str(tmp_path / "meshes" / "crate.obj"), box)  # type: ignore[arg-type]
    path = tmp_path / "s.yaml"
    path.write_text("meshes:\n  - {path: meshes/crate.obj, units: cm, up: y, pose: [7.0, 4.5, 0.0, 0.0]}\n")
    scene = load_scene(path)
    (mesh,) = scene.meshes
    assert mesh.path == tmp_path / "meshes" / "crate.obj"
    assert mesh.units is LengthUnit.CM and mesh.up is UpAxis.Y
    lidar = Lidar(elevations_deg=[0.0, 20.0, 40.0], azimuth_step_deg=90.0, range_noise_m=0.0)
    rc = Raycaster(revised(ROOM, meshes=scene.meshes), lidar)
    ((pts, rings),) = list(rc.scans([matrix_from_xyzrpy(5.0, 4.0, 1.0, 0, 0, 0)], np.random.default_rng(0)))
    ahead = (np.abs(pts[:, 1]) < 1e-3) & (pts[:, 0] > 0)
    # From 1 m up at x = 5, the rays along +x hit the crate's face at x = 7 at 0 and 20 degrees (z 1.0 and 1.73)
    # and pass over its top (z 2) at 40 degrees (z 2.68), then over the 3 m walls.
    assert rings[ahead].tolist() == [0, 1]
    np.testing.assert_allclose(np.linalg.norm(pts[ahead], axis=1), [2.0, 2.0 / math.cos(math.radians(20))], atol=1e-4)
    path.write_text("meshes:\n  - {path: meshes/crate.obj, units: furlong}\n")
    with pytest.raises(InputError, match=r"meshes\.0\.units"):
        load_scene(path)


def test_simulate_takes_the_format_enum_and_refuses_existing_outputs(tmp_path: Path) -> None:
    import inspect

    assert inspect.signature(simulate, eval_str=True).parameters["fmt"].annotation == RecordingFormat | str
    traj = Trajectory(test_points=TestPointsTrajectory(order=["A"], dwell_s=0.2))
    lidar = Lidar(elevations_deg=[0.0], azimuth_step_deg=10.0)
    rep = simulate(ROOM, tmp_path, trajectory=traj, lidar=lidar, fmt=RecordingFormat.PCD, lidar_map_voxel_m=None)
    assert rep.output == tmp_path / "scans" and rep.scans == 2 and rep.lidar_map is None
    with pytest.raises(OutputError, match=r"scans exists"):
        simulate(ROOM, tmp_path, trajectory=traj, lidar=lidar, fmt="pcd", lidar_map_voxel_m=None)
    simulate(ROOM, tmp_path, trajectory=traj, lidar=lidar, fmt="pcd", lidar_map_voxel_m=None, force=True)
    with pytest.raises(ParameterError, match="bag or pcd, got 'ply'"):
        simulate(ROOM, tmp_path, trajectory=traj, lidar=lidar, fmt="ply")


def test_scans_take_transforms_named_by_frames() -> None:
    rc = Raycaster(ROOM, Lidar(elevations_deg=[0.0], azimuth_step_deg=90.0, range_noise_m=0.0))
    T_map_sensor = matrix_from_xyzrpy(5.0, 4.0, 1.0, 0, 0, 0)
    ((pts, rings),) = list(rc.scans(T_map_sensors=[T_map_sensor], rng=np.random.default_rng(0)))
    np.testing.assert_allclose(pts, rc.scan(T_map_sensor, np.random.default_rng(0)), atol=1e-6)
    assert rings.tolist() == [0, 0, 0, 0]


def test_an_interrupted_run_leaves_the_earlier_run_whole(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # Ctrl-C (or SIGTERM, which the command line turns into the same) while the new ground truth is written,
    # after the new scans: the earlier run's files are untouched and no temporary folder is left.
    import plan2pcd.simulation.run as run_module

    traj = Trajectory(test_points=TestPointsTrajectory(order=["A", "B"], dwell_s=0.2, speed_m_s=2.0))
    simulate(ROOM, tmp_path, trajectory=traj, fmt="pcd", seed=1)
    before = {p.relative_to(tmp_path): p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}

    def interrupted(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(run_module, "write_tum", interrupted)
    with pytest.raises(KeyboardInterrupt):
        simulate(ROOM, tmp_path, trajectory=traj, fmt="pcd", seed=2, force=True)
    after = {p.relative_to(tmp_path): p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    assert after == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_simulate_streams_scans_memory_does_not_grow_with_the_drive(tmp_path: Path) -> None:
    import tracemalloc

    from plan2pcd.io.pcd import read_pcd
    from plan2pcd.localization.ndt import voxel_filter

    lidar = revised(VLP16, azimuth_step_deg=0.6)  # a third of the points: the test stays quick
    peaks, reports = [], []
    for dwell in (1.0, 6.0):  # more than 3 times as many scans
        traj = Trajectory(test_points=TestPointsTrajectory(order=["A", "B"], dwell_s=dwell, speed_m_s=2.0))
        calls: list[tuple[int, int]] = []

        def seen(done: int, total: int, calls: list[tuple[int, int]] = calls) -> None:
            calls.append((done, total))

        tracemalloc.start()
        rep = simulate(ROOM, tmp_path / f"d{dwell}", trajectory=traj, lidar=lidar, fmt="pcd", seed=2, progress=seen)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        reports.append(rep)
        assert calls[-1] == (rep.scans, rep.scans) and len(calls) == rep.scans, calls[-3:]
    assert reports[1].scans > 3 * reports[0].scans
    assert peaks[1] < 1.3 * peaks[0], peaks  # all scans held: about 3.5 times the peak
    # The LiDAR map, summed scan by scan, is the voxel filter of all the scans at their true poses.
    held = simulate_scans(ROOM, lidar, traj, seed=2)  # the same drive, every scan in memory
    every = np.concatenate([transform_points(T, s.astype(np.float64)) for T, s in zip(held.poses, held.scans,
                                                                                       strict=True)])  # fmt: skip
    assert reports[1].lidar_map is not None
    np.testing.assert_allclose(read_pcd(reports[1].lidar_map).points, voxel_filter(every, 0.2), atol=1e-6)


THIN = Scene(walls=[*ROOM.walls, Wall(rect_m=(4.0, 1.0, 4.02, 7.0), name="the thin wall")],
             test_points={"W": (2.0, 4.0, 0.0), "E": (6.0, 4.0, 0.0)})  # fmt: skip


@pytest.mark.parametrize("speed", [6.0, 8.0, 40.0])
def test_a_drive_through_a_thin_wall_is_refused_at_any_speed(speed: float) -> None:
    # At these speeds the poses sampled at 10 Hz fall on both sides of the 2 cm wall and none inside it.
    via = [ViaPoint(x=2, y=4, speed_m_s=speed), ViaPoint(x=6, y=4, speed_m_s=speed)]
    traj = Trajectory(path=PathTrajectory(via=via))
    with pytest.raises(ParameterError, match=r"between t = .* runs through the thin wall .* entering it at \(3\.9"):
        simulate_scans(THIN, Lidar(elevations_deg=[0.0], azimuth_step_deg=90.0), traj)
    tp = Trajectory(test_points=TestPointsTrajectory(order=["W", "E"], dwell_s=0.1, speed_m_s=speed))
    with pytest.raises(ParameterError, match="runs through the thin wall"):
        simulate_scans(THIN, Lidar(elevations_deg=[0.0], azimuth_step_deg=90.0), tp)


def test_a_drive_round_a_thin_wall_is_clear() -> None:
    via = [ViaPoint(x=2, y=4, speed_m_s=8.0), ViaPoint(x=4.01, y=7.5, speed_m_s=8.0), ViaPoint(x=6, y=4, speed_m_s=8.0)]
    lidar = Lidar(elevations_deg=[0.0], azimuth_step_deg=90.0)
    sim = simulate_scans(THIN, lidar, Trajectory(path=PathTrajectory(via=via)))
    assert len(sim.scans) > 5


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"min_range_m": 50.0, "max_range_m": 20.0}, "expected min_range_m below max_range_m, got 50 m and 20 m"),
        ({"elevations_deg": []}, "expected one elevation a ring, got none"),
        ({"elevations_deg": [0.0, 120.0]}, "expected angles of -90 to 90 degrees, got 120"),
        ({"azimuth_step_deg": 720.0}, "expected at most 360 degrees"),
    ],
)
def test_impossible_lidar_models_are_refused(tmp_path: Path, changes: dict[str, object], message: str) -> None:
    import yaml

    from plan2pcd.simulation.lidar import load_lidar

    (tmp_path / "l.yaml").write_text(yaml.safe_dump(changes))
    with pytest.raises(InputError, match=message):
        load_lidar(tmp_path / "l.yaml")


@pytest.mark.parametrize(
    ("dwell", "speed", "message"),
    [
        (float("nan"), 0.5, "dwell_s: Input should be a finite number"),
        (-1.0, 0.5, "dwell_s: Input should be greater than or equal to 0"),
        (1.0, 0.0, "speed_m_s: Input should be greater than 0"),
        (1e9, 0.5, "expected a trajectory of at most 1,000,000 scans"),
    ],
)
def test_bad_dwell_and_speed_options_are_one_error(dwell: float, speed: float, message: str) -> None:
    from plan2pcd.simulation.trajectory import trajectory_from_options

    with pytest.raises(ParameterError, match=message):
        traj = trajectory_from_options("A,B", dwell, speed, None)
        sample_trajectory(traj, ROOM, 10.0)


@pytest.mark.parametrize("topic", ["", "no spaces", "/a//b", "/1a", "/points/"])
def test_a_topic_a_bag_cannot_hold_is_refused(topic: str) -> None:
    from plan2pcd.validation import ros_topic

    with pytest.raises(ParameterError, match="expected a ROS topic name"):
        ros_topic(topic)
    assert ros_topic("/points_raw") == "/points_raw"
