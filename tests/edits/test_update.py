from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from plan2pcd import build_map, load_recipe
from plan2pcd.edits.region import check_polygon, inside, parse_polygon, update_points
from plan2pcd.errors import ParameterError
from plan2pcd.io.pcd import read_pcd, write_pcd
from plan2pcd.pipeline.edit import diff_maps, update_map
from tests.helpers import draw_walls

MPP = 0.01
ROOM = [(0, 0, 1000, 20), (0, 780, 1000, 800), (0, 20, 20, 780), (980, 20, 1000, 780)]
PILLAR = (600, 300, 640, 340)  # 0.4 m pillar at x 6.0..6.4, y 4.6..5.0
PILLAR_MOVED = (300, 300, 340, 340)  # at x 3.0..3.4
REGION = np.array([[2.5, 4.0], [7.0, 4.0], [7.0, 5.5], [2.5, 5.5]])  # covers both places, no wall


@pytest.fixture
def site(tmp_path: Path) -> Path:
    draw_walls(tmp_path / "plan.png", (1000, 800), [*ROOM, PILLAR])
    draw_walls(tmp_path / "plan_v2.png", (1000, 800), [*ROOM, PILLAR_MOVED])
    build_map(tmp_path / "plan.png", tmp_path / "map.pcd", metres_per_pixel=MPP, gap_m=0.1, height_m=2.0, walls="fill")
    return tmp_path


def _pillar_points(points: np.ndarray, x0: float) -> int:
    return int(((points[:, 0] > x0 - 0.05) & (points[:, 0] < x0 + 0.45) & (points[:, 1] > 4.55)
                & (points[:, 1] < 5.05)).sum())  # fmt: skip


def test_remove_keeps_everything_outside_bit_for_bit(site: Path) -> None:
    before = (site / "map.pcd").read_bytes()
    old = read_pcd(site / "map.pcd").points
    rep = update_map(site / "map.pcd", site / "out.pcd", REGION, action="remove")
    new = read_pcd(site / "out.pcd").points
    outside = ~inside(old, REGION)
    np.testing.assert_array_equal(new, old[outside])  # same values, same order
    assert rep.removed == _pillar_points(old, 6.0) > 0 and rep.added == 0
    assert (site / "map.pcd").read_bytes() == before  # the input map is untouched
    build_map(load_recipe(site / "out.yaml"), site / "again.pcd")
    assert (site / "again.pcd").read_bytes() == (site / "out.pcd").read_bytes()


def test_rebuild_a_region_from_an_updated_drawing(site: Path) -> None:
    old = read_pcd(site / "map.pcd").points
    rep = update_map(site / "map.pcd", site / "out.pcd", REGION, action="drawing", drawing=site / "plan_v2.png")
    new = read_pcd(site / "out.pcd").points
    assert _pillar_points(new, 6.0) == 0 and _pillar_points(new, 3.0) == rep.added > 0
    np.testing.assert_array_equal(new[: rep.kept], old[~inside(old, REGION)])
    build_map(load_recipe(site / "out.yaml"), site / "again.pcd")
    assert (site / "again.pcd").read_bytes() == (site / "out.pcd").read_bytes()
    # Two edits in a row are replayed in order.
    update_map(site / "out.pcd", site / "out2.pcd", [[5.5, 4.0], [7.0, 4.0], [7.0, 5.5]], action="remove")
    recipe = load_recipe(site / "out2.yaml")
    assert [u.action for u in recipe.updates] == ["drawing", "remove"]
    build_map(recipe, site / "again2.pcd")
    assert (site / "again2.pcd").read_bytes() == (site / "out2.pcd").read_bytes()


def test_region_in_drawing_pixels(site: Path) -> None:
    px = np.array([[250, 400], [700, 400], [700, 250], [250, 250]])  # the same rectangle as REGION
    a = update_map(site / "map.pcd", site / "a.pcd", px, action="remove", pixels=True)
    b = update_map(site / "map.pcd", site / "b.pcd", REGION, action="remove")
    np.testing.assert_allclose(a.region_m, [[2.5, 4.0], [7.0, 4.0], [7.0, 5.5], [2.5, 5.5]])
    assert (site / "a.pcd").read_bytes() == (site / "b.pcd").read_bytes() and a.removed == b.removed


