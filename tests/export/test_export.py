from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt
import pytest
import yaml

from plan2pcd import build_map
from plan2pcd.errors import InputError, OutputError, ParameterError
from plan2pcd.export.autoware import export_autoware, read_autoware_tiles
from plan2pcd.export.nav2 import export_nav2
from plan2pcd.export.ply import export_ply
from plan2pcd.io.pcd import read_pcd
from tests.helpers import draw_walls


def test_tiles_partition_the_map(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    # np.c_ is typed Incomplete, for which numpy's stubs pick the float16-scalar overload of round.
    pts: npt.NDArray[np.float64] = np.round(  # type: ignore[assignment]
        np.c_[rng.uniform(-35, 47, 20000), rng.uniform(-12, 30, 20000), rng.uniform(0, 3, 20000)], 3
    )
    pts = np.vstack([pts, [[0.0, 0.0, 1.0], [20.0, -20.0, 1.0]]])  # points on tile borders
    pts = pts.astype(np.float32).astype(np.float64)
    rep = export_autoware(pts, tmp_path / "aw", tile_size_m=20)
    meta, tiles = read_autoware_tiles(tmp_path / "aw")
    assert meta["x_resolution"] == meta["y_resolution"] == 20.0
    files = {p.name for p in (tmp_path / "aw" / "pointcloud_map.pcd").glob("*.pcd")}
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
        header = (tmp_path / "aw" / "pointcloud_map.pcd" / name).read_bytes()[:200]
        assert b"FIELDS x y z\n" in header  # identical fields in every tile
    assert total == len(pts)
    union = np.concatenate(list(tiles.values()))
    np.testing.assert_array_equal(np.unique(union, axis=0), np.unique(pts, axis=0))
    assert (tmp_path / "aw" / "map_projector_info.yaml").read_text() == "projector_type: Local\n"


def test_single_map_and_downsampled(tmp_path: Path) -> None:
    pts = np.random.default_rng(1).uniform(0, 10, (5000, 3))
    export_autoware(pts, tmp_path / "aw", tile_size_m=None, downsample_m=1.0)
    assert {p.name for p in (tmp_path / "aw").iterdir()} == {
        "pointcloud_map.pcd",
        "map_projector_info.yaml",
        "pointcloud_map_downsampled.pcd",
    }  # one map: a file, no metadata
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
    with pytest.raises(OutputError, match=r"holds keep\.txt"):  # --force replaces its own output, nothing else
        export_autoware(pts, tmp_path / "b", force=True)
    assert (tmp_path / "b" / "keep.txt").read_text() == "x"
    (tmp_path / "b" / "keep.txt").unlink()
    export_autoware(pts, tmp_path / "b", tile_size_m=None)
    export_autoware(pts, tmp_path / "b", force=True)  # tiles where one file was: all its own, replaced
    assert (tmp_path / "b" / "pointcloud_map.pcd").is_dir()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary folder left


def test_layout_as_autoware_launch_reads_it(tmp_path: Path) -> None:
    # Side by side in the map folder: pointcloud_map.pcd (here a folder of tiles), pointcloud_map_metadata.yaml and
    # map_projector_info.yaml; the metadata names the tiles by bare file name, and the tile folder holds only them.
    pts = np.random.default_rng(3).uniform(-20, 40, (3000, 3))
    aw = tmp_path / "aw"
    rep = export_autoware(pts, aw, tile_size_m=20, downsample_m=2.0)
    assert {p.name for p in aw.iterdir()} == {
        "pointcloud_map.pcd",
        "pointcloud_map_metadata.yaml",
        "map_projector_info.yaml",
        "pointcloud_map_downsampled.pcd",
    }
    assert (aw / "pointcloud_map_metadata.yaml").is_file() and (aw / "pointcloud_map.pcd").is_dir()
    meta = yaml.safe_load((aw / "pointcloud_map_metadata.yaml").read_text())
    listed = {k for k in meta if k not in ("x_resolution", "y_resolution")}
    assert listed and all("/" not in k and k.endswith(".pcd") for k in listed)  # bare file names
    assert all((aw / "pointcloud_map.pcd" / k).is_file() for k in listed)
    assert {p.name for p in (aw / "pointcloud_map.pcd").iterdir()} == listed  # nothing else in the tile folder
    assert listed == {t.name for t in rep.tiles}
    assert len(listed) == 9  # 60 x 60 m in tiles of 20 m


def test_read_tiles_refuses_what_the_loader_refuses(tmp_path: Path) -> None:
    def fresh(name: str) -> Path:
        export_autoware(np.random.default_rng(4).uniform(0, 30, (500, 3)), tmp_path / name, tile_size_m=20)
        return tmp_path / name

    def edit_meta(folder: Path, change: dict[str, object], drop: str | None = None) -> None:
        meta = yaml.safe_load((folder / "pointcloud_map_metadata.yaml").read_text())
        meta.pop(drop, None)
        meta.update(change)
        (folder / "pointcloud_map_metadata.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))

    aw = fresh("listed_missing")
    (aw / "pointcloud_map.pcd" / "0_0.pcd").unlink()
    with pytest.raises(InputError, match=r"lists 0_0\.pcd, which is missing"):
        read_autoware_tiles(aw)
    aw = fresh("in_subfolder")
    edit_meta(aw, {"sub/0_0.pcd": [0, 0]}, drop="0_0.pcd")
    (aw / "pointcloud_map.pcd" / "sub").mkdir()
    (aw / "pointcloud_map.pcd" / "0_0.pcd").rename(aw / "pointcloud_map.pcd" / "sub" / "0_0.pcd")
    with pytest.raises(InputError, match=r"not the name of a \.pcd file"):
        read_autoware_tiles(aw)
    aw = fresh("float_origin")
    edit_meta(aw, {"0_0.pcd": [0.5, 0]})
    with pytest.raises(InputError, match="two integers"):
        read_autoware_tiles(aw)
    aw = fresh("no_resolution")
    edit_meta(aw, {}, drop="y_resolution")
    with pytest.raises(InputError, match="y_resolution"):
        read_autoware_tiles(aw)
    aw = fresh("unlisted")
    (aw / "pointcloud_map.pcd" / "extra.pcd").write_bytes((aw / "pointcloud_map.pcd" / "0_0.pcd").read_bytes())
    with pytest.raises(InputError, match=r"extra\.pcd not listed"):
        read_autoware_tiles(aw)
    aw = fresh("old_layout")  # the metadata inside the tile folder
    (aw / "pointcloud_map_metadata.yaml").rename(aw / "pointcloud_map.pcd" / "pointcloud_map_metadata.yaml")
    with pytest.raises(InputError, match=r"no pointcloud_map_metadata\.yaml"):
        read_autoware_tiles(aw)


def test_nav2_map_matches_the_walls(tmp_path: Path) -> None:
    # A closed 6 x 4 m room with 0.2 m walls, drawn at 0.01 m/px on a sheet 1 m wider.
    rects = [(0, 0, 600, 20), (0, 380, 600, 400), (0, 20, 20, 380), (580, 20, 600, 380)]
    draw_walls(tmp_path / "room.png", (700, 500), rects)
    res = build_map(tmp_path / "room.png", tmp_path / "m.pcd", metres_per_pixel=0.01, origin_px=(0, 400), walls="fill")
    yml = export_nav2(res.recipe, tmp_path / "nav2", resolution_m=0.05)
    meta = yaml.safe_load(yml.read_text())
    assert meta["image"] == "map.pgm" and meta["resolution"] == 0.05 and meta["negate"] == 0
    img = cv2.imread(str(tmp_path / "nav2" / "map.pgm"), cv2.IMREAD_UNCHANGED)
    assert img is not None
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
    from plan2pcd.io.pcd import write_pcd

    write_pcd(tmp_path / "m.pcd", pts)
    assert main(["export", str(tmp_path / "m.pcd"), "--autoware", str(tmp_path / "aw"), "--tile-size", "2"]) == 0
    assert (tmp_path / "aw" / "pointcloud_map_metadata.yaml").is_file()
    assert (tmp_path / "aw" / "pointcloud_map.pcd").is_dir()
    assert main(["export", str(tmp_path / "m.pcd"), "--nav2", str(tmp_path / "n")]) == 1
    assert "expected the recipe" in capsys.readouterr().err


def test_bundle(tmp_path: Path) -> None:
    from plan2pcd.pipeline.bundle import build_bundle
    from plan2pcd.recipe.model import load_recipe
    from plan2pcd.sample import sample_path

    build_bundle(load_recipe(sample_path("factory_recipe.yaml")), tmp_path / "site")
    expected = [
        "README.md",
        "autoware/map_projector_info.yaml",
        "autoware/pointcloud_map_metadata.yaml",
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


def test_nav2_export_checks_the_recipe_by_the_maps_hash(tmp_path: Path) -> None:
    # A recipe beside a map that was changed after the build describes another map: a Nav2 map made from it
    # would not match the PCD, so the export refuses, as merge and update do.
    from plan2pcd.pipeline.bundle import export_map

    draw_walls(tmp_path / "room.png", (400, 300), [(0, 0, 400, 10), (0, 290, 400, 300), (0, 10, 10, 290)])
    build_map(tmp_path / "room.png", tmp_path / "m.pcd", metres_per_pixel=0.02)
    assert export_map(tmp_path / "m.pcd", nav2=tmp_path / "ok").nav2_yaml == tmp_path / "ok" / "map.yaml"
    pts = read_pcd(tmp_path / "m.pcd").points
    from plan2pcd.io.pcd import write_pcd

    write_pcd(tmp_path / "m.pcd", pts + np.array([5.0, 0.0, 0.0]), force=True)  # moved: the recipe is stale
    with pytest.raises(InputError, match="no recipe that describes it"):
        export_map(tmp_path / "m.pcd", nav2=tmp_path / "n")
    assert not (tmp_path / "n").exists()


@pytest.mark.parametrize("kind", ["autoware", "nav2", "bundle"])
def test_force_never_deletes_files_it_did_not_write(tmp_path: Path, kind: str) -> None:
    # The folder holds the map, its recipe, the drawing and notes: --force must not delete them.
    import os
    import stat

    from plan2pcd.pipeline.bundle import build_bundle, export_map

    site = tmp_path / "site"
    site.mkdir()
    draw_walls(site / "room.png", (400, 300), [(0, 0, 400, 10), (0, 290, 400, 300), (0, 10, 10, 290)])
    res = build_map(site / "room.png", site / "map.pcd", metres_per_pixel=0.02)
    (site / "notes.txt").write_text("keep me")
    before = {p: p.read_bytes() for p in site.iterdir()}

    def run(folder: Path) -> None:
        if kind == "bundle":
            build_bundle(res.recipe, folder, force=True)
        else:
            export_map(site / "map.pcd", **{kind: folder}, force=True)  # type: ignore[arg-type]

    with pytest.raises(OutputError, match="which this command does not write"):
        run(site)
    assert {p: p.read_bytes() for p in site.iterdir()} == before
    # Into a new folder: readable by others as the umask allows (not 0700), and again over its own output.
    out = tmp_path / "out"
    old = os.umask(0o022)
    try:
        run(out)
        run(out)
    finally:
        os.umask(old)
    assert stat.S_IMODE(out.stat().st_mode) == 0o755
    assert all(stat.S_IMODE(p.stat().st_mode) & 0o044 == 0o044 for p in out.rglob("*"))


def test_an_export_that_cannot_write_one_target_writes_none(tmp_path: Path) -> None:
    from plan2pcd.pipeline.bundle import export_map

    draw_walls(tmp_path / "room.png", (400, 300), [(0, 0, 400, 10), (0, 290, 400, 300), (0, 10, 10, 290)])
    build_map(tmp_path / "room.png", tmp_path / "m.pcd", metres_per_pixel=0.02)
    (tmp_path / "taken").write_text("a file where the Nav2 folder should go")
    with pytest.raises(OutputError, match="got a file"):
        export_map(tmp_path / "m.pcd", autoware=tmp_path / "aw", nav2=tmp_path / "taken")
    assert not (tmp_path / "aw").exists()
