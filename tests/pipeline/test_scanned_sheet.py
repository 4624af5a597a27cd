"""A scanned sheet end to end: lamp gradient, show-through and a 1.2 degree skew, read as a JPEG."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from plan2pcd import build_map
from plan2pcd.cli import main
from tests.drawing.test_scanned import TITLE, WALLS, H, W, sheet, turned

MPP = 0.01  # 1 cm a pixel: the sheet is 20 x 14 m


@pytest.fixture(scope="module")
def scan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    img = turned(sheet(), 1.2).astype(np.float32)
    ghost = np.full((H, W), 255, np.uint8)
    cv2.putText(ghost, "BACK OF THE SHEET", (300, 600), cv2.FONT_HERSHEY_SIMPLEX, 3.0, 0, 8)
    ink = img < 128
    paper = np.linspace(250, 120, W, dtype=np.float32)[None, :]
    scanned = np.where(ink, 0.2, np.where(ghost[:, ::-1] < 128, 0.85, 1.0)) * paper
    path = tmp_path_factory.mktemp("scan") / "scan.jpg"
    assert cv2.imwrite(str(path), scanned.astype(np.uint8), [cv2.IMWRITE_JPEG_QUALITY, 80])
    return path


def test_scanned_sheet_is_reported_and_the_suggestions_straighten_it(
    scan: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # every ink pixel a wall (--ink all), so that the paper Otsu takes for ink counts
    plain = build_map(scan, metres_per_pixel=MPP, gap_m=0.1, walls="fill", ink="all")
    res = build_map(scan, metres_per_pixel=MPP, gap_m=0.1, scanned=True, walls="fill", ink="all")
    # Evened light: the dim right half of the paper is no longer ink.
    assert res.report.figures["wall_points_2d"] < 0.3 * plain.report.figures["wall_points_2d"]
    sheet_fig = res.report.figures["sheet"]
    assert sheet_fig["skew_deg"] == pytest.approx(1.2, abs=0.05)
    x0, y0, x1, y1 = sheet_fig["title_block_px"]
    m = cv2.getRotationMatrix2D((W / 2, H / 2), 1.2, 1.0)
    corners = np.array([[TITLE[0], TITLE[1], 1], [TITLE[2], TITLE[3], 1], [TITLE[0], TITLE[3], 1]]) @ m.T
    assert x0 <= corners[:, 0].min() + 3 and y0 <= corners[:, 1].min() + 3 and x1 >= corners[:, 0].max() - 3
    assert (x1 - x0) * (y1 - y0) < 1.3 * (TITLE[2] - TITLE[0]) * (TITLE[3] - TITLE[1])  # and not much more
    options = sheet_fig["suggested_options"]
    assert options[0] == f"--rotate {-sheet_fig['skew_deg']:g}" and options[1].startswith("--crop ")
    assert options[2].startswith("--ignore ")
    # Built with the suggested options: the long walls run straight along x, the frame and title block are gone.
    args = [str(scan), "--metres-per-pixel", str(MPP), "--gap", "0.1", "--scanned", "--walls", "fill",
            "-o", str(tmp_path / "m.pcd"),
            "--json", *" ".join(options).split()]  # fmt: skip
    assert main(["build", *args]) == 0
    capsys.readouterr()
    straight = build_map(scan, metres_per_pixel=MPP, gap_m=0.1, scanned=True, walls="fill",
                         rotate_deg=-sheet_fig["skew_deg"],
                         crop=tuple(map(int, options[1].split()[1].split(","))),
                         ignore=[tuple(map(int, options[2].split()[1].split(",")))])  # fmt: skip
    xy = straight.wall_points_xy
    top = (WALLS[0][2] - WALLS[0][0]) * MPP  # the top wall: 11 m long, 6 cm thick
    rows = np.round(xy[:, 1], 1)
    _, counts = np.unique(rows, return_counts=True)
    assert counts.max() * 0.1 > 0.9 * top  # one row of points 0.1 m apart holds (nearly) the whole wall
    width = xy[:, 0].max() - xy[:, 0].min()
    assert width < top + 0.3  # the frame (19 m wide), the title block and the show-through are gone
