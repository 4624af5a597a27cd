"""Ink classes on a synthetic drawing: each kind of ink is drawn where it is known, and must land in its class."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt
import pytest

from plan2pcd.drawing.classify import InkClasses, InkClassParams, classify_ink
from plan2pcd.errors import ParameterError
from plan2pcd.modes import InkClass

MPP = 0.02  # metres per pixel: 1:100 at 127 dpi
Mask = npt.NDArray[np.uint8]


def px(m: float) -> int:
    return round(m / MPP)


def _double_line(img: Mask, a: tuple[float, float], b: tuple[float, float], thickness_m: float) -> None:
    """A wall from a to b (metres, pixel frame) drawn as two 1 px lines ``thickness_m`` apart."""
    ax, ay = a
    bx, by = b
    length = math.hypot(bx - ax, by - ay)
    nx, ny = -(by - ay) / length * thickness_m / 2, (bx - ax) / length * thickness_m / 2
    for s in (-1, 1):
        p0 = (px(ax + s * nx), px(ay + s * ny))
        p1 = (px(bx + s * nx), px(by + s * ny))
        cv2.line(img, p0, p1, 1, 1, cv2.LINE_8)


def _drawing() -> tuple[Mask, dict[str, Mask]]:
    """A 32 x 22 m sheet: a room of double-line walls, and one of each other kind of ink; the mask of each."""
    h, w = px(22), px(32)
    parts: dict[str, Mask] = {}

    def part(name: str) -> Mask:
        parts[name] = np.zeros((h, w), np.uint8)
        return parts[name]

    room = part("walls_020")  # a 12 x 9 m room, walls 0.2 m thick, a door opening of 1 m in its bottom wall
    _double_line(room, (2, 2), (14, 2), 0.2)
    _double_line(room, (14, 2), (14, 11), 0.2)
    _double_line(room, (14, 11), (9, 11), 0.2)
    _double_line(room, (8, 11), (2, 11), 0.2)
    _double_line(room, (2, 11), (2, 2), 0.2)
    thick = part("walls_040")  # a second room beside it, walls 0.4 m thick
    _double_line(thick, (17, 2), (29, 2), 0.4)
    _double_line(thick, (29, 2), (29, 10), 0.4)
    _double_line(thick, (29, 10), (17, 10), 0.4)
    _double_line(thick, (17, 10), (17, 2), 0.4)
    angled = part("wall_angled")  # a free wall at 30 degrees, 0.25 m thick
    _double_line(angled, (18, 13), (18 + 6 * math.cos(math.radians(30)), 13 + 6 * math.sin(math.radians(30))), 0.25)
    door = part("door")  # a 0.9 m leaf and its swing arc, hinged at the end of the opening
    cv2.line(door, (px(8), px(11.2)), (px(8), px(12.1)), 1, 1)
    cv2.ellipse(door, (px(8), px(11.2)), (px(0.9), px(0.9)), 0, 0, 90, 1, 1)
    dim = part("dimension")  # a 12 m dimension line under the room with 45 degree ticks, its number above it
    y = px(0.8)
    cv2.line(dim, (px(2), y), (px(14), y), 1, 1)
    for x in (px(2), px(14)):
        cv2.line(dim, (x - px(0.15), y + px(0.15)), (x + px(0.15), y - px(0.15)), 1, 1)
        cv2.line(dim, (x, y - px(0.2)), (x, y + px(0.2)), 1, 1)
    number = part("number")
    cv2.putText(number, "12.00", (px(7.2), px(0.6)), cv2.FONT_HERSHEY_SIMPLEX, 0.8, 1, 1)
    text = part("text")  # a room name inside the room
    cv2.putText(text, "STORE ROOM", (px(5), px(6)), cv2.FONT_HERSHEY_SIMPLEX, 0.9, 1, 1)
    dashed = part("dashed")  # a hidden edge: 0.3 m dashes 0.15 m apart over 8 m
    for x0 in np.arange(3.0, 11.0, 0.45):
        cv2.line(dashed, (px(x0), px(16)), (px(x0 + 0.3), px(16)), 1, 1)
    pillar = part("column")  # a free-standing 0.4 m pillar, filled
    pillar[px(8) : px(8.4), px(11) : px(11.4)] = 1
    table = part("furniture")  # a 0.8 x 0.5 m table outline in the room
    cv2.rectangle(table, (px(4), px(8)), (px(4.8), px(8.5)), 1, 1)
    ink = np.zeros((h, w), np.uint8)
    for m in parts.values():
        ink |= m
    return ink, parts


@pytest.fixture(scope="module")
def classified() -> tuple[InkClasses, dict[str, Mask]]:
    ink, parts = _drawing()
    return classify_ink(ink, MPP), parts


def _share(res: InkClasses, part: Mask, cls: InkClass) -> float:
    on = part > 0
    return float((res.labels[on] == cls.code).mean())


@pytest.mark.parametrize(
    ("name", "cls", "least"),
    [
        ("walls_020", InkClass.WALL, 0.95),
        ("walls_040", InkClass.WALL, 0.95),
        ("wall_angled", InkClass.WALL, 0.9),
        ("door", InkClass.DOOR, 0.6),
        ("dimension", InkClass.DIMENSION, 0.9),
        ("number", InkClass.TEXT, 0.9),
        ("text", InkClass.TEXT, 0.9),
        ("dashed", InkClass.DASHED, 0.9),
        ("column", InkClass.COLUMN, 0.95),
        ("furniture", InkClass.FURNITURE, 0.95),
    ],
)
def test_each_kind_of_ink_lands_in_its_class(
    classified: tuple[InkClasses, dict[str, Mask]], name: str, cls: InkClass, least: float
) -> None:
    res, parts = classified
    assert _share(res, parts[name], cls) >= least, {c.value: _share(res, parts[name], c) for c in InkClass}


@pytest.mark.parametrize("name", ["dimension", "number", "text", "dashed", "furniture", "door"])
def test_annotation_and_furniture_never_become_walls(classified: tuple[InkClasses, dict[str, Mask]],
                                                     name: str) -> None:  # fmt: skip
    res, parts = classified
    assert _share(res, parts[name], InkClass.WALL) == 0.0


def test_double_lines_are_filled_between_and_counted(classified: tuple[InkClasses, dict[str, Mask]]) -> None:
    res, _ = classified
    # The paper inside the 0.2 m wall's two lines is wall; the room's inside is not.
    assert res.labels[px(2), px(6)] == InkClass.WALL.code
    assert res.labels[px(6.5), px(8)] == 0
    assert res.paired_fill_px > 0
    counts = res.counts_by_name()
    assert set(counts) == {c.value for c in InkClass}
    assert counts["wall"] == int((res.labels == InkClass.WALL.code).sum())
    walls = res.mask()
    assert walls.dtype == np.uint8 and set(np.unique(walls)) <= {0, 1}
    np.testing.assert_array_equal(walls, np.isin(res.labels, [1, 2]).astype(np.uint8))


def test_every_ink_pixel_gets_a_class_and_paper_stays_paper_outside_walls() -> None:
    ink, _ = _drawing()
    res = classify_ink(ink, MPP)
    assert (res.labels[ink > 0] > 0).all()
    outside = (ink == 0) & (res.labels > 0)
    assert (res.labels[outside] == InkClass.WALL.code).all()  # only the fill between double lines


@pytest.mark.parametrize("factor", [1, 3])
def test_finer_drawings_give_the_same_classes(factor: int) -> None:
    """The same sheet scanned three times finer is judged at the same work resolution."""
    ink, parts = _drawing()
    fine = cv2.resize(ink, None, fx=factor, fy=factor, interpolation=cv2.INTER_NEAREST)
    res = classify_ink(fine, MPP / factor)
    wall = cv2.resize(parts["walls_020"], None, fx=factor, fy=factor, interpolation=cv2.INTER_NEAREST)
    dim = cv2.resize(parts["dimension"], None, fx=factor, fy=factor, interpolation=cv2.INTER_NEAREST)
    assert _share(res, wall, InkClass.WALL) >= 0.9
    assert _share(res, dim, InkClass.WALL) == 0.0


def test_empty_ink_and_bad_parameters() -> None:
    res = classify_ink(np.zeros((40, 50), np.uint8), MPP)
    assert res.counts == {} and not res.labels.any()
    with pytest.raises(ParameterError, match="uint8 ink mask"):
        classify_ink(np.zeros((4, 4), np.float32), MPP)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="metres per pixel"):
        classify_ink(np.zeros((4, 4), np.uint8), 0.0)
    with pytest.raises(ParameterError, match="max_wall_thickness_m"):
        InkClassParams(max_wall_thickness_m=-1.0)


def test_counts_and_masks_agree_with_the_labels_on_a_sheet_of_cut_cells() -> None:
    """A sheet whose size is no multiple of the work reduction (cut cells at its right and bottom edges): the
    counts are the pixels of each class in the label image, and a mask of classes whose codes are not
    consecutive is the label image's pixels of those classes."""
    ink, _ = _drawing()
    fine = cv2.resize(ink, None, fx=3, fy=3, interpolation=cv2.INTER_NEAREST)[:-4, :-7]
    res = classify_ink(np.ascontiguousarray(fine), MPP / 3)
    assert res.work_px == 6 and fine.shape[0] % 6 and fine.shape[1] % 6
    assert (res.labels[fine > 0] > 0).all()
    for cls in InkClass:
        assert res.counts.get(cls, 0) == int((res.labels == cls.code).sum()), cls
    chosen = [InkClass.WALL, InkClass.DOOR, InkClass.DASHED, InkClass.FURNITURE]
    expected = np.isin(res.labels, [c.code for c in chosen]).astype(np.uint8)
    np.testing.assert_array_equal(res.mask(chosen), expected)
    assert not res.mask([InkClass.WINDOW]).any() and not res.mask([]).any()
    # into an array of the caller's (the ink mask the classes came from): the same masks, in that array
    reused = fine.copy()
    assert res.mask(chosen, out=reused) is reused
    np.testing.assert_array_equal(reused, expected)
    assert res.mask([InkClass.WINDOW], out=reused) is reused and not reused.any()
    with pytest.raises(ParameterError, match="uint8 array"):
        res.mask(chosen, out=np.zeros((4, 4), np.uint8))


