"""Reading Gazebo worlds: poses composed down the tree, Collada units, up axis and node transforms, SDF scale;
bad input as one error line; the warehouse world of ``../shared/data`` (skipped when it is absent)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from plan2pcd.errors import InputError
from plan2pcd.io.gazebo import read_gazebo_world, read_mesh_file

pytest.importorskip("trimesh")
pytest.importorskip("collada")


def collada(unit_m: float, up: str, corners: list[tuple[float, float, float]], translate: tuple[float, ...]) -> str:
    """A Collada file with one triangle (``corners``, in file units) under a node moved by ``translate``."""
    pos = " ".join(f"{c:g}" for p in corners for c in p)
    return f"""<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit meter="{unit_m}"/><up_axis>{up}</up_axis></asset>
  <library_geometries><geometry id="g"><mesh>
    <source id="p"><float_array id="pa" count="9">{pos}</float_array>
      <technique_common><accessor source="#pa" count="3" stride="3">
        <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
      </accessor></technique_common></source>
    <vertices id="v"><input semantic="POSITION" source="#p"/></vertices>
    <triangles count="1"><input semantic="VERTEX" source="#v" offset="0"/><p>0 1 2</p></triangles>
  </mesh></geometry></library_geometries>
  <library_visual_scenes><visual_scene id="s">
    <node id="n"><translate>{" ".join(f"{t:g}" for t in translate)}</translate><instance_geometry url="#g"/></node>
  </visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>
"""


# A triangle in centimetres, y up: corners (0,0,0), (100,0,0), (0,100,0) under a node at z = -200 cm. In metres,
# z up ((x, y, z) -> (x, -z, y)): (0,2,0), (1,2,0), (0,2,1).
TRI_M = np.array([[0.0, 2.0, 0.0], [1.0, 2.0, 0.0], [0.0, 2.0, 1.0]])
MODEL_SDF = """<?xml version="1.0"?>
<sdf version="1.6"><model name="tri"><link name="link"><pose>0 0 0.5 0 0 0</pose>
  <visual name="visual"><geometry><mesh><uri>model://tri/meshes/tri.dae</uri><scale>2 1 1</scale></mesh></geometry>
  </visual>
  <collision name="collision"><geometry><mesh><uri>meshes/tri.dae</uri></mesh></geometry></collision>
</link></model></sdf>
"""
WORLD = """<?xml version="1.0"?>
<sdf version="1.6"><world name="tiny">
  <include><uri>model://tri</uri><name>a</name><pose>10 0 0 0 0 1.5707963267948966</pose></include>
  <model name="b"><include><uri>model://tri</uri></include><pose frame="">0 -5 0 0 0 0</pose></model>
  <model name="slab"><pose>1 1 -0.05 0 0 0</pose><link name="l">
    <visual name="v"><geometry><box><size>2 4 0.1</size></box></geometry></visual></link></model>
  <model name="ground_plane"><link name="l"><visual name="v"><geometry><plane><normal>0 0 1</normal></plane>
    </geometry></visual></link></model>
  <light name="sun" type="directional"/>
