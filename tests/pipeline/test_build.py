from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest

from plan2pcd import BuildRecipe, build_map, load_recipe
from plan2pcd.drawing.cleanup import outline
from plan2pcd.errors import OutputError, ParameterError
from plan2pcd.pipeline.build import BuildResult
from plan2pcd.recipe.model import ScalePair
from tests.helpers import distance_to_rect_faces, distance_to_rects, draw_walls, max_gap_along, rects_px_to_m

MPP = 0.01
SIZE = (1000, 800)
WALLS_PX = [
    (100, 100, 900, 110),  # north wall, 8 m long, 0.1 m thick
    (100, 110, 110, 700),  # west wall
    (110, 400, 400, 410),  # corridor wall, west part
    (490, 400, 900, 410),  # corridor wall, east part: a 0.9 m door from u=400 to 490
    (600, 600, 630, 630),  # a pillar
]
WALLS_M = rects_px_to_m(WALLS_PX, MPP, SIZE[1])


@pytest.fixture
def plan(tmp_path: Path) -> Path:
    path = tmp_path / "plan.png"
    draw_walls(path, SIZE, WALLS_PX)
    return path


@pytest.mark.parametrize("walls", ["fill", "outline"])
@pytest.mark.parametrize("gap", [0.05, 0.2, 0.4])
def test_every_point_lies_on_a_wall(plan: Path, walls: str, gap: float) -> None:
    res = build_map(plan, metres_per_pixel=MPP, gap_m=gap, walls=walls)
    xy = res.wall_points_xy
    d = distance_to_rects(xy, WALLS_M) if walls == "fill" else distance_to_rect_faces(xy, WALLS_M)
    assert d.max() <= gap / 2 + MPP + 1e-9
    # ... and every wall is covered: no wall pixel farther than a gap from a point.
    grey = cv2.imread(str(plan), cv2.IMREAD_GRAYSCALE)
    assert grey is not None
    mask = (grey < 128).astype(np.uint8)
    surface = outline(mask) if walls == "outline" else mask
    ink = np.argwhere(surface)[:, ::-1] + 0.5
    # numpy's stubs type an integer array plus a float as floating[Any]; the result is float64.
    ink_xy = res.pixel_to_map.apply(ink)  # type: ignore[arg-type]
    from scipy.spatial import cKDTree

    assert cKDTree(xy).query(ink_xy)[0].max() <= gap


@pytest.mark.parametrize("walls", ["fill", "outline"])
@pytest.mark.parametrize("gap", [0.05, 0.13, 0.2, 0.4])
def test_no_gap_along_a_wall_exceeds_the_gap(plan: Path, walls: str, gap: float) -> None:
    res = build_map(plan, metres_per_pixel=MPP, gap_m=gap, walls=walls)
    xy = res.wall_points_xy
    if walls == "fill":  # along the centre lines of the north and west walls, over their thickness
        band = 0.05 + gap / 2 + MPP
        lines = [((1.0, 6.95), (9.0, 6.95)), ((1.05, 1.0), (1.05, 6.9))]
    else:  # along the faces the LiDAR sees, away from the corners where a face turns
        band = gap / 2 + MPP
        lines = [((1.15, 6.9), (8.95, 6.9)), ((1.1, 1.05), (1.1, 3.85)), ((1.1, 4.05), (1.1, 6.85))]
    for p, q in lines:
        assert max_gap_along(xy, p, q, band) <= 1.05 * gap, (p, q)


def test_door_openings_stay_open(plan: Path) -> None:
    for gap in (0.05, 0.2, 0.4):
        res = build_map(plan, metres_per_pixel=MPP, gap_m=gap)
        xy = res.wall_points_xy
        margin = gap / 2 + MPP
        in_door = (xy[:, 0] > 4.0 + margin) & (xy[:, 0] < 4.9 - margin) & (np.abs(xy[:, 1] - 3.95) < 0.5)
        assert not in_door.any(), gap