def test_insert_a_scan_in_a_region(site: Path) -> None:
    rng = np.random.default_rng(3)
    box = np.c_[rng.uniform(4.0, 4.6, 4000), rng.uniform(4.2, 4.8, 4000), rng.uniform(0, 1.0, 4000)]
    write_pcd(site / "box.pcd", box)
    from plan2pcd.geometry.transforms import pose_from_at

    rep = update_map(site / "map.pcd", site / "out.pcd", REGION, action="scan", scan=site / "box.pcd",
                     T_map_scan_init=pose_from_at(0, 0, 0), refine=False)  # fmt: skip
    new = read_pcd(site / "out.pcd").points
    added = new[rep.kept :]
    assert rep.added > 100 and inside(added, REGION).all()
    assert (added[:, 0] > 3.95).all() and (added[:, 0] < 4.65).all()


def test_bad_regions_leave_the_map_untouched(site: Path) -> None:
    before = (site / "map.pcd").read_bytes()
    with pytest.raises(ParameterError, match="outside the map"):
        update_map(site / "map.pcd", site / "o.pcd", [[50, 50], [60, 50], [60, 60]], action="remove")
    with pytest.raises(ParameterError, match="cross"):
        check_polygon([[0, 0], [2, 2], [2, 0], [0, 2]])  # a bow tie
    with pytest.raises(ParameterError, match="three or more"):
        update_points(np.zeros((3, 3)), [[0, 0], [1, 1]])
    with pytest.raises(ParameterError, match="no area"):
        check_polygon([[0, 0], [1, 1], [2, 2]])
    assert (site / "map.pcd").read_bytes() == before and not (site / "o.pcd").exists()


def test_removing_the_whole_map_is_refused(site: Path) -> None:
    everything = [[-1.0, -1.0], [11.0, -1.0], [11.0, 9.0], [-1.0, 9.0]]
    with pytest.raises(ParameterError, match="leaves no point of the map"):
        update_map(site / "map.pcd", site / "empty.pcd", everything, action="remove")
    assert not (site / "empty.pcd").exists() and not (site / "empty.yaml").exists()


def test_diff(site: Path) -> None:
    rep = update_map(site / "map.pcd", site / "out.pcd", REGION, action="drawing", drawing=site / "plan_v2.png")
    d = diff_maps(site / "map.pcd", site / "out.pcd", preview=site / "diff.png")
    assert d.removed == rep.removed and d.added == rep.added
    assert d.unchanged == len(read_pcd(site / "map.pcd").points) - rep.removed
    assert d.bounds_removed is not None and d.bounds_added is not None
    assert 5.9 < d.bounds_removed[0] and d.bounds_removed[3] < 6.5
    assert 2.9 < d.bounds_added[0] and d.bounds_added[3] < 3.5
    assert (site / "diff.png").stat().st_size > 5000


def test_update_and_diff_commands(site: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from plan2pcd.cli import main

    region = "2.5,4 7,4 7,5.5 2.5,5.5"
    code = main(["update", str(site / "map.pcd"), "--region", region, "--remove", "-o", str(site / "o.pcd"), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["removed"] > 0
    code = main(["diff", str(site / "map.pcd"), str(site / "o.pcd"), "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["removed"] == out["removed"] and d["added"] == 0
    code = main(["update", str(site / "map.pcd"), "--region", "1,1 2,2", "--remove", "-o", str(site / "p.pcd")])
    assert code == 1 and "three or more corners" in capsys.readouterr().err
    code = main(["update", str(site / "map.pcd"), "--region", region, "-o", str(site / "p.pcd")])
    assert code == 1 and "expected one of --remove, --drawing, --scan" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("corners", "message"),
    [
        ("0,0 4,0 4,4 2,0", "edges 1 and 4 run back along each other"),  # the last edge retraces the first
        ("0,0 4,0 4,4 0,4 0,0 2,0", "edges 5 and 6 run back along each other"),  # round, then back along edge 1
        ("0,0 4,0 4,4 0,4 0,2 4,2 0,2", "edges 5 and 6 run back along each other"),  # out and back across
        ("0,0 4,0 4,4 0,4 2,4", "edges 3 and 4 run back along each other"),
        ("0,0 4,0 4,2 2,0 0,4", "edges 1 and 3 touch or overlap"),  # a corner on another edge
        ("0,0 0,0 4,4 4,0", "corners 1 and 2 are the same point"),
        ("0,0 1,0 1,1 1,0", "no area"),
    ],
)
def test_regions_that_meet_themselves_are_refused(corners: str, message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        check_polygon(parse_polygon(corners))


def test_a_closed_ring_is_a_polygon() -> None:
    poly = check_polygon(parse_polygon("0,0 4,0 4,4 0,4 0,0"))
    assert poly.tolist() == [[0, 0], [4, 0], [4, 4], [0, 4]]