def _poche_room() -> tuple[Mask, dict[str, Mask]]:
    """A 10 x 8 m room of filled walls 0.25 m thick: in its bottom wall a 1.5 m window drawn as three thin lines
    (both faces and the glass) and a 1.0 m door opening with one threshold line; in its right wall a 1.2 m window
    of two lines."""
    h, w = px(11), px(14)
    ink = np.zeros((h, w), np.uint8)
    parts = {name: np.zeros((h, w), np.uint8) for name in ("walls", "window_h", "window_v", "threshold")}
    t = 0.25
    x0, y0, x1, y1 = 2.0, 1.5, 12.0, 9.5

    def fill(name: str, a: float, b: float, c: float, d: float) -> None:
        cv2.rectangle(parts[name], (px(a), px(b)), (px(c) - 1, px(d) - 1), 1, -1)

    fill("walls", x0, y0, x1, y0 + t)  # top
    fill("walls", x0, y0, x0 + t, y1)  # left
    fill("walls", x0, y1 - t, 4.0, y1)  # bottom, up to the window at x 4.0 .. 5.5
    fill("walls", 5.5, y1 - t, 7.0, y1)  # ... between the window and the door at x 7.0 .. 8.0
    fill("walls", 8.0, y1 - t, x1, y1)  # ... after the door
    fill("walls", x1 - t, y0, x1, 4.0)  # right, up to the window at y 4.0 .. 5.2
    fill("walls", x1 - t, 5.2, x1, y1)
    for y in (y1 - t, y1 - t / 2, y1 - px(0.02) * MPP):
        cv2.line(parts["window_h"], (px(4.0), px(y)), (px(5.5) - 1, px(y)), 1, 1)
    for x in (x1 - t, x1 - px(0.02) * MPP):
        cv2.line(parts["window_v"], (px(x), px(4.0)), (px(x), px(5.2) - 1), 1, 1)
    cv2.line(parts["threshold"], (px(7.0), px(y1 - t / 2)), (px(8.0) - 1, px(y1 - t / 2)), 1, 1)
    for m in parts.values():
        ink |= m
    return ink, parts