def test_heights_and_counts(plan: Path) -> None:
    res = build_map(plan, metres_per_pixel=MPP, gap_m=0.2, height_m=2.0, z_min_m=0.2, walls="fill")
    z = np.unique(res.points[:, 2].round(4))
    np.testing.assert_allclose(z, np.arange(0.2, 2.0 + 1e-9, 0.2), atol=1e-6)
    assert len(res.points) == len(res.wall_points_xy) * len(z)
    res2 = build_map(plan, metres_per_pixel=MPP, gap_m=0.2, height_m=3.0, z_gap_m=0.5, walls="fill")
    np.testing.assert_allclose(np.unique(res2.points[:, 2].round(4)), [0, 0.5, 1, 1.5, 2, 2.5, 3])


def test_counts_from_the_geometry(tmp_path: Path) -> None:
    # One straight wall 10 m long and 0.1 m thick, inside one row of 0.2 m cells: 50 cells, 0.2 m apart, need no
    # upsampling; 0 .. 3 m every 0.2 m is 16 levels. So the map has 50 x 16 = 800 points, and says so.
    draw_walls(tmp_path / "wall.png", (1200, 300), [(100, 100, 1100, 110)])
    res = build_map(tmp_path / "wall.png", tmp_path / "wall.pcd", metres_per_pixel=MPP, gap_m=0.2, height_m=3.0,
                    walls="fill")
    fig = res.report.figures
    assert (fig["cells"], fig["upsampled_points"], fig["z_levels"], fig["points"]) == (50, 0, 16, 800)
    from plan2pcd import inspect_pcd

    assert inspect_pcd(tmp_path / "wall.pcd").points == 800


def test_scale_sources_agree(plan: Path) -> None:
    # fill: points from the pixels alone. A survey's points lie on the ink's faces, some exactly on a voxel's
    # boundary, where scales a rounding apart (0.0254 / 254 * 100 is 0.009999999999999998) put them in
    # neighbouring voxels.
    by_mpp = build_map(plan, metres_per_pixel=MPP, walls="fill")
    by_dpi = build_map(plan, dpi=254, drawing_scale=100, walls="fill")  # 0.0254 / 254 * 100 = 0.01 m/px
    by_pair = build_map(plan, pairs=[ScalePair(p1_px=(100, 100), p2_px=(900, 100), length_m=8.0)], walls="fill")
    assert by_dpi.scale.metres_per_pixel == pytest.approx(MPP)
    assert by_pair.scale.metres_per_pixel == pytest.approx(MPP)
    np.testing.assert_allclose(by_dpi.points, by_mpp.points, atol=1e-6)
    np.testing.assert_allclose(by_pair.points, by_mpp.points, atol=1e-6)


def test_pairs_least_squares_with_residuals(plan: Path) -> None:
    pairs = [
        ScalePair(p1_px=(100, 100), p2_px=(900, 100), length_m=8.0),
        ScalePair(p1_px=(100, 100), p2_px=(100, 600), length_m=5.1),  # 500 px, mismeasured by 10 cm
    ]
    res = build_map(plan, pairs=pairs)
    s = (800 * 8.0 + 500 * 5.1) / (800**2 + 500**2)
    assert res.scale.metres_per_pixel == pytest.approx(s)
    rep = res.report.to_dict()["scale"]["pairs"]
    assert rep[0]["residual_m"] == pytest.approx(800 * s - 8.0)
    assert rep[1]["residual_m"] == pytest.approx(500 * s - 5.1)
    assert rep[1]["residual_m"] < 0 < rep[0]["residual_m"]


