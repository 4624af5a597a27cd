"""Every row of the bad-input table in docs/reliability.md, run through the command line.

A module-scoped fixture writes one folder holding every file the rows name; each row then runs its command line
in that folder and must end with exit status 1, exactly one line ``plan2pcd: error: ...`` on stderr holding the
row's fragment, no traceback, and the folder exactly as it was (no file changed, none appeared).
"""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt
import pymupdf
import pytest
from ezdxf.filemanagement import new as new_dxf

from plan2pcd.cli import app, main
from plan2pcd.geometry.transforms import matrix_from_xyzrpy, transform_points
from plan2pcd.io.pcd import encode_pcd, read_pcd
from plan2pcd.io.recordings import write_pcd_folder, write_tum
from plan2pcd.pipeline.build import build_map
from plan2pcd.pipeline.edit import merge_scan
from tests.helpers import draw_walls

DOC = Path(__file__).resolve().parents[1] / "docs" / "reliability.md"
SECTION = "## Bad input, command by command"
# The room of the fixture drawing: 5 cm pixels, outer walls round 0.5..10.5 x 0.5..8 m, a partition at x = 4.5 m.
RECTS_PX = [(10, 10, 210, 16), (10, 154, 210, 160), (10, 10, 16, 160), (204, 10, 210, 160), (90, 16, 94, 110)]
SIZE_PX = (220, 170)
SCAN_POSES = [(2.5, 4.0, 0.0), (2.6, 4.0, 0.0), (2.7, 4.0, 0.0)]  # x, y, yaw (rad) of the fixture scans, 0.1 s apart

SCENE = """\
# The fixture room as the true building (metres).
walls:
  - {rect_m: [0.5, 0.5, 10.5, 0.8], height_m: 3.0}
  - {rect_m: [0.5, 7.7, 10.5, 8.0], height_m: 3.0}
  - {rect_m: [0.5, 0.5, 0.8, 8.0], height_m: 3.0}
  - {rect_m: [10.2, 0.5, 10.5, 8.0], height_m: 3.0}
  - {rect_m: [4.5, 3.0, 4.52, 7.7], height_m: 3.0, name: the thin partition}
test_points:
  A: [2.5, 5.0, 0.0]
  B: [7.5, 5.0, 180.0]
  C: [2.5, 2.0, 0.0]
"""
LIDAR = """\
name: coarse
elevations_deg: [-10.0, 0.0, 10.0]
azimuth_step_deg: 2.0
"""


def _pcd_header(points: int, width: int | None = None, data: str = "ascii", fields: str = "x y z") -> str:
    n = len(fields.split())
    return (f"VERSION 0.7\nFIELDS {fields}\nSIZE {' '.join(['4'] * n)}\nTYPE {' '.join(['F'] * n)}\n"
            f"COUNT {' '.join(['1'] * n)}\nWIDTH {points if width is None else width}\nHEIGHT 1\n"
            f"VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {points}\nDATA {data}\n")  # fmt: skip


