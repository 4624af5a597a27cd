from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from plan2pcd import build_map
from plan2pcd.errors import OutputError, ParameterError
from plan2pcd.export import export_autoware, export_nav2, export_ply, read_autoware_tiles
from plan2pcd.pcd import read_pcd

from .helpers import draw_walls


def test_tiles_partition_the_map(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    pts = np.round(np.c_[rng.uniform(-35, 47, 20000), rng.uniform(-12, 30, 20000), rng.uniform(0, 3, 20000)], 3)
    pts = np.vstack([pts, [[0.0, 0.0, 1.0], [20.0, -20.0, 1.0]]])  # points on tile borders
    pts = pts.astype(np.float32).astype(np.float64)
    rep = export_autoware(pts, tmp_path / "aw", tile_size_m=20)
    meta, tiles = read_autoware_tiles(tmp_path / "aw")
    assert meta["x_resolution"] == meta["y_resolution"] == 20.0
    files = {p.name for p in (tmp_path / "aw" / "pointcloud_map").glob("*.pcd")}
    assert files == set(tiles) == {t.name for t in rep.tiles}  # the metadata lists exactly the files present
    total = 0
    for name, tp in tiles.items():
        x0, y0 = meta[name]
        assert x0 % 20 == 0 and y0 % 20 == 0
        assert (
            (tp[:, 0] >= x0).all()
            and (tp[:, 0] < x0 + 20).all()
            and (tp[:, 1] >= y0).all()
            and (tp[:, 1] < y0 + 20).all()
        )
        total += len(tp)
        header = (tmp_path / "aw" / "pointcloud_map" / name).read_bytes()[:200]
        assert b"FIELDS x y z\n" in header  # identical fields in every tile
    assert total == len(pts)
    union = np.concatenate(list(tiles.values()))
    np.testing.assert_array_equal(np.unique(union, axis=0), np.unique(pts, axis=0))
    assert (tmp_path / "aw" / "map_projector_info.yaml").read_text() == "projector_type: Local\n"


def test_single_map_and_downsampled(tmp_path: Path) -> None:
    pts = np.random.default_rng(1).uniform(0, 10, (5000, 3))
    export_autoware(pts, tmp_path / "aw", tile_size_m=None, downsample_m=1.0)
    single = read_pcd(tmp_path / "aw" / "pointcloud_map.pcd").points
    np.testing.assert_allclose(single, pts.astype(np.float32))
    assert len(read_pcd(tmp_path / "aw" / "pointcloud_map_downsampled.pcd").points) <= 1000


def test_bad_tiles_and_existing_folder(tmp_path: Path) -> None:
    pts = np.zeros((10, 3))
    with pytest.raises(ParameterError, match="positive"):
        export_autoware(pts, tmp_path / "a", tile_size_m=0)
    with pytest.raises(ParameterError, match="whole number of metres"):
        export_autoware(pts, tmp_path / "a", tile_size_m=12.5)
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "keep.txt").write_text("x")
    with pytest.raises(OutputError, match="use --force"):
        export_autoware(pts, tmp_path / "b")
    assert (tmp_path / "b" / "keep.txt").read_text() == "x"
    export_autoware(pts, tmp_path / "b", force=True)
    assert not (tmp_path / "b" / "keep.txt").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary folder left


def test_nav2_map_matches_the_walls(tmp_path: Path) -> None:
    # A closed 6 x 4 m room with 0.2 m walls, drawn at 0.01 m/px on a sheet 1 m wider.
    rects = [(0, 0, 600, 20), (0, 380, 600, 400), (0, 20, 20, 380), (580, 20, 600, 380)]
    draw_walls(tmp_path / "room.png", (700, 500), rects)
    res = build_map(tmp_path / "room.png", tmp_path / "m.pcd", metres_per_pixel=0.01, origin_px=(0, 400))
    yml = export_nav2(res.recipe, tmp_path / "nav2", resolution_m=0.05)
    meta = yaml.safe_load(yml.read_text())
    assert meta["image"] == "map.pgm" and meta["resolution"] == 0.05 and meta["negate"] == 0
    img = cv2.imread(str(tmp_path / "nav2" / "map.pgm"), cv2.IMREAD_UNCHANGED)
    ox, oy = meta["origin"][:2]
    h = img.shape[0]

    def at(x: float, y: float) -> int:  # the cell holding map point (x, y), Nav2's convention
        return int(img[h - 1 - int((y - oy) / 0.05), int((x - ox) / 0.05)])

    assert at(3.0, 0.1) == 0 and at(0.1, 2.0) == 0 and at(5.9, 3.9) == 0  # walls (the map's wall points)
    assert at(3.0, 2.0) == 254  # the room is free
    assert at(6.5, 2.0) == 205  # outside: unknown
    wall = res.points[res.points[:, 2] == 0]
    occupied = [at(x, y) == 0 for x, y in wall[:, :2]]
    assert np.mean(occupied) > 0.99  # the PCD map's walls fall on occupied cells: one frame


def test_ply_and_export_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from plan2pcd.cli import main

    pts = np.random.default_rng(2).uniform(0, 5, (100, 3)).astype(np.float32).astype(np.float64)
    export_ply(pts, tmp_path / "m.ply")
    o3d = pytest.importorskip("open3d")
    np.testing.assert_allclose(np.asarray(o3d.io.read_point_cloud(str(tmp_path / "m.ply")).points), pts, atol=1e-6)
    from plan2pcd.pcd import write_pcd

    write_pcd(tmp_path / "m.pcd", pts)
    assert main(["export", str(tmp_path / "m.pcd"), "--autoware", str(tmp_path / "aw"), "--tile-size", "2"]) == 0
    assert (tmp_path / "aw" / "pointcloud_map" / "pointcloud_map_metadata.yaml").is_file()
    assert main(["export", str(tmp_path / "m.pcd"), "--nav2", str(tmp_path / "n")]) == 1
    assert "expected the recipe" in capsys.readouterr().err


def test_bundle(tmp_path: Path) -> None:
    from plan2pcd.export import build_bundle
    from plan2pcd.recipe import load_recipe
    from plan2pcd.sample import sample_path

    build_bundle(load_recipe(sample_path("factory_recipe.yaml")), tmp_path / "site")
    expected = [
        "README.md",
        "autoware/map_projector_info.yaml",
        "autoware/pointcloud_map/pointcloud_map_metadata.yaml",
        "nav2/map.pgm",
        "nav2/map.yaml",
        "plan2pcd/map.pcd",
        "plan2pcd/map.yaml",
        "plan2pcd/preview.png",
    ]
    for p in expected:
        assert (tmp_path / "site" / p).is_file(), p
    _, tiles = read_autoware_tiles(tmp_path / "site" / "autoware")
    assert sum(len(t) for t in tiles.values()) == len(read_pcd(tmp_path / "site" / "plan2pcd" / "map.pcd").points)
    again = load_recipe(tmp_path / "site" / "plan2pcd" / "map.yaml")
    assert Path(again.drawing).is_file()