def test_origin_and_rotation(plan: Path) -> None:
    # The inner corner of the north and west walls is pixel corner (110, 110).
    res = build_map(plan, metres_per_pixel=MPP, origin_px=(110, 110), walls="outline")
    xy = res.wall_points_xy
    assert xy[:, 0].min() == pytest.approx(-0.1 + 0.0, abs=0.1)  # the west wall lies at x in [-0.1, 0]
    assert xy[:, 1].max() == pytest.approx(0.1, abs=0.1)
    rot = build_map(plan, metres_per_pixel=MPP, origin_px=(110, 110), walls="outline", rotate_deg=90)
    np.testing.assert_allclose(rot.wall_points_xy, np.stack([-xy[:, 1], xy[:, 0]], axis=1), atol=1e-9)
    back = rot.pixel_to_map.inverse(rot.wall_points_xy)
    np.testing.assert_allclose(rot.pixel_to_map.apply(back), rot.wall_points_xy, atol=1e-9)


def test_default_origin_is_bottom_left_corner(plan: Path) -> None:
    res = build_map(plan, metres_per_pixel=MPP, walls="outline")
    d = distance_to_rect_faces(res.wall_points_xy, WALLS_M)
    assert d.max() < 0.2
    assert res.pixel_to_map.origin_px == (0.0, 800.0)


def test_crop_and_ignore(plan: Path) -> None:
    full = build_map(plan, metres_per_pixel=MPP)
    ignored = build_map(plan, metres_per_pixel=MPP, ignore=[(550, 550, 700, 700)])  # the pillar
    pillar = (6.0, 1.7, 6.3, 2.0)
    near: Callable[[BuildResult], np.ndarray] = lambda r: distance_to_rects(r.wall_points_xy, [pillar]) < 0.05  # noqa: E731
    assert near(full).any() and not near(ignored).any()
    cropped = build_map(plan, metres_per_pixel=MPP, crop=(0, 0, 1000, 300))
    # Only the north wall is left; coordinates keep the drawing's frame but the origin is the crop's corner.
    assert cropped.pixel_to_map.origin_px == (0.0, 300.0)
    y = cropped.wall_points_xy[:, 1]
    assert y.min() >= 0 and y.max() <= (300 - 100) * MPP and (y > (300 - 110) * MPP).sum() > 30
    with pytest.raises(ParameterError, match="outside"):
        build_map(plan, metres_per_pixel=MPP, crop=(0, 0, 2000, 300))


def test_floor_covers_the_inside_only(tmp_path: Path) -> None:
    path = tmp_path / "room.png"
    room = [
        (100, 100, 500, 110),
        (100, 390, 500, 400),
        (100, 110, 110, 390),
        (490, 110, 500, 200),
        (490, 280, 500, 390),
    ]
    draw_walls(path, (600, 500), room)  # a 4 x 3 m room with a 0.8 m door in its east wall
    res = build_map(path, metres_per_pixel=MPP, gap_m=0.1, floor=True, floor_close_m=1.0, walls="fill")
    floor = res.points[len(res.wall_points_xy) * len(np.unique(res.points[:, 2])) :]
    assert len(floor) > 0 and np.all(floor[:, 2] == 0)
    inside = (floor[:, 0] > 1.0) & (floor[:, 0] < 5.0) & (floor[:, 1] > 1.0) & (floor[:, 1] < 4.0)
    assert inside.all()
    assert len(floor) == pytest.approx((3.8 / 0.1) * (2.8 / 0.1), rel=0.15)


def test_jitter_is_seeded(plan: Path) -> None:
    a = build_map(plan, metres_per_pixel=MPP, jitter_m=0.03, seed=1)
    b = build_map(plan, metres_per_pixel=MPP, jitter_m=0.03, seed=1)
    c = build_map(plan, metres_per_pixel=MPP)
    np.testing.assert_array_equal(a.points, b.points)
    off = a.points[:, :2] - c.points[:, :2]
    assert off.std() == pytest.approx(0.03, rel=0.05)


def test_recipe_rebuilds_the_same_bytes(plan: Path, tmp_path: Path) -> None:
    out = tmp_path / "map.pcd"
    res = build_map(plan, out, metres_per_pixel=MPP, gap_m=0.25, jitter_m=0.02, seed=9, walls="outline")
    assert res.recipe_path == tmp_path / "map.yaml" and res.recipe_path.is_file()
    recipe = load_recipe(res.recipe_path)
    assert recipe.drawing_sha256 is not None and recipe.sampling.seed == 9
    again = build_map(recipe, tmp_path / "again.pcd")
    assert (tmp_path / "again.pcd").read_bytes() == out.read_bytes()
    assert again.recipe.model_dump() == res.recipe.model_dump()


