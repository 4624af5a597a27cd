"""ROS occupancy maps (map_server YAML + image) as drawings: frame, tri-state cells, Nav2 round trip."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt
import pytest
import yaml

from plan2pcd import BuildResult, build_map
from plan2pcd.errors import DrawingError, InputError, OccupancyGridImageError, ParameterError
from plan2pcd.io.occupancy import occupancy_cells, read_occupancy_yaml
from plan2pcd.pipeline.bundle import export_map
from plan2pcd.recipe.model import load_recipe
from tests.conftest import SHARED_DATA

RES, ORIGIN = 0.1, (1.5, -2.0)


def _grid() -> npt.NDArray[np.uint8]:
    """40 x 30 cells: unknown (205) around a free room (254) walled by occupied cells (0)."""
    img = np.full((30, 40), 205, dtype=np.uint8)
    img[5:25, 5:35] = 0
    img[6:24, 6:34] = 254
    return img


def _write(folder: Path, img: npt.NDArray[np.uint8], **meta: object) -> Path:
    cv2.imwrite(str(folder / "grid.pgm"), img)
    data = {"image": "grid.pgm", "resolution": RES, "origin": [ORIGIN[0], ORIGIN[1], 0.0], "negate": 0,
            "occupied_thresh": 0.65, "free_thresh": 0.196, **meta}  # fmt: skip
    path = folder / "grid.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _cell_centres(mask: npt.NDArray[np.bool_]) -> set[tuple[float, float]]:
    """Map (x, y) of the centres of a mask's cells: origin + resolution * (index + 0.5), rows from the bottom."""
    h = mask.shape[0]
    rows, cols = np.nonzero(mask)
    return {(round(ORIGIN[0] + RES * (c + 0.5), 4), round(ORIGIN[1] + RES * (h - 1 - r + 0.5), 4))
            for r, c in zip(rows, cols, strict=True)}  # fmt: skip


def test_wall_points_at_the_occupied_cells(tmp_path: Path) -> None:
    img = _grid()
    res = build_map(_write(tmp_path, img), gap_m=RES, height_m=1.0, walls="fill")
    xy = {(round(float(x), 4), round(float(y), 4)) for x, y in res.wall_points_xy}
    assert xy == _cell_centres(img == 0)
    assert res.report.figures["source"]["unknown_cells"] == int((img == 205).sum())


def test_floor_only_over_known_free_cells(tmp_path: Path) -> None:
    img = _grid()
    img[10:14, 10:14] = 205  # an unknown patch inside the room: no floor there
    res = build_map(_write(tmp_path, img), gap_m=RES, height_m=1.0, floor=True, walls="fill")
    floor = res.points[res.points[:, 2] == 0.0]
    walls = _cell_centres(img == 0)
    xy = {(round(float(x), 4), round(float(y), 4)) for x, y, _ in floor} - walls
    assert xy == _cell_centres(img == 254)


def test_negate_and_raw_modes(tmp_path: Path) -> None:
    img = _grid()
    plain = build_map(_write(tmp_path, img), gap_m=RES).wall_points_xy
    neg = build_map(_write(tmp_path, (255 - img).astype(np.uint8), negate=1), gap_m=RES).wall_points_xy
    np.testing.assert_array_equal(np.unique(plain, axis=0), np.unique(neg, axis=0))
    raw = np.where(img == 0, 100, np.where(img == 254, 0, 255)).astype(np.uint8)
    meta = read_occupancy_yaml(_write(tmp_path, raw, mode="raw"))
    occ, free = occupancy_cells(raw, meta)
    np.testing.assert_array_equal(occ > 0, img == 0)
    np.testing.assert_array_equal(free > 0, img == 254)


def test_nav2_export_keeps_unknown_unknown(tmp_path: Path) -> None:
    img = _grid()
    res = build_map(_write(tmp_path, img), tmp_path / "map.pcd", gap_m=RES)
    assert res.map_path is not None
    export_map(res.map_path, nav2=tmp_path / "nav2", nav2_resolution_m=RES)
    meta = yaml.safe_load((tmp_path / "nav2" / "map.yaml").read_text())
    out = np.asarray(cv2.imread(str(tmp_path / "nav2" / "map.pgm"), cv2.IMREAD_UNCHANGED))
    assert meta["origin"][:2] == pytest.approx(list(ORIGIN))  # the robot's frame, cell for cell
    assert out.shape == img.shape
    np.testing.assert_array_equal(out == 0, img == 0)
    np.testing.assert_array_equal(out == 205, img == 205)
    np.testing.assert_array_equal(out == 254, img == 254)


