"""Ink classes with heights: a coloured drawing whose walls, window, door, furniture and machine are known, built
into a map where each class stands at its own heights."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt
import pytest

from plan2pcd import BuildRecipe, build_map, load_recipe
from plan2pcd.drawing.colours import parse_classes
from plan2pcd.drawing.survey import wall_model
from plan2pcd.errors import DrawingError, InputError, ParameterError
from plan2pcd.geometry.calibration import PixelToMap
from plan2pcd.modes import MapClass
from plan2pcd.pipeline.build import BuildResult

MPP = 0.02
H_PX, W_PX = 400, 600  # 8 x 12 m
Rect = tuple[int, int, int, int]  # x0, y0, x1, y1 in pixels, end exclusive
GREY, WINDOW, DOOR, BLACK, MACHINE = (128, 128, 128), (0, 160, 255), (255, 0, 0), (0, 0, 0), (200, 0, 200)
WALLS_PX: list[Rect] = [(50, 50, 550, 60), (50, 340, 550, 350), (50, 50, 60, 350), (540, 50, 550, 350)]
WINDOW_PX: Rect = (200, 50, 300, 60)  # 2 m of the north wall
DOOR_PX: Rect = (400, 340, 450, 350)  # 1 m of the south wall
TABLE_PX: Rect = (125, 150, 175, 180)  # 1 x 0.6 m
MACHINE_PX: Rect = (350, 150, 425, 200)  # 1.5 x 1 m
CLASSES = {"walls": GREY, "windows": WINDOW, "doors": DOOR, "furniture": BLACK, "machines": MACHINE}
HEIGHTS = {"height_m": 3.0, "furniture_height_m": 0.7, "machine_height_m": 1.6, "sill_m": 0.9, "head_m": 2.1}


def _paint(img: npt.NDArray[np.uint8], r: Rect, rgb: tuple[int, int, int]) -> None:
    img[r[1] : r[3], r[0] : r[2]] = rgb[::-1]  # BGR


def _drawing(path: Path, table: bool = True) -> Path:
    img = np.full((H_PX, W_PX, 3), 255, np.uint8)
    for r in WALLS_PX:
        _paint(img, r, GREY)
    _paint(img, WINDOW_PX, WINDOW)  # across the wall
    _paint(img, DOOR_PX, DOOR)
    if table:
        _paint(img, TABLE_PX, BLACK)
    _paint(img, MACHINE_PX, MACHINE)
    cv2.imwrite(str(path), img)
    return path


@pytest.fixture
def plan(tmp_path: Path) -> Path:
    return _drawing(tmp_path / "plan.png")


def _options(**more: Any) -> dict[str, Any]:
    return {"metres_per_pixel": MPP, "gap_m": 0.1, "classes": {MapClass(k): v for k, v in CLASSES.items()},
            **HEIGHTS, **more}  # fmt: skip


def _in(res: BuildResult, r: Rect) -> npt.NDArray[np.float64]:
    """The map points whose position lies on the pixels of ``r``."""
    uv = res.pixel_to_map.inverse(res.points[:, :2])
    on = (uv[:, 0] >= r[0]) & (uv[:, 0] <= r[2]) & (uv[:, 1] >= r[1]) & (uv[:, 1] <= r[3])
    return res.points[on]


def _z_range(points: npt.NDArray[np.float64]) -> tuple[float, float]:
    assert len(points), "no points in the region"
    return round(float(points[:, 2].min()), 4), round(float(points[:, 2].max()), 4)


@pytest.mark.parametrize("ink", ["all", "classify"])
@pytest.mark.parametrize("walls", ["fill", "outline"])
def test_each_class_stands_at_its_heights(plan: Path, ink: str, walls: str) -> None:
    res = build_map(plan, **_options(ink=ink, walls=walls))
    assert _z_range(_in(res, TABLE_PX)) == (0.0, HEIGHTS["furniture_height_m"])
    assert _z_range(_in(res, MACHINE_PX)) == (0.0, HEIGHTS["machine_height_m"])
    west_wall = _in(res, WALLS_PX[2])
    assert _z_range(west_wall) == (0.0, HEIGHTS["height_m"])
    window = _in(res, (WINDOW_PX[0] + 2, WINDOW_PX[1], WINDOW_PX[2] - 2, WINDOW_PX[3]))
    z = window[:, 2]
    assert _z_range(window) == (0.0, HEIGHTS["height_m"])
    assert not ((z > HEIGHTS["sill_m"] + 1e-6) & (z < HEIGHTS["head_m"] - 1e-6)).any()  # the glass is open
    assert np.isclose(z, HEIGHTS["sill_m"], atol=1e-6).any() and np.isclose(z, HEIGHTS["head_m"], atol=1e-6).any()
    assert len(_in(res, (DOOR_PX[0] + 2, DOOR_PX[1], DOOR_PX[2] - 2, DOOR_PX[3]))) == 0  # the door is open
    classes = res.report.figures["classes"]
    assert set(classes) == {"wall", "window", "furniture", "machine"}
    assert classes["window"]["z_m"] == [[0.0, 0.9], [2.1, 3.0]]
    assert classes["furniture"]["z_m"] == [[0.0, 0.7]]
    assert sum(c["points"] for c in classes.values()) == res.report.figures["points"]


def test_furniture_by_shape_is_kept_at_its_height(tmp_path: Path) -> None:
    img = np.full((H_PX, W_PX, 3), 255, np.uint8)
    for r in WALLS_PX:
        _paint(img, r, BLACK)
    cv2.rectangle(img, (125, 150), (165, 175), (0, 0, 0), 1)  # a 0.8 x 0.5 m table outline, black like the walls
    cv2.imwrite(str(tmp_path / "plan.png"), img)
    common: dict[str, Any] = {"metres_per_pixel": MPP, "gap_m": 0.1, "ink": "classify", "walls": "fill"}
    dropped = build_map(tmp_path / "plan.png", **common)
    assert len(_in(dropped, (127, 152, 163, 173))) == 0
    kept = build_map(tmp_path / "plan.png", **common, keep=["furniture"], furniture_height_m=0.8)
    assert _z_range(_in(kept, (123, 148, 167, 177))) == (0.0, 0.8)
    assert _z_range(_in(kept, WALLS_PX[2])) == (0.0, 3.0)


def test_survey_model_extrudes_each_class_to_its_height() -> None:
    walls = np.zeros((H_PX, W_PX), np.uint8)
    walls[50:60, 50:550] = 1
    counter = np.zeros_like(walls)
    counter[150:180, 125:175] = 1
    to_map = PixelToMap(MPP, (0.0, float(H_PX)))
    v, _, occ, cell = wall_model(walls, to_map, (0, 0), 0.0, 3.0, None, [(counter, [(0.0, 0.8)])])
    uv = to_map.inverse(v[:, :2])
    on_counter = (uv[:, 0] >= 123) & (uv[:, 0] <= 177) & (uv[:, 1] >= 148) & (uv[:, 1] <= 182)  # cells of 2 px
    on_wall = (uv[:, 1] >= 50) & (uv[:, 1] <= 60)
    assert v[on_counter, 2].max() == pytest.approx(0.8) and v[on_wall, 2].max() == pytest.approx(3.0)
    assert occ[int(160 // cell), int(150 // cell)] > 0  # the counter is in the way of the survey's poses


def test_survey_sees_a_counter_as_a_counter(plan: Path) -> None:
    pytest.importorskip("open3d")
    res = build_map(plan, **_options(walls="survey", survey_spacing_m=3.0))
    table = _in(res, (TABLE_PX[0] - 3, TABLE_PX[1] - 3, TABLE_PX[2] + 3, TABLE_PX[3] + 3))
    assert _z_range(table)[1] <= HEIGHTS["furniture_height_m"] + 0.05
    assert res.points[:, 2].max() > 2.5  # the walls go to the top
    assert res.report.figures["classes"]["furniture"]["points"] > 0


def test_faces_sees_the_wall_above_a_counter_against_it(tmp_path: Path) -> None:
    """--walls faces: a counter (furniture, 0.7 m) stands against the north wall. The wall's face behind it is
    hidden up to the counter's top and seen above it; elsewhere the wall's face stands from the floor; the back
    of the wall is nowhere; the counter's front stands to its own top. Outline keeps the face behind it whole."""
    img = np.asarray(cv2.imread(str(_drawing(tmp_path / "plan.png"))), dtype=np.uint8)
    counter: Rect = (70, 60, 120, 90)  # 1 x 0.6 m, touching the north wall's inner face (row 60)
    _paint(img, counter, BLACK)
    cv2.imwrite(str(tmp_path / "plan.png"), img)
    res = build_map(tmp_path / "plan.png", **_options(walls="faces"))
    behind = _in(res, (counter[0] + 4, 55, counter[2] - 4, 60))  # the wall's inner half behind the counter
    levels = np.unique(behind[:, 2])
    assert levels.min() > HEIGHTS["furniture_height_m"] and levels.max() == pytest.approx(HEIGHTS["height_m"])
    assert len(levels) >= (HEIGHTS["height_m"] - HEIGHTS["furniture_height_m"]) / 0.1 - 1  # every level above
    beside = _in(res, (330, 55, 520, 60))  # the same face, with nothing in front of it
    assert _z_range(beside) == (0.0, HEIGHTS["height_m"])
    assert len(_in(res, (60, 50, 540, 52))) == 0  # the wall's outer face, all along
    front = _in(res, (counter[0] + 4, 87, counter[2] - 4, 90))
    assert _z_range(front) == (0.0, HEIGHTS["furniture_height_m"])
    fig = res.report.figures
    # 1 m of wall at gap 0.1, less the cells at the counter's ends, which see the room past its corners
    assert 7 <= fig["faces_above_furniture_points"] <= 10
    # the wall points above the counter are wall points in 2D once (in the report and the result)
    uv = res.pixel_to_map.inverse(res.wall_points_xy)
    on = (uv[:, 0] >= counter[0] + 4) & (uv[:, 0] <= counter[2] - 4) & (uv[:, 1] >= 55) & (uv[:, 1] <= 60)
    assert on.sum() == len(behind) // len(levels)
    # outline keeps every face: the wall's face behind the counter too, from the floor to the top
    outline = build_map(tmp_path / "plan.png", **_options(walls="outline"))
    assert _z_range(_in(outline, (counter[0] + 4, 55, counter[2] - 4, 60))) == (0.0, HEIGHTS["height_m"])