def test_recipe_notices_a_changed_drawing(plan: Path, tmp_path: Path) -> None:
    res = build_map(plan, tmp_path / "map.pcd", metres_per_pixel=MPP)
    draw_walls(plan, SIZE, WALLS_PX[:2])
    from plan2pcd.errors import InputError

    assert res.recipe_path is not None
    with pytest.raises(InputError, match="changed"):
        build_map(load_recipe(res.recipe_path), tmp_path / "again.pcd")


def test_existing_output_is_kept_without_force(plan: Path, tmp_path: Path) -> None:
    out = tmp_path / "map.pcd"
    out.write_bytes(b"precious")
    with pytest.raises(OutputError, match="exists"):
        build_map(plan, out, metres_per_pixel=MPP)
    assert out.read_bytes() == b"precious" and not (tmp_path / "map.yaml").exists()
    build_map(plan, out, metres_per_pixel=MPP, force=True)
    assert out.read_bytes().startswith(b"VERSION 0.7\nFIELDS x y z\n")


def test_preview_shows_walls(plan: Path, tmp_path: Path) -> None:
    build_map(plan, tmp_path / "m.pcd", metres_per_pixel=MPP, preview=tmp_path / "p.png")
    img = cv2.imread(str(tmp_path / "p.png"))
    assert img is not None
    assert img.shape[1:] == (1000, 3) and 800 < img.shape[0] <= 800 + 90  # the drawing, and the legend below
    red = (img[..., 2] > 200) & (img[..., 1] < 80)
    assert red[100:110, 100:900].mean() > 0.5  # wall pixels (under the point dots) are marked
    assert not red[200:300, 300:500].any()


def test_recipe_is_validated() -> None:
    with pytest.raises(ParameterError, match="no scale given"):
        BuildRecipe.create("x.png")
    with pytest.raises(ParameterError, match="gap_m"):
        BuildRecipe.create("x.png", metres_per_pixel=0.01, gap_m=0)
    with pytest.raises(ParameterError, match="height"):
        BuildRecipe.create("x.png", metres_per_pixel=0.01, height_m=-1)
    with pytest.raises(ParameterError, match="unknown build option"):
        BuildRecipe.create("x.png", metres_per_pixel=0.01, gapp=1)
    with pytest.raises(ParameterError, match="one way only"):
        BuildRecipe.create("x.png", metres_per_pixel=0.01, dpi=300, drawing_scale=100)


def test_outputs_all_or_nothing(plan: Path, tmp_path: Path) -> None:
    # The preview cannot be written (a folder that takes no files, even from root): neither may the map nor its
    # recipe be left behind.
    with pytest.raises(OutputError, match="cannot write"):
        build_map(plan, tmp_path / "m.pcd", metres_per_pixel=MPP, preview=Path("/proc/plan2pcd_preview.png"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.png"]  # the drawing alone: nothing half-written


def test_a_map_and_its_recipe_stay_one_unit_under_concurrent_builds(plan: Path, tmp_path: Path) -> None:
    # Two builds with different gaps write the same map with --force at once, round after round: the recipe
    # beside the map must always be the one of that very map (its recorded hash), never the other run's.
    import hashlib
    import threading

    import yaml

    out = tmp_path / "m.pcd"
    for _ in range(15):
        threads = [threading.Thread(target=build_map, args=(plan, out), kwargs={"metres_per_pixel": MPP,
                                    "gap_m": gap, "force": True}) for gap in (0.1, 0.2)]  # fmt: skip
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        report = yaml.safe_load((tmp_path / "m.yaml").read_text())["report"]
        assert report["map_sha256"] == hashlib.sha256(out.read_bytes()).hexdigest()