def test_recipe_rebuilds_and_refuses_a_changed_image(tmp_path: Path) -> None:
    path = _write(tmp_path, _grid())
    res = build_map(path, tmp_path / "map.pcd", gap_m=RES)
    assert res.recipe_path is not None
    rebuilt = build_map(load_recipe(res.recipe_path), tmp_path / "again.pcd")
    assert (tmp_path / "again.pcd").read_bytes() == (tmp_path / "map.pcd").read_bytes()
    assert rebuilt.report.map_sha256 == res.report.map_sha256
    img = _grid()
    img[15, 15] = 0
    cv2.imwrite(str(tmp_path / "grid.pgm"), img)  # the image changes, the YAML does not
    with pytest.raises(InputError, match="has changed since the recipe was written"):
        build_map(load_recipe(res.recipe_path), tmp_path / "third.pcd")


@pytest.mark.parametrize(
    ("meta", "message"),
    [
        ({"image": "missing.pgm"}, "the map image .* is missing"),
        ({"origin": [0.0, 0.0, 0.5]}, "origin yaw of 0"),
        ({"origin": [0.0, 0.0]}, r"origin as \[x, y, yaw\]"),
        ({"free_thresh": 0.7}, "free_thresh < occupied_thresh"),
        ({"resolution": -0.05}, "resolution of metres per cell"),
        ({"mode": "fancy"}, "mode to be one of trinary, scale, raw"),
        ({"negate": 3}, "negate to be 0 or 1"),
    ],
)
def test_bad_map_yaml(tmp_path: Path, meta: dict[str, object], message: str) -> None:
    with pytest.raises(InputError, match=message):
        build_map(_write(tmp_path, _grid(), **meta), gap_m=RES)


def test_scale_options_refused_and_empty_map(tmp_path: Path) -> None:
    path = _write(tmp_path, _grid())
    with pytest.raises(ParameterError, match="is the drawing itself"):
        build_map(path, tmp_path / "grid.pcd", gap_m=RES, force=True)  # its recipe would be grid.yaml
    assert yaml.safe_load(path.read_text())["image"] == "grid.pgm"
    with pytest.raises(ValueError, match="map YAML drawing takes no scale"):
        build_map(path, metres_per_pixel=0.05)
    with pytest.raises(DrawingError, match="no occupied cells"):
        build_map(_write(tmp_path, np.full((10, 10), 254, dtype=np.uint8)), gap_m=RES)


@pytest.mark.skipif(not (SHARED_DATA / "warehouse_aws").is_dir(), reason="shared data absent")
def test_real_warehouse_map_in_its_frame() -> None:
    res = build_map(SHARED_DATA / "warehouse_aws" / "maps" / "005" / "map.yaml", gap_m=0.2)
    lo, hi = res.wall_points_xy.min(axis=0), res.wall_points_xy.max(axis=0)
    # map_server's frame: origin (-7, -10.5) is the lower-left corner of the 286 x 423 cell image
    assert lo[0] >= -7.0 and lo[1] >= -10.5
    assert hi[0] <= -7.0 + 286 * 0.05 and hi[1] <= -10.5 + 423 * 0.05
    assert lo[0] < -6.5 and lo[1] < -10.0  # the walls reach the image's edges
    assert res.report.figures["source"]["occupied_cells"] > 3000


def test_the_image_alone_is_refused_naming_its_yaml(tmp_path: Path) -> None:
    """map_saver's pair (map.pgm and a map.yaml naming it): the image given alone as a drawing is refused (Otsu
    would make its unknown cells wall), and the line names the YAML that reads it as a map."""
    cv2.imwrite(str(tmp_path / "map.pgm"), _grid())
    (tmp_path / "map.yaml").write_text(yaml.safe_dump({"image": "map.pgm", "resolution": RES,
                                                      "origin": [*ORIGIN, 0.0]}))  # fmt: skip
    (tmp_path / "other.yaml").write_text("image: elsewhere.pgm\nresolution: 0.05\n")
    with pytest.raises(OccupancyGridImageError, match=r"^the drawing looks like a ROS occupancy grid .*"
                                                      r"\(\S*map\.yaml names this image: plan2pcd build "
                                                      r"\S*map\.yaml\)$"):  # fmt: skip
        build_map(tmp_path / "map.pgm", metres_per_pixel=RES, gap_m=0.2, walls="fill")
    (tmp_path / "map.yaml").unlink()
    with pytest.raises(OccupancyGridImageError, match=r"or give --threshold 100 \(pixels darker than 100 are "
                                                      r"walls\)$"):  # fmt: skip
        build_map(tmp_path / "map.pgm", metres_per_pixel=RES, gap_m=0.2, walls="fill")


