"""``--walls faces``: the wall faces a robot inside the building sees, over the floor it stands on."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import yaml
from scipy.spatial import cKDTree

from plan2pcd import build_map
from tests.helpers import distance_to_rect_faces, draw_walls, max_gap_along, rects_px_to_m

MPP, GAP = 0.01, 0.1
SIZE = (1200, 1000)  # 12 x 10 m; the default origin is the bottom-left corner, y up
OUTER_PX = [
    (100, 100, 900, 130),  # north, 0.3 m thick
    (100, 670, 900, 700),  # south
    (100, 130, 130, 670),  # west
    (870, 130, 900, 350),  # east, north of a 1 m door
    (870, 450, 900, 670),  # east, south of it
]
INNER_PX = [(500, 130, 510, 500)]  # a 0.1 m partition, open at its south end
PILLAR_PX = [(300, 300, 330, 330)]
DIMENSION_PX = ((100, 960), (900, 960), 2)  # a dimension line 2.6 m south of the building


def _y(v_px: float) -> float:
    return (SIZE[1] - v_px) * MPP


@pytest.fixture
def building(tmp_path: Path) -> Path:
    path = tmp_path / "building.png"
    draw_walls(path, SIZE, OUTER_PX + INNER_PX + PILLAR_PX, [DIMENSION_PX])
    return path


def test_back_faces_of_the_outer_walls_are_dropped(building: Path) -> None:
    # every ink pixel a wall (--ink all), so that the dimension line below is in the map
    res = build_map(building, metres_per_pixel=MPP, gap_m=GAP, walls="faces", floor_close_m=2.0, ink="all")
    xy = res.wall_points_xy

    def near(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
        return (xy[:, 0] > x0) & (xy[:, 0] < x1) & (xy[:, 1] > y0) & (xy[:, 1] < y1)

    # The outer faces (0.3 m from the inside), away from the door and the corners: no point.
    assert not near(1.5, _y(100) - 0.06, 8.5, _y(100) + 0.06).any()  # north wall, its north face
    assert not near(1.5, _y(700) - 0.06, 8.5, _y(700) + 0.06).any()  # south wall, its south face
    assert not near(0.94, _y(650), 1.06, _y(150)).any()  # west wall, its west face
    assert not near(8.94, _y(320), 9.06, _y(150)).any()  # east wall, its east face
    # The inner faces, the partition's and the pillar's: whole, no gap over the gap.
    for p, q in [((1.4, _y(130)), (4.9, _y(130))), ((5.2, _y(130)), (8.6, _y(130))),  # the partition joins
                 ((1.4, _y(670)), (8.6, _y(670))),
                 ((1.3, _y(140)), (1.3, _y(660))), ((5.05, _y(140)), (5.05, _y(490))),  # both faces: one cell
                 ((3.0, _y(300)), (3.3, _y(300))),
                 ((3.0, _y(330)), (3.3, _y(330)))]:  # fmt: skip
        assert max_gap_along(xy, p, q, band=0.02) <= GAP * 1.5
    # Every point lies on a face of the drawn walls, or on the dimension line (ink the inside says nothing
    # of, 2.6 m away, beyond the 2 m closing: kept, as outline keeps it).
    walls_m = rects_px_to_m(OUTER_PX + INNER_PX + PILLAR_PX, MPP, SIZE[1])
    on_dimension = np.abs(xy[:, 1] - _y(960)) < 0.03
    assert on_dimension.sum() >= 70
    assert distance_to_rect_faces(xy[~on_dimension], walls_m).max() <= GAP / 2 + MPP
    figures = res.report.figures
    assert figures["hidden_face_points"] >= 4 * 60
    # The floor: the room inside the outer walls and the door's opening, less the partition and the pillar.
    inside = 7.4 * 5.4 + 0.3 * 1.0 - 0.1 * 3.7 - 0.3 * 0.3
    assert figures["inside_m2"] == pytest.approx(inside, rel=0.03)
    floor = res.points[-figures["floor_points"] :]  # written last
    assert np.all(floor[:, 2] == 0.0) and (res.points[:, 2] == 0.0).sum() == len(floor) + len(xy)
    assert floor[:, 0].min() > 1.3 and floor[:, 0].max() < 9.0  # inside the outer walls and the door
    assert floor[:, 1].min() > _y(670) and floor[:, 1].max() < _y(130)


def test_outline_keeps_the_back_faces(building: Path) -> None:
    """What faces drops, outline keeps: the test above would fail on an outline map."""
    xy = build_map(building, metres_per_pixel=MPP, gap_m=GAP, walls="outline").wall_points_xy
    north_face = (np.abs(xy[:, 1] - _y(100)) < 0.06) & (xy[:, 0] > 1.5) & (xy[:, 0] < 8.5)
    assert north_face.sum() >= 60


def test_the_far_line_of_a_double_line_wall_is_dropped(tmp_path: Path) -> None:
    """A room drawn in double lines 0.3 m apart: the strip between the lines is no floor and no inside, so the
    outer line is the back of a wall that faces the room."""
    path = tmp_path / "double.png"
    lines = []
    for d, t in [(0, 2), (30, 2)]:  # the outer line, then the inner line 0.3 m in
        x0, y0, x1, y1 = 100 + d, 100 + d, 700 - d, 600 - d
        lines += [((x0, y0), (x1, y0), t), ((x1, y0), (x1, y1), t), ((x1, y1), (x0, y1), t), ((x0, y1), (x0, y0), t)]
    draw_walls(path, (800, 700), [], lines)
    res = build_map(path, metres_per_pixel=MPP, gap_m=GAP, walls="faces")
    xy = res.wall_points_xy
    dist_outer = np.minimum.reduce([np.abs(xy[:, 0] - 1.0), np.abs(xy[:, 0] - 7.0),
                                    np.abs(xy[:, 1] - 1.0), np.abs(xy[:, 1] - 6.0)])  # fmt: skip
    dist_inner = np.minimum.reduce([np.abs(xy[:, 0] - 1.3), np.abs(xy[:, 0] - 6.7),
                                    np.abs(xy[:, 1] - 1.3), np.abs(xy[:, 1] - 5.7)])  # fmt: skip
    assert (dist_outer < 0.06).sum() == 0
    assert (dist_inner < 0.06).sum() >= 4 * 50
    # the room's free cells of 0.1 m (the cells the inner line touches are wall), not the 0.3 m strip
    assert res.report.figures["inside_m2"] == pytest.approx(5.2 * 4.2, rel=0.01)


def test_an_occupancy_map_faces_its_known_free_space(tmp_path: Path) -> None:
    """An occupancy grid: walls 3 cells thick between the free room and the unknown; the faces toward the room
    stay, those toward the unknown go; the floor is the known free space."""
    res_m = 0.1
    img = np.full((30, 40), 205, dtype=np.uint8)
    img[5:25, 5:35] = 0
    img[8:22, 8:32] = 254
    cv2.imwrite(str(tmp_path / "grid.pgm"), img)
    (tmp_path / "grid.yaml").write_text(yaml.safe_dump({
        "image": "grid.pgm", "resolution": res_m, "origin": [0.0, 0.0, 0.0], "negate": 0,
        "occupied_thresh": 0.65, "free_thresh": 0.196}))  # fmt: skip
    res = build_map(tmp_path / "grid.yaml", gap_m=res_m, height_m=1.0, walls="faces")
    walls = int((img == 0).sum())
    ring = np.zeros_like(img, dtype=bool)
    ring[7:23, 7:33] = True
    ring[8:22, 8:32] = False  # the wall cells beside the free room, but for the corners (no face)
    ring[[7, 7, 22, 22], [7, 32, 7, 32]] = False
    rows, cols = np.nonzero(ring)
    expect = {(round(res_m * (c + 0.5), 4), round(res_m * (30 - 1 - r + 0.5), 4))
              for r, c in zip(rows.tolist(), cols.tolist(), strict=True)}  # fmt: skip
    got = {(round(float(x), 4), round(float(y), 4)) for x, y in res.wall_points_xy}
    assert expect <= got  # every cell beside the room, and between them only the points upsampled at corners
    extra = np.array(sorted(got - expect))
    assert len(extra) <= 4 and cKDTree(np.array(sorted(expect))).query(extra)[0].max() < 0.08
    assert res.report.figures["floor_points"] == int((img == 254).sum())
    assert walls > len(got)  # the other wall cells were dropped


def test_walls_auto_faces_where_the_survey_cannot_be_used(building: Path, tmp_path: Path) -> None:
    """The survey of the building would see too little (one pose, by a wide spacing): auto takes the faces map,
    and says why; a drawing that encloses nothing gets every face."""
    pytest.importorskip("open3d")
    opts: dict[str, Any] = {"metres_per_pixel": MPP, "gap_m": GAP, "survey_spacing_m": 50.0, "survey_clearance_m": 3.0}
    res = build_map(building, walls="auto", **opts)
    fig = res.report.figures
    assert fig["walls_chosen"] == "faces"
    assert fig["walls_reason"].startswith("faces, because the survey could not be used: ")
    assert f"the faces toward the {fig['inside_m2']:,.0f} m2 of free space the walls enclose" in fig["walls_reason"]
    faces = build_map(building, walls="faces", **opts)
    np.testing.assert_array_equal(res.points, faces.points)  # the very faces map
    # A spacing of 0.3 m would take about 440 poses over the room's 40 m2: the survey is not tried at all.
    res = build_map(building, walls="auto", **{**opts, "survey_spacing_m": 0.3})
    fig = res.report.figures
    poses = fig["inside_m2"] / 0.3**2
    assert fig["walls_chosen"] == "faces" and "survey_poses" not in fig and poses > 300
    assert fig["walls_reason"].startswith(f"faces, because the survey was not tried: its {fig['inside_m2']:,.0f} m2 "
                                          f"of free space would take about {poses:,.0f} poses, more than the 300")
    assert "the faces toward that free space and its floor are in the map" in fig["walls_reason"]
    # Two walls 7.7 m apart that enclose nothing: no survey, every face, no floor.
    draw_walls(tmp_path / "open.png", (600, 1000), [(100, 100, 500, 130), (100, 900, 500, 930)])
    res = build_map(tmp_path / "open.png", walls="auto", floor_close_m=1.0, **opts)
    fig = res.report.figures
    assert fig["walls_chosen"] == "outline" and fig["floor_points"] == 0
    assert "enclose no free space (openings up to --floor-close 1 m closed)" in fig["walls_reason"]
    outline = build_map(tmp_path / "open.png", walls="outline", floor_close_m=1.0, **opts)
    np.testing.assert_array_equal(res.points, outline.points)
