"""A Gazebo world as a scene: its triangles where the world puts them, seen by the simulated LiDAR; triangles
given to a scene directly (in Python or YAML) and checked."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("open3d")
pytest.importorskip("trimesh")
pytest.importorskip("collada")

from plan2pcd.errors import InputError, ParameterError
from plan2pcd.geometry.transforms import matrix_from_xyzrpy, transform_points
from plan2pcd.simulation.gazebo import gazebo_scene
from plan2pcd.simulation.lidar import Lidar
from plan2pcd.simulation.raycast import Raycaster
from plan2pcd.simulation.scene import Scene, SceneTriangles, load_scene, scene_triangles
from plan2pcd.validation import revised
from tests.io.test_gazebo import make_world


def test_world_scene_is_cast_where_the_world_puts_it(tmp_path: Path) -> None:
    scene = gazebo_scene(make_world(tmp_path))
    assert [t.name for t in scene.triangles] == ["a", "b", "slab"]  # the plane has no triangles
    assert not scene.floor
    # Model b's triangle stands upright at y = -3 (x 0..2, z 0.5..1.5), model a's at x = 8 (y 0..2); the slab's
    # top is at z = 0.
    lidar = Lidar(elevations_deg=[-20.0, 0.0, 10.0], azimuth_step_deg=1.0, range_noise_m=0.0)
    T_map_sensor = matrix_from_xyzrpy(0.3, -1.0, 1.0, 0.0, 0.0, 0.0)
    pts = transform_points(T_map_sensor, Raycaster(scene, lidar).scan(T_map_sensor, np.random.default_rng(0)))
    on_b = np.abs(pts[:, 1] + 3.0) < 1e-4
    on_a = np.abs(pts[:, 0] - 8.0) < 1e-4
    on_slab = np.abs(pts[:, 2]) < 1e-4
    assert on_b.sum() > 10 and on_a.sum() > 3 and on_slab.sum() > 10
    assert (on_a | on_b | on_slab).all()
    b = pts[on_b]
    assert b[:, 0].min() >= -1e-6 and b[:, 0].max() <= 2 + 1e-6 and b[:, 2].min() >= 0.5 - 1e-6
    s = pts[on_slab]
    assert s[:, 0].min() >= -1e-6 and s[:, 0].max() <= 2 + 1e-6 and s[:, 1].min() >= -1 - 1e-6


def test_models_are_left_out_by_pattern(tmp_path: Path) -> None:
    world = make_world(tmp_path)
    assert [t.name for t in gazebo_scene(world, exclude=["SLAB"]).triangles] == ["a", "b"]
    assert [t.name for t in gazebo_scene(world, exclude=["model://tri"]).triangles] == ["slab"]
    with pytest.raises(InputError, match="expected models with triangles in the world once"):
        gazebo_scene(world, exclude=["*"])
    floor_only = gazebo_scene(world, exclude=["*"], floor=True)
    v, _ = scene_triangles(floor_only)
    assert v[:, 2].max() == 0.0


def test_triangles_given_directly() -> None:
    tri = SceneTriangles(vertices_m=np.array([[0, 0, 0], [4, 0, 0], [0, 2, 0]], dtype=np.float64),
                         faces=np.array([[0, 1, 2]], dtype=np.int64), name="t")  # fmt: skip
    v, f = scene_triangles(Scene(floor=False, triangles=[tri]))
    np.testing.assert_array_equal(v[f[0]], [[0, 0, 0], [4, 0, 0], [0, 2, 0]])
    v, _ = scene_triangles(Scene(triangles=[tri]), pad_m=1.0)  # the floor reaches past the triangles
    np.testing.assert_allclose([v[:, 0].min(), v[:, 0].max(), v[:, 1].max()], [-1, 5, 3])
    again = revised(Scene(triangles=[tri]), ceiling_m=3.0)
    np.testing.assert_array_equal(again.triangles[0].faces, [[0, 1, 2]])


@pytest.mark.parametrize(
    ("triangles", "message"),
    [
        ("vertices_m: [[0, 0], [1, 0], [0, 1]]\n    faces: [[0, 1, 2]]", r"expected vertices as an \(N, 3\) array"),
        ("vertices_m: [[0, 0, 0], [1, 0, 0], [0, 1, 0]]\n    faces: [[0, 1, 3]]", "face indices from 0 to 2"),
        ("vertices_m: [[0, 0, 0], [1, 0, 0], [0, 1, .nan]]\n    faces: [[0, 1, 2]]", "finite"),
        ("vertices_m: [[0, 0, 0], [1, 0, 0], [0, 1, 0]]\n    faces: [[0, 1.5, 2]]", "vertex indices"),
    ],
)
def test_bad_triangles_in_a_scene_yaml(tmp_path: Path, triangles: str, message: str) -> None:
    path = tmp_path / "scene.yaml"
    path.write_text(f"triangles:\n  - {triangles}\n")
    with pytest.raises(InputError, match=message) as err:
        load_scene(path)
    assert "\n" not in str(err.value)
    path.write_text("triangles:\n  - vertices_m: [[0, 0, 0], [1, 0, 0], [0, 1, 0]]\n    faces: [[0, 1, 2]]\n")
    assert len(load_scene(path).triangles[0].faces) == 1
    with pytest.raises(ParameterError):
        revised(load_scene(path), floor="maybe")