def test_windows_are_thin_lines_across_a_gap_in_a_solid_wall() -> None:
    ink, parts = _poche_room()
    res = classify_ink(ink, MPP)
    assert _share(res, parts["walls"], InkClass.WALL) >= 0.98
    for name in ("window_h", "window_v"):
        assert _share(res, parts[name], InkClass.WINDOW) >= 0.8, {c.value: _share(res, parts[name], c)
                                                                  for c in InkClass}  # fmt: skip
    assert _share(res, parts["threshold"], InkClass.WINDOW) == 0.0  # one line across a gap is no window
    assert res.counts[InkClass.WINDOW] == int((res.labels == InkClass.WINDOW.code).sum())


def test_a_window_is_wall_below_the_sill_and_above_the_head_in_the_map(tmp_path: Path) -> None:
    from plan2pcd import build_map

    ink, _ = _poche_room()
    cv2.imwrite(str(tmp_path / "plan.png"), np.where(ink > 0, 0, 255).astype(np.uint8))
    res = build_map(tmp_path / "plan.png", metres_per_pixel=MPP, gap_m=0.1, ink="classify", sill_m=0.9, head_m=2.1,
                    height_m=3.0, walls="fill")  # fmt: skip
    assert res.report.figures["ink_classes_px"]["window"] > 0
    pts = res.points
    # The drawing's pixel frame: x right from the left edge, y up from the bottom edge (11 m high).
    x, y, z = pts[:, 0], pts[:, 1], pts[:, 2]
    window = (x > 4.2) & (x < 5.3) & (y > 11 - 9.5) & (y < 11 - 9.25)
    wall = (x > 5.7) & (x < 6.8) & (y > 11 - 9.5) & (y < 11 - 9.25)
    assert window.sum() > 20 and wall.sum() > 20
    assert not ((z[window] > 0.95) & (z[window] < 2.05)).any()  # nothing between the sill and the head
    assert ((z[wall] > 0.95) & (z[wall] < 2.05)).any()  # the wall beside it is whole
    assert z[window].max() > 2.5 and z[window].min() < 0.5