def write_fixture(d: Path) -> None:
    """Every file the table's rows name."""
    draw_walls(d / "plan.png", SIZE_PX, RECTS_PX)
    build_map(d / "plan.png", d / "map.pcd", metres_per_pixel=0.05, gap_m=0.2, height_m=2.0, walls="fill")
    points: npt.NDArray[np.float64] = read_pcd(d / "map.pcd").points
    raw = (d / "map.pcd").read_bytes()
    # A second, different map (its recipe beside it is map.yaml's: the hash check fails) and a map without one.
    (d / "other.pcd").write_bytes(encode_pcd(points[::2]))
    (d / "other.yaml").write_bytes((d / "map.yaml").read_bytes())
    (d / "lonely.pcd").write_bytes(raw)
    # Scans: the map seen from three poses (sensor frame, 1 m above the floor), with their true poses.
    poses = [matrix_from_xyzrpy(x, y, 1.0, 0.0, 0.0, yaw) for x, y, yaw in SCAN_POSES]
    near = [points[np.hypot(*(points[:, :2] - t[:2, 3]).T) < 6.0] for t in poses]
    scans = [transform_points(np.linalg.inv(t).astype(np.float64), p) for t, p in zip(poses, near, strict=True)]
    stamps = [100.0, 100.1, 100.2]
    write_pcd_folder(d / "scans", stamps, scans)
    (d / "scan.pcd").write_bytes(encode_pcd(scans[0]))
    # A merged map whose recipe names a scan that is gone.
    (d / "chair.pcd").write_bytes(encode_pcd(scans[0][:200]))
    merge_scan(d / "map.pcd", d / "chair.pcd", d / "merged.pcd", T_map_scan_init=poses[0], refine=False)
    merged = (d / "merged.yaml").read_text()
    (d / "gone_scan.yaml").write_text(merged.replace("scan: chair.pcd", "scan: gone.pcd"))
    assert (d / "gone_scan.yaml").read_text() != merged
    for name, text in (("scans_nan_stamps", "100.0\nnan\n100.2\n"), ("scans_same_stamps", "100.0\n100.1\n100.1\n")):
        write_pcd_folder(d / name, stamps, scans)
        (d / name / "stamps.txt").write_text(text)
    write_tum(d / "gt.tum", stamps, poses)
    gt_lines = (d / "gt.tum").read_text().splitlines()
    (d / "gt_nan.tum").write_text("\n".join([*gt_lines[:2], "100.1 nan 4.0 1.0 0 0 0 1", *gt_lines[3:]]) + "\n")
    (d / "gt_zero_quaternion.tum").write_text("100.0 2.5 4.0 1.0 0 0 0 0\n100.2 2.7 4.0 1.0 0 0 0 1\n")
    (d / "gt_duplicate_stamps.tum").write_text("100.0 2.5 4.0 1.0 0 0 0 1\n100.0 2.6 4.0 1.0 0 0 0 1\n")
    (d / "gt_short.tum").write_text("100.0 2.5 4.0 1.0 0 0 0 1\n100.1 2.6 4.0 1.0 0 0 0 1\n")
    (d / "gt_latin1.tum").write_bytes("# pos\xe9 du capteur\n100.0 2.5 4.0 1.0 0 0 0 1\n".encode("latin-1"))
    # Broken PCD files, each in its own way.
    (d / "truncated.pcd").write_bytes(raw[: len(raw) - 100])
    (d / "trailing.pcd").write_bytes(raw + b"\0" * 12)
    (d / "more_points.pcd").write_text(_pcd_header(5) + "1 2 3\n4 5 6\n7 8 9\n")
    (d / "width_points.pcd").write_text(_pcd_header(3, width=4) + "1 2 3\n4 5 6\n7 8 9\n")
    (d / "short_line.pcd").write_text(_pcd_header(3) + "1 2 3\n4 5\n7 8 9\n")
    (d / "nan.pcd").write_text(_pcd_header(3) + "1 2 3\nnan 5 6\n7 8 9\n")
    (d / "no_xyz.pcd").write_text(_pcd_header(2, fields="a b c") + "1 2 3\n4 5 6\n")
    (d / "no_points.pcd").write_text(_pcd_header(0))
    (d / "huge.pcd").write_text(_pcd_header(3) + "1 2 3\n4e9 5 6\n7 8 9\n")
    (d / "compressed_bad.pcd").write_bytes(_pcd_header(3, data="binary_compressed").encode()
                                           + np.array([8, 36], "<u4").tobytes() + b"\xff" * 8)  # fmt: skip
    (d / "empty.pcd").write_bytes(b"")
    (d / "picture.pcd").write_bytes((d / "plan.png").read_bytes())
    # Broken drawings.
    ok, jpeg = cv2.imencode(".jpg", cv2.imread(str(d / "plan.png")))
    assert ok
    (d / "truncated.jpg").write_bytes(jpeg.tobytes()[: len(jpeg) // 2])
    (d / "notes.png").write_text("not a drawing\n")
    (d / "empty.png").write_bytes(b"")
    cv2.imwrite(str(d / "white.png"), np.full((60, 60), 255, np.uint8))
    # Recipes.
    recipe = (d / "map.yaml").read_text()
    (d / "typo.yaml").write_text(recipe.replace("gap_m: 0.2", "gapm: 0.2"))
    (d / "deep.yaml").write_text("recipe: " + "[" * 500 + "]" * 500 + "\n")
    (d / "latin1.yaml").write_bytes("# dessin: caf\xe9\nrecipe: {}\n".encode("latin-1"))
    (d / "list.yaml").write_text("- 1\n- 2\n")
    (d / "gone_drawing.yaml").write_text(recipe.replace("drawing: plan.png", "drawing: gone.png"))
    (d / "nan_gap.yaml").write_text(recipe.replace("gap_m: 0.2", "gap_m: .nan"))
    # Drawings that are not images: CAD, PDF, IFC, occupancy maps.
    doc = new_dxf("R2010", units=6)
    doc.modelspace().add_line((0, 0), (8, 0), dxfattribs={"layer": "notes"})
    doc.saveas(d / "notes.dxf")
    doc = new_dxf("R2010", units=6)
    doc.modelspace().add_line((0, 0), (40_000, 0), dxfattribs={"layer": "walls"})
    doc.saveas(d / "huge.dxf")
    (d / "plan.dwg").write_bytes(b"AC1032" + bytes(200))
    (d / "broken.dxf").write_bytes(bytes(range(256)) * 4)
    (d / "broken.pdf").write_bytes(b"%PDF-1.7\n" + bytes(64))
    blank = pymupdf.open()
    blank.new_page()
    blank.save(d / "blank.pdf")
    (d / "broken.ifc").write_text("ISO-10303-21;\nHEADER;\nENDSEC;\nDATA;\n#1=IFCWALL(;\n")
    (d / "grid.yaml").write_text("image: gone.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\n")
    cv2.imwrite(str(d / "grid_yaw.pgm"), np.full((20, 20), 254, np.uint8))
    (d / "grid_yaw.yaml").write_text("image: grid_yaw.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 1.57]\n")
    # Scenes, LiDAR models, trajectories.
    (d / "scene.yaml").write_text(SCENE)
    (d / "scene_typo.yaml").write_text(SCENE.replace("test_points:", "testpoints:"))
    (d / "scene_latin1.yaml").write_bytes(SCENE.replace("# The", "# Salle \xe9 - the").encode("latin-1"))
    (d / "scene_flipped.yaml").write_text(SCENE.replace("[4.5, 3.0, 4.52, 7.7]", "[4.52, 3.0, 4.5, 7.7]"))
    (d / "scene_deep.yaml").write_text("walls: " + "[" * 200 + "]" * 200 + "\n")
    (d / "lidar.yaml").write_text(LIDAR)
    (d / "lidar_min_above_max.yaml").write_text(LIDAR + "min_range_m: 50.0\nmax_range_m: 20.0\n")
    (d / "lidar_nan.yaml").write_text(LIDAR + "range_noise_m: .nan\n")
    (d / "lidar_no_rings.yaml").write_text("elevations_deg: []\n")
    (d / "through_wall.yaml").write_text("path:\n  via:\n    - {x: 2.5, y: 5.0, speed_m_s: 8.0}\n"
                                         "    - {x: 7.5, y: 5.0, speed_m_s: 8.0}\n")  # fmt: skip
    (d / "one_via.yaml").write_text("path:\n  via:\n    - {x: 2.5, y: 5.0, speed_m_s: 1.0}\n")
    # Outputs in the way: a file where a folder should be, earlier results, a folder holding a foreign file.
    (d / "file.txt").write_text("a file, not a folder\n")
    (d / "taken.pcd").write_bytes(raw)
    (d / "results").mkdir()
    (d / "results" / "summary.md").write_text("earlier results\n")
    (d / "site").mkdir()
    (d / "site" / "notes.txt").write_text("the site's own notes\n")
    (d / "no_scans").mkdir()
    (d / "fake.mcap").write_text("not a bag\n")


@dataclass(frozen=True)
class Row:
    command: str
    bad_input: str
    line: str
    fragment: str


def _cells(line: str) -> list[str]:
    """The cells of a Markdown table row (a ``|`` inside backticks is text, not a border)."""
    cells, cell, code = [], "", False
    for ch in line.strip().strip("|"):
        if ch == "`":
            code = not code
        if ch == "|" and not code:
            cells.append(cell.strip())
            cell = ""
        else:
            cell += ch
    return [*cells, cell.strip()]


def _code(cell: str) -> str:
    m = re.fullmatch(r"`(.+)`", cell)
    assert m, f"expected a cell in backticks, got {cell!r}"
    return m.group(1)


def table_rows() -> list[Row]:
    """The rows of the section's table, from the document."""
    text = DOC.read_text(encoding="utf-8")
    assert SECTION in text, f"{DOC} has no section {SECTION!r}"
    section = text.split(SECTION, 1)[1].split("\n## ", 1)[0]
    lines = [ln for ln in section.splitlines() if ln.startswith("|")]
    rows = []
    for ln in lines[2:]:  # past the head and the rule
        command, bad, line, fragment = _cells(ln)
        rows.append(Row(command.strip("`"), bad, _code(line), _code(fragment)))
    return rows


ROWS = table_rows()


def _commands() -> set[str]:
    """Every command of the app, a group's commands by their group's name (``experiment``)."""
    names = {c.name or (c.callback.__name__ if c.callback else "") for c in app.registered_commands}
    names |= {g.name for g in app.registered_groups if g.name}
    return names


def test_the_table_has_rows_for_every_command() -> None:
    assert _commands() - {r.command for r in ROWS} == set()
    assert {r.command for r in ROWS} <= _commands()
    assert len({r.line for r in ROWS}) == len(ROWS), "two rows with the same command line"


@pytest.fixture(scope="module")
def fixture_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("reliability") / "fixture"
    folder.mkdir()
    write_fixture(folder)
    return folder


def _state(folder: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(folder)): (p.lstat().st_size, p.lstat().st_mtime_ns) for p in folder.rglob("*")}


@pytest.mark.parametrize("row", ROWS, ids=[f"{r.command}: {r.bad_input}" for r in ROWS])
def test_row(row: Row, fixture_folder: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
             capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    args = shlex.split(row.line)
    assert args[0] == "plan2pcd" and row.command in args[1:3], f"the row's command line is not {row.command}"
    monkeypatch.chdir(fixture_folder)
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # a crash log, if any, lands here and not in the fixture
    before = _state(fixture_folder)
    code = main(args[1:])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 1, err
    assert len(lines) == 1 and lines[0].startswith("plan2pcd: error: "), err
    assert "Traceback" not in err and "this is a bug" not in err, err
    assert row.fragment in lines[0], f"expected {row.fragment!r} in {lines[0]!r}"
    assert _state(fixture_folder) == before, "the row changed the fixture folder"
