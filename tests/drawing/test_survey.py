"""--walls survey on plans whose rooms join through doors, and surveys that see too little of the walls."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from plan2pcd import build_map
from plan2pcd.errors import DrawingError
from tests.helpers import draw_walls

pytest.importorskip("open3d")

MPP = 0.02  # 50 px a metre
# A 12 x 6 m flat (0.2 m walls): a living room (x 0.2..6.9), a bedroom (7.1..11.8, y 2.4..5.8) and a closet of
# 1.4 x 1.4 m (7.1..8.5, 0.2..1.6) that a 2 m grid of poses misses; each room opens to the next by a 0.9 m door.
W, H = 600, 300
FLAT = [
    (0, 0, 600, 10), (0, 290, 600, 300), (0, 10, 10, 290), (590, 10, 600, 290),  # outer walls
    (345, 10, 355, 120), (345, 165, 355, 290),  # x 6.9..7.1, door y 3.6..4.5 (from the top: rows 120..165)
    (355, 170, 590, 180),  # the bedroom's south wall at y 2.4..2.6, whole: the bedroom opens west only
    (425, 220, 435, 290),  # the closet's east wall at x 8.5..8.7, y 0.2..1.6
    (355, 210, 380, 220), (425, 210, 435, 220),  # the closet's north wall y 1.6..1.8 with a door x 7.6..8.5
]  # fmt: skip
ROOMS_M = {"living": (0.2, 0.2, 6.9, 5.8), "bedroom": (7.1, 2.6, 11.8, 5.8), "closet": (7.1, 0.2, 8.5, 1.6)}


def _in(xy: np.ndarray, rect: tuple[float, float, float, float]) -> np.ndarray:
    return (xy[:, 0] > rect[0]) & (xy[:, 0] < rect[2]) & (xy[:, 1] > rect[1]) & (xy[:, 1] < rect[3])


def test_poses_in_every_room_joined_through_doors(tmp_path: Path) -> None:
    draw_walls(tmp_path / "flat.png", (W, H), FLAT)
    res = build_map(tmp_path / "flat.png", metres_per_pixel=MPP, walls="survey", survey_spacing_m=2.0)
    poses = res.survey_poses_xy
    for name, rect in ROOMS_M.items():
        assert _in(poses, rect).sum() >= 1, name
    fig = res.report.figures
    assert fig["survey_rooms"] >= 3 and fig["survey_rooms_missed"] == []
    assert fig["survey_coverage"] >= 0.9 and fig["survey_partial_accepted"] is False


# Two halls of 5 x 4 m with no opening between them: a seed in the west one surveys it alone.
HALLS = [(0, 0, 520, 10), (0, 210, 520, 220), (0, 10, 10, 210), (255, 10, 265, 210), (510, 10, 520, 210)]


def test_a_survey_that_sees_too_little_stops_unless_accepted(tmp_path: Path) -> None:
    draw_walls(tmp_path / "halls.png", (520, 220), HALLS)
    opts: dict[str, Any] = {"metres_per_pixel": MPP, "walls": "survey", "survey_seeds_m": [(2.5, 2.2)]}
    with pytest.raises(DrawingError, match=r"saw \d+% of the walls .*--survey-seed X,Y.*--accept-partial"):
        build_map(tmp_path / "halls.png", tmp_path / "m.pcd", **opts)
    assert not (tmp_path / "m.pcd").exists()
    res = build_map(tmp_path / "halls.png", tmp_path / "m.pcd", survey_accept_partial=True, **opts)
    fig = res.report.figures
    assert fig["survey_partial_accepted"] is True and 0.3 < fig["survey_coverage"] < 0.7
    assert (res.points[:, 0] < 5.2).all()  # the east hall was not surveyed
    # With a seed in each hall the survey sees both.
    both = build_map(tmp_path / "halls.png", **{**opts, "survey_seeds_m": [(2.5, 2.2), (7.8, 2.2)]})
    assert both.report.figures["survey_coverage"] >= 0.9


def test_accept_partial_on_the_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from plan2pcd.cli import main

    draw_walls(tmp_path / "halls.png", (520, 220), HALLS)
    base = ["build", str(tmp_path / "halls.png"), "--metres-per-pixel", str(MPP), "--walls", "survey",
            "--survey-seed", "2.5,2.2", "-o", str(tmp_path / "m.pcd")]  # fmt: skip
    assert main(base) == 1
    err = capsys.readouterr().err
    assert err.startswith("plan2pcd: error: the survey saw") and err.count("\n") == 1
    assert main([*base, "--accept-partial", "-q"]) == 0
    assert "survey_partial_accepted: true" in (tmp_path / "m.yaml").read_text()


def test_walls_auto_surveys_a_closed_building_and_faces_the_rest(tmp_path: Path) -> None:
    draw_walls(tmp_path / "flat.png", (W, H), FLAT)
    res = build_map(tmp_path / "flat.png", metres_per_pixel=MPP, walls="auto", survey_spacing_m=2.0)
    fig = res.report.figures
    assert fig["walls_chosen"] == "survey" and fig["survey_coverage"] >= 0.9
    assert fig["walls_reason"].startswith("survey: the drawing has free space inside, and the survey saw")
    survey = build_map(tmp_path / "flat.png", metres_per_pixel=MPP, walls="survey", survey_spacing_m=2.0)
    np.testing.assert_array_equal(res.points, survey.points)  # the very survey map
    # The halls with a seed in one: the survey would see too little, so the faces toward the inside, over its
    # floor (both halls).
    draw_walls(tmp_path / "halls.png", (520, 220), HALLS)
    res = build_map(tmp_path / "halls.png", metres_per_pixel=MPP, walls="auto", survey_seeds_m=[(2.5, 2.2)],
                    survey_accept_partial=True)  # fmt: skip
    fig = res.report.figures
    assert fig["walls_chosen"] == "faces"
    assert fig["walls_reason"].startswith("faces, because the survey could not be used: the survey saw")
    faces = build_map(tmp_path / "halls.png", metres_per_pixel=MPP, walls="faces")
    np.testing.assert_array_equal(res.points, faces.points)
    assert fig["floor_points"] > 0 and (res.points[:, 0] > 5.5).any()  # both halls, floor included


def test_a_step_timed_twice_counts_both_times(monkeypatch: pytest.MonkeyPatch) -> None:
    import plan2pcd.pipeline.walls as walls

    clock = iter([0.0, 1.0, 10.0, 12.0, 20.0, 20.5])  # sample 1 s, sample again 2 s, write 0.5 s
    monkeypatch.setattr("plan2pcd.pipeline.walls.time.perf_counter", lambda: next(clock))
    timer = walls.StepTimer()
    for name in ("sample", "sample", "write"):
        with timer(name):
            pass
    assert timer.timings_s == {"sample": 3.0, "write": 0.5}


def test_survey_points_lie_on_the_inks_faces_not_on_its_cells(tmp_path: Path) -> None:
    """The survey casts its rays at 5 cm cells, solid where any pixel is ink, whose faces stand up to a cell in
    front of the ink; the points are carried on along the rays to the ink's own faces."""
    mpp = 0.01  # cells of 5 px; the walls' inner faces 13 px from the edges, 2 px behind the cells' faces at 15
    draw_walls(tmp_path / "room.png", (500, 300), [(0, 0, 500, 13), (0, 287, 500, 300), (0, 13, 13, 287),
                                                   (487, 13, 500, 287)])  # fmt: skip
    res = build_map(tmp_path / "room.png", metres_per_pixel=mpp, gap_m=0.2, height_m=2.0, walls="survey")
    pts = res.points[res.points[:, 2] > 0.3]
    mid_x, mid_y = np.abs(pts[:, 0] - 2.5) < 2.0, np.abs(pts[:, 1] - 1.5) < 1.0
    for on_wall, axis, face in ((pts[:, 0] < 0.5, 0, 0.13), (pts[:, 0] > 4.5, 0, 4.87),
                                (pts[:, 1] < 0.5, 1, 0.13), (pts[:, 1] > 2.5, 1, 2.87)):  # fmt: skip
        sel = on_wall & (mid_y if axis == 0 else mid_x)
        assert sel.sum() > 20
        np.testing.assert_allclose(pts[sel, axis], face, atol=1e-3)