</world></sdf>
"""


def make_world(tmp_path: Path) -> Path:
    """worlds/tiny.world beside models/tri (model.config, model.sdf, meshes/tri.dae): the usual layout."""
    model = tmp_path / "models" / "tri"
    (model / "meshes").mkdir(parents=True)
    (model / "meshes" / "tri.dae").write_text(collada(0.01, "Y_UP", [(0, 0, 0), (100, 0, 0), (0, 100, 0)],
                                                      (0, 0, -200)))  # fmt: skip
    (model / "model.config").write_text('<?xml version="1.0"?><model><name>tri</name>'
                                        '<sdf version="1.6">model.sdf</sdf></model>')  # fmt: skip
    (model / "model.sdf").write_text(MODEL_SDF)
    (tmp_path / "worlds").mkdir()
    world = tmp_path / "worlds" / "tiny.world"
    world.write_text(WORLD)
    return world


@pytest.mark.parametrize(
    ("unit_m", "up", "corners", "translate", "expected"),
    [
        (0.01, "Y_UP", [(0, 0, 0), (100, 0, 0), (0, 100, 0)], (0, 0, -200), TRI_M),
        (1.0, "Z_UP", [(0, 0, 0), (1, 0, 0), (0, 0, 1)], (0, 2, 0), TRI_M),
        (0.001, "Z_UP", [(0, 0, 0), (1000, 0, 0), (0, 0, 1000)], (0, 2000, 0), TRI_M),
    ],
)
def test_collada_units_up_axis_and_node_transforms(
    tmp_path: Path, unit_m: float, up: str, corners: list[tuple[float, float, float]], translate: tuple[float, ...],
    expected: np.ndarray,
) -> None:  # fmt: skip
    path = tmp_path / "m.dae"
    path.write_text(collada(unit_m, up, corners, translate))
    v, f = read_mesh_file(path)
    np.testing.assert_allclose(v[f[0]], expected, atol=1e-9)


def test_world_models_land_at_their_poses_in_metres(tmp_path: Path) -> None:
    world = read_gazebo_world(make_world(tmp_path))
    assert world.name == "tiny"
    assert [m.name for m in world.models] == ["a", "b", "slab", "ground_plane"]
    a, b, slab, ground = world.models
    assert a.uri == b.uri == "model://tri"
    # a: the mesh scaled by 2 along its x, lifted 0.5 m by its link, turned 90 degrees and moved to x = 10.
    scaled = TRI_M * (2, 1, 1) + (0, 0, 0.5)
    turned = np.stack([10 - scaled[:, 1], scaled[:, 0], scaled[:, 2]], axis=1)
    np.testing.assert_allclose(a.vertices_m[a.faces[0]], turned, atol=1e-9)
    # b: the wrapping model's pose moves the included model.
    np.testing.assert_allclose(b.vertices_m[b.faces[0]], scaled + np.array([0, -5, 0]), atol=1e-9)
    np.testing.assert_allclose(slab.bounds_m, np.array([[0, -1, -0.1], [2, 3, 0]]), atol=1e-9)
    assert len(ground.faces) == 0 and ground.skipped == ("plane in ground_plane/l/v",)


def test_collision_geometry_is_read_instead_of_visual(tmp_path: Path) -> None:
    world = read_gazebo_world(make_world(tmp_path), geometry="collision")
    b = world.models[1]  # the collision mesh has no scale; its URI is relative to model.sdf
    np.testing.assert_allclose(b.vertices_m[b.faces[0]], TRI_M + np.array([0, -5, 0.5]), atol=1e-9)
    assert len(world.models[2].faces) == 0  # the slab has no collision shape


def test_model_paths_are_searched(tmp_path: Path) -> None:
    world_path = make_world(tmp_path)
    moved = tmp_path / "elsewhere"
    (tmp_path / "models").rename(moved)
    with pytest.raises(InputError, match="model 'tri' not found in the model paths"):
        read_gazebo_world(world_path)
    assert len(read_gazebo_world(world_path, model_paths=[moved]).models) == 4


@pytest.mark.parametrize(
    ("break_it", "message"),
    [
        (lambda root: (root / "worlds" / "tiny.world").write_text("this is not XML <"), "not XML"),
        (lambda root: (root / "worlds" / "tiny.world").write_text("<world/>"), "with an <sdf> root element"),
        (lambda root: (root / "models" / "tri" / "meshes" / "tri.dae").unlink(), "does not exist"),
        (lambda root: (root / "models" / "tri" / "meshes" / "tri.dae").write_text("<COLLADA>"), "not XML"),
        (lambda root: (root / "models" / "tri" / "model.sdf").write_text("<sdf>"), "not XML"),
        (lambda root: (root / "worlds" / "tiny.world").write_text(WORLD.replace("10 0 0 0 0", "10 0 zero 0 0")),
         "expected 6 numbers in <pose>"),
    ],
)
def test_bad_input_is_one_error_line(tmp_path: Path, break_it: object, message: str) -> None:
    world = make_world(tmp_path)
    assert callable(break_it)
    break_it(tmp_path)
    with pytest.raises(InputError, match=message) as err:
        read_gazebo_world(world)
    assert "\n" not in str(err.value)


def test_missing_world_and_mesh_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found"):
        read_gazebo_world(tmp_path / "none.world")
    with pytest.raises(InputError, match="mesh not found"):
        read_mesh_file(tmp_path / "none.dae")


def test_the_warehouse_world(shared_data: Path) -> None:
    """The AWS small warehouse: every model read, in metres; its walls fill the extent of its Nav2 map."""
    import yaml

    root = shared_data / "warehouse_aws"
    if not root.is_dir():
        pytest.skip(f"{root} not found")
    world = read_gazebo_world(root / "worlds" / "no_roof_small_warehouse.world")
    assert len(world.models) == 25
    assert all(len(m.faces) > 0 for m in world.models)
    walls = next(m for m in world.models if "WallB" in m.name)
    (x0, y0, z0), (x1, y1, z1) = walls.bounds_m
    assert z0 == pytest.approx(0.0, abs=0.01) and z1 == pytest.approx(9.02, abs=0.05)  # centimetres became metres
    doc = yaml.safe_load((root / "maps" / "005" / "map.yaml").read_text())
    from PIL import Image

    w_px, h_px = Image.open(root / "maps" / "005" / doc["image"]).size
    ox, oy, _ = doc["origin"]
    res = doc["resolution"]
    # The map's image spans the walls with a margin of a few cells: every edge within 0.35 m.
    np.testing.assert_allclose([x0, y0, x1, y1], [ox, oy, ox + w_px * res, oy + h_px * res], atol=0.35)
    shelves = [m for m in world.models if "Shelf" in m.name]
    assert len(shelves) == 7 and all(m.bounds_m[1, 2] < 7.0 for m in shelves)
    with_roof = read_gazebo_world(root / "worlds" / "small_warehouse.world")
    assert len(with_roof.models) == 26 and any("Roof" in m.name for m in with_roof.models)
    assert math.isfinite(float(with_roof.models[0].bounds_m.sum()))