def test_the_drawings_building_for_simulated_scans_has_the_window_too(tmp_path: Path) -> None:
    # assess and recommend-gap simulate scans in the drawing's building: the window is open between sill and head.
    from plan2pcd import build_map
    from plan2pcd.evaluation.assess import floor_places

    ink, _ = _poche_room()
    cv2.imwrite(str(tmp_path / "plan.png"), np.where(ink > 0, 0, 255).astype(np.uint8))
    res = build_map(tmp_path / "plan.png", metres_per_pixel=MPP, gap_m=0.1, ink="classify", height_m=3.0)
    _, (v, f) = floor_places(res.recipe, 2.0, 0.5)
    tri = v[f]
    centre = tri.mean(axis=1)
    window = (centre[:, 0] > 4.2) & (centre[:, 0] < 5.3) & (centre[:, 1] > 11 - 9.5) & (centre[:, 1] < 11 - 9.25)
    wall = (centre[:, 0] > 5.7) & (centre[:, 0] < 6.8) & (centre[:, 1] > 11 - 9.5) & (centre[:, 1] < 11 - 9.25)
    walls_z = tri[window][:, :, 2]
    assert window.any() and wall.any()
    spans = [(float(t.min()), float(t.max())) for t in walls_z if t.max() - t.min() > 0.05]  # the vertical faces
    assert spans and all(hi <= 0.9 + 1e-6 or lo >= 2.1 - 1e-6 for lo, hi in spans), spans
    assert any(t[:, 2].max() - t[:, 2].min() > 2.5 for t in tri[wall])  # the wall beside it reaches the top
