"""Maps from DXF files, PDF pages and IFC models through ``build_map``: points on the true geometry, classes at
their heights, the same map from the same plan in any format, recipes that rebuild byte for byte."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt
import pymupdf
import pytest
from ezdxf.filemanagement import new as new_dxf
from scipy.spatial import cKDTree

from plan2pcd import build_map
from plan2pcd.errors import DrawingError
from plan2pcd.modes import MapClass
from plan2pcd.recipe.model import load_recipe
from tests.conftest import SHARED_DATA
from tests.helpers import draw_walls

FloatArray = npt.NDArray[np.float64]
GAP = 0.2
# A 10 x 6 m room of 0.2 m double-line walls (metres); a window in the south wall, a round column inside.
OUTER = [(0.0, 0.0), (10.0, 0.0), (10.0, 6.0), (0.0, 6.0)]
INNER = [(0.2, 0.2), (9.8, 0.2), (9.8, 5.8), (0.2, 5.8)]
WINDOW = ((4.0, 0.1), (6.0, 0.1))
COLUMN = ((5.0, 3.0), 0.2)  # centre, radius
DOOR_ARC = ((8.0, 5.8), 0.9)


def _segments(ring: list[tuple[float, float]]) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    return [(ring[i], ring[(i + 1) % len(ring)]) for i in range(len(ring))]


def _dist_to_segments(xy: FloatArray, segs: list[tuple[tuple[float, float], tuple[float, float]]]) -> FloatArray:
    best = np.full(len(xy), np.inf)
    for a, b in segs:
        pa, ba = xy - np.asarray(a), np.asarray(b) - np.asarray(a)
        t = np.clip(pa @ ba / (ba @ ba), 0, 1)
        best = np.minimum(best, np.linalg.norm(pa - t[:, None] * ba, axis=1))
    return best


def make_dxf(path: Path, unit: float = 1000.0, insunits: int = 4) -> Path:
    """The room in a DXF of ``unit`` drawing units per metre: the walls on A-WALL (the inner ring through a
    nested, scaled and mirrored block), the window on A-GLAZ, the column on S-COLS (a bulged LWPOLYLINE), a door
    arc on A-DOOR, text and a dimension-like line on A-ANNO."""
    doc = new_dxf("R2010", units=insunits)
    msp = doc.modelspace()

    def u(p: tuple[float, float]) -> tuple[float, float]:
        return (p[0] * unit, p[1] * unit)

    msp.add_lwpolyline([u(p) for p in OUTER], close=True, dxfattribs={"layer": "A-WALL"})
    # the inner ring, drawn at half size and mirrored in x inside a block, inserted scaled by (-2, 2)
    half = [(-x / 2, y / 2) for x, y in INNER]
    inner_block = doc.blocks.new("INNER_HALF")
    inner_block.add_lwpolyline([u(p) for p in half], close=True, dxfattribs={"layer": "0"})
    outer_block = doc.blocks.new("WRAP")
    outer_block.add_blockref("INNER_HALF", (0, 0), dxfattribs={"layer": "0", "xscale": -1.0})
    msp.add_blockref("WRAP", (0, 0), dxfattribs={"layer": "A-WALL", "xscale": 2.0, "yscale": 2.0})
    msp.add_line(u(WINDOW[0]), u(WINDOW[1]), dxfattribs={"layer": "A-GLAZ"})
    (cx, cy), r = COLUMN
    msp.add_lwpolyline([(u((cx - r, cy))[0], u((cx, cy))[1], 1), (u((cx + r, cy))[0], u((cx, cy))[1], 1)],
                       format="xyb", close=True, dxfattribs={"layer": "S-COLS"})  # fmt: skip
    msp.add_arc(u(DOOR_ARC[0]), DOOR_ARC[1] * unit, 180, 270, dxfattribs={"layer": "A-DOOR"})
    msp.add_text("OFFICE", dxfattribs={"layer": "A-ANNO-TEXT", "insert": u((3.0, 3.0)), "height": 0.3 * unit})
    msp.add_line(u((0.0, -1.0)), u((10.0, -1.0)), dxfattribs={"layer": "A-ANNO-DIMS"})
    doc.saveas(path)
    return path


WALL_SEGS = _segments(OUTER) + _segments(INNER)


def test_dxf_points_lie_on_the_true_walls(tmp_path: Path) -> None:
    res = build_map(make_dxf(tmp_path / "room.dxf"), gap_m=GAP, walls="outline")
    xy, z = res.points[:, :2], res.points[:, 2]
    (cx, cy), r = COLUMN
    d_col = np.abs(np.linalg.norm(xy - np.array([cx, cy]), axis=1) - r)
    d_win = _dist_to_segments(xy, [WINDOW])
    d = np.minimum(np.minimum(_dist_to_segments(xy, WALL_SEGS), d_col), d_win)
    assert d.max() < 1e-3 + 0.01  # on the lines (the column's arcs flattened within 1 cm)
    assert _dist_to_segments(xy, WALL_SEGS).min() < 1e-6
    window_only = (d_win < 1e-3) & (_dist_to_segments(xy, WALL_SEGS) > 0.05)
    assert window_only.any() and not ((z[window_only] > 0.9 + 1e-6) & (z[window_only] < 2.1 - 1e-6)).any()
    assert (d_col < 0.011).sum() > 0 and z[d_col < 0.011].max() == pytest.approx(3.0)
    # the door arc, the text and the dimension line are not built
    assert (xy[:, 1] < -0.5).sum() == 0
    arc_d = np.abs(np.linalg.norm(xy - np.array(DOOR_ARC[0]), axis=1) - DOOR_ARC[1])
    assert ((arc_d < 0.02) & (xy[:, 1] < 5.7) & (xy[:, 0] < 7.9)).sum() == 0
    # along every wall line, neighbours are at most a gap apart
    south = np.sort(xy[(np.abs(xy[:, 1]) < 1e-6) & (z == 0), 0])
    assert south[0] == pytest.approx(0.0) and south[-1] == pytest.approx(10.0) and np.diff(south).max() <= GAP + 1e-6
    src = res.report.figures["source"]
    assert src["format"] == "DXF" and src["metres_per_unit"] == pytest.approx(0.001)


def test_fill_fills_closed_walls_and_columns(tmp_path: Path) -> None:
    path = make_dxf(tmp_path / "room.dxf")
    fill = build_map(path, gap_m=GAP, walls="fill")
    outline = build_map(path, gap_m=GAP, walls="outline")
    xy = fill.wall_points_xy
    (cx, cy), r = COLUMN
    inside_col = np.linalg.norm(xy - np.array([cx, cy]), axis=1) < r - 0.05
    assert inside_col.any()  # the column is filled
    assert not (np.linalg.norm(outline.wall_points_xy - np.array([cx, cy]), axis=1) < r - 0.05).any()
    # the outer wall polygon is filled: points in the room's middle; the 0.2 m walls are the rings' lines
    assert ((xy[:, 0] > 2) & (xy[:, 0] < 8) & (xy[:, 1] > 2) & (xy[:, 1] < 4)).any()
    d = _dist_to_segments(xy, WALL_SEGS)
    assert d.max() < 1e-3 + GAP / 2 or ((xy[:, 0] >= 0) & (xy[:, 0] <= 10) & (xy[:, 1] >= 0) & (xy[:, 1] <= 6)).all()


def test_units_mm_and_m_give_the_same_map(tmp_path: Path) -> None:
    mm = build_map(make_dxf(tmp_path / "mm.dxf", 1000.0, 4), gap_m=GAP, walls="outline").points
    m = build_map(make_dxf(tmp_path / "m.dxf", 1.0, 6), gap_m=GAP, walls="outline").points
    assert len(mm) == len(m)
    assert cKDTree(m).query(mm)[0].max() < 1e-4
    given = build_map(make_dxf(tmp_path / "none.dxf", 1000.0, 0), gap_m=GAP, walls="outline", units="mm").points
    assert cKDTree(m).query(given)[0].max() < 1e-4


def test_origin_moves_the_map(tmp_path: Path) -> None:
    path = make_dxf(tmp_path / "room.dxf")
    base = build_map(path, gap_m=GAP, walls="outline").points
    moved = build_map(path, gap_m=GAP, walls="outline", origin=(2000.0, 1000.0)).points  # drawing units (mm)
    assert cKDTree(base - [2.0, 1.0, 0.0]).query(moved)[0].max() < 1e-4


def test_layer_classes_take_only_the_chosen_layers(tmp_path: Path) -> None:
    path = make_dxf(tmp_path / "room.dxf")
    # the dimension layer as walls: its line at y = -1 m is built; the glazing as plain wall: full height
    res = build_map(path, gap_m=GAP, walls="outline",
                    layers={MapClass.WALLS: ["A-ANNO-DIMS", "A-WALL", "A-GLAZ"]})  # fmt: skip
    xy, z = res.points[:, :2], res.points[:, 2]
    assert (np.abs(xy[:, 1] + 1.0) < 1e-6).sum() > 0
    win = (_dist_to_segments(xy, [WINDOW]) < 1e-3) & (_dist_to_segments(xy, WALL_SEGS) > 0.05)
    assert ((z[win] > 1.0) & (z[win] < 2.0)).any()
    with pytest.raises(DrawingError, match=r"no walls, columns, windows.*layers: .*A-WALL"):
        build_map(path, gap_m=GAP, layers={MapClass.ANNOTATION: ["*"]})


def test_dxf_recipe_rebuilds_byte_for_byte(tmp_path: Path) -> None:
    res = build_map(make_dxf(tmp_path / "room.dxf"), tmp_path / "room.pcd", gap_m=GAP, walls="outline",
                    floor=True, units="mm")  # fmt: skip
    assert res.recipe_path is not None
    build_map(load_recipe(res.recipe_path), tmp_path / "again.pcd")
    assert (tmp_path / "again.pcd").read_bytes() == (tmp_path / "room.pcd").read_bytes()
    floor = res.points[res.points[:, 2] == 0.0]
    inside = (floor[:, 0] > 0.5) & (floor[:, 0] < 9.5) & (floor[:, 1] > 0.5) & (floor[:, 1] < 5.5)
    assert inside.sum() > 0.8 * (9.0 * 5.0) / GAP**2  # the floor covers the room


def test_survey_casts_against_the_exact_walls(tmp_path: Path) -> None:
    pytest.importorskip("open3d")
    res = build_map(make_dxf(tmp_path / "room.dxf"), gap_m=GAP, walls="survey", survey_spacing_m=3.0)
    fig = res.report.figures
    assert fig["survey_poses"] >= 2 and fig["survey_coverage"] >= 0.9
    walls = res.points[res.points[:, 2] > 0.05]
    (cx, cy), r = COLUMN
    d_col = np.abs(np.linalg.norm(walls[:, :2] - np.array([cx, cy]), axis=1) - r)
    d = np.minimum(_dist_to_segments(walls[:, :2], _segments(INNER)), d_col)
    # rays hit the inner faces and the column (voxel centroids of hits: within half a voxel of a face)
    assert np.median(d) < 0.02 and np.quantile(d, 0.95) < GAP


def test_faces_keeps_the_inner_ring_of_a_dxf(tmp_path: Path) -> None:
    """--walls faces on a geometry drawing: the outer line of the double-line walls is the back of the wall,
    dropped; the inner line, the column and the window (between the lines, below the sill and above the head) are
    kept; the floor covers the room inside the inner line."""
    res = build_map(make_dxf(tmp_path / "room.dxf"), gap_m=GAP, walls="faces")
    fig = res.report.figures
    walls = res.points[res.points[:, 2] > 0.05]
    (cx, cy), r = COLUMN
    d_in = _dist_to_segments(walls[:, :2], _segments(INNER))
    d_col = np.abs(np.linalg.norm(walls[:, :2] - np.array([cx, cy]), axis=1) - r)
    assert not (_dist_to_segments(walls[:, :2], _segments(OUTER)) < 0.05).any()
    d_window = _dist_to_segments(walls[:, :2], [WINDOW])
    assert np.minimum(np.minimum(d_in, d_col), d_window).max() < 0.02
    assert (d_window < 0.02).sum() >= 2.0 / GAP * 3  # the window line, below the sill and above the head
    inner = walls[d_in < 0.02]
    # the inner ring whole: every 0.2 m of its 30.4 m at each of the 15 levels above the floor
    assert len(inner) >= 0.95 * (2 * (9.6 + 5.6) / GAP) * 15
    assert fig["hidden_face_points"] >= 2 * (10 + 6) / GAP
    # in whole cells of the 2D voxel filter free of ink: the room, less at most a cell along each side
    assert (9.6 - 2 * GAP) * (5.6 - 2 * GAP) - 0.1 <= fig["inside_m2"] <= 9.6 * 5.6
    floor = res.points[-fig["floor_points"] :]
    assert np.all(floor[:, 2] == 0.0)
    assert floor[:, 0].min() > 0.2 and floor[:, 0].max() < 9.8 and floor[:, 1].min() > 0.2
    assert floor[:, 1].max() < 5.8


def _pdf_of_room(path: Path, scale: float) -> Path:
    """The room drawn in a PDF at 1:``scale``, walls as thin lines of colour #0000ff, from the page's bottom-left
    corner plus 20 mm."""
    doc = pymupdf.open()
    page = doc.new_page(width=595, height=842)

    def pt(p: tuple[float, float]) -> pymupdf.Point:
        return pymupdf.Point((p[0] / scale + 0.02) / 0.0254 * 72, 842 - (p[1] / scale + 0.02) / 0.0254 * 72)

    sh = page.new_shape()
    for ring in (OUTER, INNER):
        sh.draw_polyline([pt(p) for p in [*ring, ring[0]]])
        sh.finish(color=(0, 0, 1), width=0.3, closePath=True)
    sh.commit()
    doc.save(path)
    return path


def test_vector_pdf_gives_the_dxf_map(tmp_path: Path) -> None:
    pdf = _pdf_of_room(tmp_path / "room.pdf", 100.0)
    res = build_map(pdf, gap_m=GAP, walls="outline", drawing_scale=100.0, classes={MapClass.WALLS: (0, 0, 255)},
                    origin=(0.02 / 0.0254 * 72, 0.02 / 0.0254 * 72))  # fmt: skip
    d = _dist_to_segments(res.wall_points_xy, WALL_SEGS)
    assert d.max() < 2e-3  # PDF coordinates: 1/100 pt at 1:100 is 0.35 mm
    doc = new_dxf("R2010", units=6)
    for ring in (OUTER, INNER):
        doc.modelspace().add_lwpolyline(ring, close=True, dxfattribs={"layer": "walls"})
    doc.saveas(tmp_path / "same.dxf")
    dxf = build_map(tmp_path / "same.dxf", gap_m=GAP, walls="outline")
    assert len(dxf.points) == len(res.points)
    assert cKDTree(dxf.points).query(res.points)[0].max() < 2e-3


def test_scanned_pdf_gives_the_image_map(tmp_path: Path) -> None:
    img = draw_walls(tmp_path / "plan.png", (300, 200), [(10, 10, 290, 16), (10, 184, 290, 190), (10, 10, 16, 190),
                                                        (284, 10, 290, 190), (140, 16, 146, 120)])  # fmt: skip
    dpi = 100.0
    doc = pymupdf.open()
    page = doc.new_page(width=300 * 72 / dpi, height=200 * 72 / dpi)
    ok, png = cv2.imencode(".png", img)
    assert ok
    page.insert_image(page.rect, stream=png.tobytes())
    doc.save(tmp_path / "scan.pdf")
    mpp = 0.0254 / dpi * 100
    from_pdf = build_map(tmp_path / "scan.pdf", gap_m=GAP, drawing_scale=100.0)
    from_png = build_map(tmp_path / "plan.png", gap_m=GAP, metres_per_pixel=mpp)
    assert from_pdf.scale.metres_per_pixel == pytest.approx(mpp)
    np.testing.assert_array_equal(from_pdf.points, from_png.points)


def test_ifc_walls_at_their_heights(tmp_path: Path) -> None:
    pytest.importorskip("ifcopenshell")
    from tests.io.test_ifc import COLUMN as IFC_COLUMN
    from tests.io.test_ifc import DOOR, OX, OY, make_room

    path = make_room(tmp_path / "room.ifc")
    res = build_map(path, gap_m=0.1, walls="outline", height_m=3.0)
    xy, z = res.points[:, :2], res.points[:, 2]
    # the room's walls: 0..6 x 0..4 m from (OX, OY), 0.2 m thick; the map frame is the model's world
    assert xy[:, 0].min() == pytest.approx(OX, abs=0.06) and xy[:, 0].max() == pytest.approx(OX + 6.0, abs=0.06)
    assert xy[:, 1].min() == pytest.approx(OY, abs=0.06) and xy[:, 1].max() == pytest.approx(OY + 4.0, abs=0.06)
    assert z.min() == pytest.approx(0.0) and z.max() == pytest.approx(3.0)  # the storey's floor is z = 0
    x0, x1, head = DOOR
    in_door = (xy[:, 0] > OX + x0 + 0.05) & (xy[:, 0] < OX + x1 - 0.05) & (xy[:, 1] < OY + 0.25)
    assert in_door.any() and z[in_door].min() >= head - 1e-6  # the opening: wall only above the door's head
    cx0, cy0, cx1, cy1 = IFC_COLUMN
    col = (xy[:, 0] > OX + cx0 - 0.01) & (xy[:, 0] < OX + cx1 + 0.01) & (xy[:, 1] > OY + cy0 - 0.01) & (
        xy[:, 1] < OY + cy1 + 0.01)  # fmt: skip
    assert col.sum() > 0 and z[col].max() == pytest.approx(3.0)
    assert res.report.figures["source"]["format"] == "IFC"


@pytest.mark.skipif(not (SHARED_DATA / "dxf_cslibs").is_dir(), reason="shared data absent")
def test_real_dxf_map_spans_its_wall_layer() -> None:
    import ezdxf.bbox
    from ezdxf.filemanagement import readfile

    path = SHARED_DATA / "dxf_cslibs" / "sand_cleanedup.dxf"
    res = build_map(path, gap_m=GAP, walls="outline")
    doc = readfile(path)
    box = ezdxf.bbox.extents(e for e in doc.modelspace() if e.dxf.layer == "walls")
    walls = res.points[res.points[:, 2] > 1.0][:, :2]  # above the windows' sills: walls only
    assert walls.min(axis=0) == pytest.approx([box.extmin.x, box.extmin.y], abs=0.05)
    assert walls.max(axis=0) == pytest.approx([box.extmax.x, box.extmax.y], abs=0.05)
    classes = res.report.figures["classes"]
    assert set(classes) == {"wall", "window"}  # doors, stairs and the valid area are not built
    # 1,559 m of wall lines at 0.2 m: about 7,800 points a level (fewer where lines meet or overlap)
    per_level = classes["wall"]["points"] / res.report.figures["z_levels"]
    assert 0.85 * 1559.2 / GAP < per_level <= 1559.2 / GAP + 812


def test_preview_draws_the_rest_of_the_drawing_grey(tmp_path: Path) -> None:
    from plan2pcd.pipeline.points import drawing_points
    from plan2pcd.recipe.model import BuildRecipe

    drawn = drawing_points(BuildRecipe.create(make_dxf(tmp_path / "plan.dxf"), gap_m=GAP))
    assert not (drawn.image == 170).any()  # the build itself draws only what is in the map
    shown = drawn.preview_image()
    (cx, cy), r = DOOR_ARC  # the door arc (not in the map) from 180 to 270 degrees: its middle point
    u, v = drawn.pixel_to_map.inverse(np.array([[cx - r * 0.7071, cy - r * 0.7071]]))[0]
    near = shown[int(v) - 2 : int(v) + 3, int(u) - 2 : int(u) + 3]
    assert (near == 170).any() and (shown == 0).sum() == (drawn.image == 0).sum()  # walls stay black
    build_map(tmp_path / "plan.dxf", tmp_path / "m.pcd", gap_m=GAP, preview=tmp_path / "p.png")
    assert (tmp_path / "p.png").stat().st_size > 1000


@pytest.mark.parametrize("kind", ["vector pdf", "scanned pdf", "ifc"])
def test_recipes_of_pdf_and_ifc_rebuild_byte_for_byte(tmp_path: Path, kind: str) -> None:
    if kind == "vector pdf":
        res = build_map(_pdf_of_room(tmp_path / "room.pdf", 100.0), tmp_path / "m.pcd", gap_m=GAP, walls="outline",
                        drawing_scale=100.0, classes={MapClass.WALLS: (0, 0, 255)}, origin=(10.0, 20.0))  # fmt: skip
    elif kind == "scanned pdf":
        img = draw_walls(tmp_path / "plan.png", (200, 150), [(10, 10, 190, 16), (10, 10, 16, 140)])
        doc = pymupdf.open()
        page = doc.new_page(width=200 * 0.72, height=150 * 0.72)
        page.insert_image(page.rect, stream=cv2.imencode(".png", img)[1].tobytes())
        doc.save(tmp_path / "scan.pdf")
        res = build_map(tmp_path / "scan.pdf", tmp_path / "m.pcd", gap_m=GAP, drawing_scale=100.0)
    else:
        pytest.importorskip("ifcopenshell")
        from tests.io.test_ifc import make_room

        res = build_map(make_room(tmp_path / "room.ifc"), tmp_path / "m.pcd", gap_m=0.1, walls="outline")
    assert res.recipe_path is not None and len(res.points) > 100
    build_map(load_recipe(res.recipe_path), tmp_path / "again.pcd")
    assert (tmp_path / "again.pcd").read_bytes() == (tmp_path / "m.pcd").read_bytes()