def test_recipe_rebuilds_the_same_bytes(plan: Path, tmp_path: Path) -> None:
    first = build_map(plan, tmp_path / "a.pcd", **_options(ink="classify"))
    assert first.recipe_path is not None
    recipe = load_recipe(first.recipe_path)
    assert recipe.preprocess.classes[MapClass.WINDOWS] == WINDOW and recipe.extrusion.sill_m == 0.9
    build_map(recipe, tmp_path / "b.pcd")
    assert (tmp_path / "a.pcd").read_bytes() == (tmp_path / "b.pcd").read_bytes()
    changed = recipe.with_options(classes={MapClass.WALLS: GREY})  # a plain dict field is replaced, not merged
    assert changed.preprocess.classes == {MapClass.WALLS: GREY}


def test_a_colour_without_ink_names_the_nearest_colours(plan: Path) -> None:
    with pytest.raises(InputError) as err:
        build_map(plan, **_options(classes={MapClass.WALLS: GREY, MapClass.MACHINES: (0, 250, 0)}))
    text = str(err.value)
    assert "\n" not in text
    assert "class machines (#00fa00" in text and "nearest to it: " in text
    assert "#00a0ff (1,000 px" in text  # the window's colour, nearest to that green, with its pixels


def test_conflicting_classes_name_both() -> None:
    with pytest.raises(ParameterError, match=r"class walls is given twice, as #808080 and #000000"):
        parse_classes(["walls=#808080", "furniture=#c800c8", "walls=#000000"])
    with pytest.raises(ParameterError, match=r"expected --class NAME=#RRGGBB with NAME one of walls, columns"):
        parse_classes(["chairs=#000000"])
    with pytest.raises(ParameterError, match=r"classes walls \(#808080\) and furniture \(#828080\) have colours 2 "
                                             r"apart, within the colour tolerance 60"):  # fmt: skip
        BuildRecipe.create("plan.png", metres_per_pixel=MPP, classes={"walls": GREY, "furniture": (130, 128, 128)})
    with pytest.raises(ParameterError, match=r"wall_color and classes do not go together"):
        BuildRecipe.create("plan.png", metres_per_pixel=MPP, wall_color=GREY, classes={"walls": GREY})
    with pytest.raises(ParameterError, match=r"head \(0.8 m\) must be above its sill \(0.9 m\)"):
        BuildRecipe.create("plan.png", metres_per_pixel=MPP, head_m=0.8)
    with pytest.raises(ParameterError, match=r"machine: windows and machines are always in the map"):
        BuildRecipe.create("plan.png", metres_per_pixel=MPP, ink="classify", keep=["machine"])