def test_survey_walls_at_the_occupied_cells_centres(tmp_path: Path) -> None:
    """A beam ends in an occupied cell: the surface lies at the cells' centres on average, where the faces map
    puts its points too, and the survey's hits on the model's faces move there (half a cell into the wall);
    the same grid read as a drawing keeps its hits on the ink's edge."""
    pytest.importorskip("open3d")
    img = np.full((60, 80), 205, dtype=np.uint8)
    img[5:55, 5:75] = 0
    img[6:54, 6:74] = 254  # a 6.8 x 4.8 m room inside walls one cell thick
    res = build_map(_write(tmp_path, img), gap_m=0.2, height_m=2.0, walls="survey")
    pts = res.points[res.points[:, 2] > 0.3]
    west = pts[(pts[:, 0] < ORIGIN[0] + 1.0) & (np.abs(pts[:, 1] - (ORIGIN[1] + 3.0)) < 1.5)]
    north = pts[(pts[:, 1] > ORIGIN[1] + 5.0) & (np.abs(pts[:, 0] - (ORIGIN[0] + 4.0)) < 2.5)]
    assert len(west) > 20 and len(north) > 20
    np.testing.assert_allclose(west[:, 0], ORIGIN[0] + RES * 5.5, atol=1e-5)  # the centre of column 5
    np.testing.assert_allclose(north[:, 1], ORIGIN[1] + RES * (60 - 1 - 5 + 0.5), atol=1e-5)  # of row 5
    cv2.imwrite(str(tmp_path / "room.png"), img)
    drawn = build_map(tmp_path / "room.png", metres_per_pixel=RES, origin_px=(-ORIGIN[0] / RES, 60 + ORIGIN[1] / RES),
                      threshold=100, gap_m=0.2, height_m=2.0, walls="survey").points  # fmt: skip
    drawn = drawn[drawn[:, 2] > 0.3]
    west = drawn[(drawn[:, 0] < ORIGIN[0] + 1.0) & (np.abs(drawn[:, 1] - (ORIGIN[1] + 3.0)) < 1.5)]
    np.testing.assert_allclose(west[:, 0], ORIGIN[0] + RES * 6.0, atol=1e-5)  # the ink's inner edge


def test_occupied_cells_inside_stand_at_their_class_height(tmp_path: Path) -> None:
    img = _grid()
    img[12:15, 15:18] = 0  # a 3 x 3 cell stack in the room, 0.6 m from the nearest wall
    path = _write(tmp_path, img)
    stack = _cell_centres(np.pad(np.ones((3, 3), bool), ((12, 15), (15, 22))))
    ring = _cell_centres(img == 0) - stack

    def tops(res: BuildResult) -> tuple[float, float]:
        pts = res.points
        xy = [(round(float(x), 4), round(float(y), 4)) for x, y in pts[:, :2]]
        on_stack = np.array([p in stack for p in xy])
        on_ring = np.array([p in ring for p in xy])
        assert on_stack.any() and on_ring.any() and (on_stack | on_ring).all()
        return float(pts[on_stack, 2].max()), float(pts[on_ring, 2].max())

    kw: dict[str, Any] = {"gap_m": RES, "height_m": 3.0, "machine_height_m": 1.0, "walls": "fill"}
    assert tops(build_map(path, **kw)) == pytest.approx((3.0, 3.0))  # by default every occupied cell is wall
    res = build_map(path, occupied_inside="machines", envelope_m=0.15, **kw)
    assert tops(res) == pytest.approx((1.0, 3.0), abs=1e-6)
    assert res.report.figures["source"]["outer_wall_cells"] == len(ring)
    assert res.report.figures["source"]["inside_cells"] == 9
    classes = res.report.figures["classes"]
    assert classes["wall"]["pixels"] == len(ring) and classes["machine"]["pixels"] == 9
    assert classes["machine"]["z_m"] == [[0.0, 1.0]]
    furniture = build_map(path, occupied_inside="furniture", envelope_m=0.15, **kw)
    assert tops(furniture) == pytest.approx((0.8, 3.0), abs=1e-6)  # the furniture height's default
    with pytest.raises(ParameterError, match="--occupied-inside machines goes with an occupancy map"):
        build_map(tmp_path / "grid.pgm", metres_per_pixel=RES, occupied_inside="machines")
    for walls in ("faces", "survey"):  # the faces' and the survey's model take the classes' heights too
        kw["walls"] = walls
        built = build_map(path, occupied_inside="machines", envelope_m=0.15, survey_accept_partial=True, **kw)
        pts = built.points
        on = (np.abs(pts[:, 0] - (ORIGIN[0] + 1.65)) < 0.2) & (np.abs(pts[:, 1] - (ORIGIN[1] + 1.65)) < 0.2)
        assert on.sum() > 10 and pts[on, 2].max() <= 1.0 + 1e-6 and pts[:, 2].max() > 1.5, walls
        assert built.report.figures["classes"]["machine"]["points"] > 10