def test_ink_faces_carry_a_hit_along_its_ray_to_the_first_ink_pixel() -> None:
    from plan2pcd.drawing.survey import InkFaces
    from plan2pcd.geometry.calibration import PixelToMap

    ink = np.zeros((40, 40), dtype=np.uint8)
    ink[:, 13] = 1  # a line one pixel wide, 3 px behind the face of the 5 px cells at u = 10
    np.fill_diagonal(ink[20:, 20:], 1)  # a diagonal line of pixels (u = v from 20)
    to_map = PixelToMap(1.0, (0.0, 40.0))  # a metre a pixel, y up
    faces = InkFaces(ink, 5.0, to_map, (0, 0), 0.0)
    sensor = np.array([2.0, 40.0 - 12.0, 1.0])  # pixel (2, 12)
    hits_uv = np.array([[10.0, 14.0], [10.0, 10.0], [10.0, 12.0]])  # on the cell face, rays at angles and level
    hits = np.column_stack([to_map.apply(hits_uv), [1.0, 1.5, 0.5]])
    moved = faces.move(hits, sensor)
    uv = to_map.inverse(moved[:, :2])
    # along each ray from (2, 12) through the hit, to where it crosses u = 13 (the line's near edge)
    for (u, v), (_, hv), z, hz in zip(uv, hits_uv, moved[:, 2], hits[:, 2], strict=True):
        assert u == pytest.approx(13.0) and v == pytest.approx(12 + (hv - 12) * 11 / 8)
        assert z == pytest.approx(1.0 + (hz - 1.0) * 11 / 8)  # on along the ray in height too
    floor = np.array([[*to_map.apply(np.array([[10.0, 14.0]]))[0], 0.0]])  # on the floor: stays
    np.testing.assert_array_equal(faces.move(floor, sensor), floor)
    off_face = np.array([[*to_map.apply(np.array([[11.3, 14.0]]))[0], 1.0]])  # not on a cell's face: stays
    np.testing.assert_array_equal(faces.move(off_face, sensor), off_face)
    # at the height of a box's top (a counter at 0.8 m), on a cell's boundary by chance: stays
    counter = InkFaces(ink, 5.0, to_map, (0, 0), 0.0, (0.8, 3.0))
    on_top = np.array([[*to_map.apply(np.array([[10.0, 14.0]]))[0], 0.8]])
    np.testing.assert_array_equal(counter.move(on_top, sensor), on_top)
    assert counter.move(hits, sensor)[0, 0] == pytest.approx(moved[0, 0])  # other heights move as before
    # a ray straight down the sheet (v grows) from (30, 20) meets the diagonal's pixel (30, 30)
    diag_sensor = np.array([30.0, 40.0 - 20.0, 1.0])
    hit = np.array([[*to_map.apply(np.array([[30.0, 25.0]]))[0], 1.0]])  # on the face v = 25, straight down
    u, v = to_map.inverse(faces.move(hit, diag_sensor)[:, :2])[0]
    assert (u, v) == pytest.approx((30.0, 30.0))  # entered at its top edge
    wide = np.array([[*to_map.apply(np.array([[35.0, 10.0]]))[0], 1.0]])  # no ink within two cells: stays
    np.testing.assert_allclose(faces.move(wide, np.array([38.0, 40.0 - 10.0, 1.0])), wide)
    # the same rays on a drawing turned by 30 degrees in the map (--rotate): the same pixels
    turned = PixelToMap(1.0, (0.0, 40.0), rotate_deg=30.0)
    faces = InkFaces(ink, 5.0, turned, (0, 0), 0.0)
    start = np.array([*turned.apply(np.array([[2.0, 12.0]]))[0], 1.0])
    moved = faces.move(np.column_stack([turned.apply(hits_uv), hits[:, 2]]), start)
    np.testing.assert_allclose(turned.inverse(moved[:, :2]), uv, atol=1e-9)