def test_no_wall_class_says_which_classes_were_found(tmp_path: Path) -> None:
    img = np.full((H_PX, W_PX, 3), 255, np.uint8)
    _paint(img, TABLE_PX, BLACK)
    _paint(img, MACHINE_PX, MACHINE)
    cv2.imwrite(str(tmp_path / "plan.png"), img)
    classes = {MapClass.FURNITURE: BLACK, MapClass.MACHINES: MACHINE}
    with pytest.raises(DrawingError, match=r"found no walls or columns in the ink \(classes found: furniture "
                                           r"1,500 px, machine 3,750 px\)"):  # fmt: skip
        build_map(tmp_path / "plan.png", metres_per_pixel=MPP, classes=classes)


def test_classify_stops_where_walls_are_a_sliver_of_the_ink(tmp_path: Path) -> None:
    """A sheet of text with one short wall: --ink classify keeps under 15 % of the ink and stops, naming the
    share and the classes; --keep text (the text kept as wall) and --ink all build it."""
    img = np.full((H_PX, W_PX), 255, np.uint8)
    for row in range(30, H_PX - 10, 40):  # 0.8 m apart: rows of letters, not a block of ink
        cv2.putText(img, "ROOM 101 OFFICE 12.5 m2", (10, row), cv2.FONT_HERSHEY_SIMPLEX, 0.6, 0, 1)
    img[200:206, 250:300] = 0  # a 1 x 0.12 m wall
    cv2.imwrite(str(tmp_path / "text.png"), img)
    with pytest.raises(DrawingError, match=r"^--ink classify took only \d+\.\d% of the ink as walls or columns "
                                           r"\(classes found: .*text [\d,]+ px.*\): expected a drawing whose walls "
                                           r"are at least 15% of its ink"):  # fmt: skip
        build_map(tmp_path / "text.png", metres_per_pixel=MPP, ink="classify", walls="fill")
    assert len(build_map(tmp_path / "text.png", metres_per_pixel=MPP, ink="classify", walls="fill",
                         keep=["text"]).points)  # fmt: skip
    assert len(build_map(tmp_path / "text.png", metres_per_pixel=MPP, walls="fill").points)


def test_command_line_classes_and_heights(plan: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from plan2pcd.cli import main

    args = ["build", str(plan), "--metres-per-pixel", "0.02", "--gap", "0.1", "-o", str(tmp_path / "m.pcd"),
            "--machine-height", "1.6", "--sill", "0.9", "--head", "2.1", "--furniture-height", "0.7"]  # fmt: skip
    for name, rgb in CLASSES.items():
        args += ["--class", f"{name}=#{rgb[0]:02x}{rgb[1]:02x}{rgb[2]:02x}"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "machine" in out and "z 0..1.6 m" in out and "z 0..0.9, 2.1..3 m" in out
    assert main(["build", str(plan), "--metres-per-pixel", "0.02", "--class", "walls=#808080",
                 "--class", "walls=#000000"]) == 1  # fmt: skip
    assert "class walls is given twice, as #808080 and #000000" in capsys.readouterr().err
