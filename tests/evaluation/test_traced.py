"""Wall finding against traced walls: the metric on known answers, the two readers on tiny files in their real
formats, and both on the real data in ``../shared/data`` (skipped when it is absent)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import yaml

from plan2pcd import build_map
from plan2pcd.errors import InputError, ParameterError
from plan2pcd.evaluation.traced import (
    TracedWalls,
    clip_segments,
    mlstruct_floors,
    point_segment_distances,
    read_mlstruct_floor,
    read_rmf_level,
    rmf_levels,
    traced_scene,
    wall_scores,
    wall_thicknesses,
)

SQUARE = np.array([[[0, 0], [10, 0]], [[10, 0], [10, 10]], [[10, 10], [0, 10]], [[0, 10], [0, 0]]], dtype=float)
T = np.linspace(0.0, 10.0, 1001)  # every 1 cm, both ends included


def _side(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.stack([x0 + (x1 - x0) * T / 10, y0 + (y1 - y0) * T / 10], axis=1)


ON_SQUARE = np.concatenate([_side(0, 0, 10, 0), _side(10, 0, 10, 10), _side(10, 10, 0, 10), _side(0, 10, 0, 0)])


# ------------------------------------------------------------------------------------------- the metric


def test_points_on_the_square_score_one() -> None:
    s = wall_scores(ON_SQUARE, SQUARE)
    assert (s.precision, s.recall) == (1.0, 1.0)
    assert s.points == s.points_near == len(ON_SQUARE)
    assert s.traced_length_m == pytest.approx(40.0) and s.found_length_m == pytest.approx(40.0)
    assert s.segments == 4 and s.tolerance_m == 0.25


def test_points_off_the_square_score_zero() -> None:
    off = np.concatenate([_side(-1, -1, 11, -1), _side(11, -1, 11, 11), _side(-1, 11, 11, 11), _side(-1, -1, -1, 11),
                          [[5.0, 5.0], [5.0, 8.74], [1.26, 5.0]]])  # fmt: skip
    s = wall_scores(off, SQUARE)
    assert (s.precision, s.recall, s.points_near, s.found_length_m) == (0.0, 0.0, 0, 0.0)


def test_points_on_and_off_give_the_share_on() -> None:
    off = np.array([[5.0, 5.0], [3.0, 4.0], [20.0, 0.0], [-0.26, 5.0]])
    s = wall_scores(np.concatenate([ON_SQUARE, off]), SQUARE)
    assert s.precision == len(ON_SQUARE) / (len(ON_SQUARE) + len(off))
    assert s.recall == 1.0


def test_points_on_half_the_square() -> None:
    # bottom and left sides covered; on the right and top sides only the 0.25 m beside the covered corners
    half = np.concatenate([_side(0, 0, 10, 0), _side(0, 0, 0, 10)])
    s = wall_scores(half, SQUARE)
    assert s.precision == 1.0
    assert s.found_length_m == pytest.approx(20.5)
    assert s.recall == pytest.approx(20.5 / 40, abs=1e-12)


def test_points_on_half_a_segment() -> None:
    seg = SQUARE[:1]
    s = wall_scores(np.stack([T / 2, np.zeros_like(T)], axis=1), seg)  # x in [0, 5]
    assert s.recall == pytest.approx(5.25 / 10, abs=1e-12) and s.precision == 1.0
    s = wall_scores(np.stack([T / 2, np.zeros_like(T)], axis=1), seg, tolerance_m=0.5, sample_m=0.1)
    assert s.recall == pytest.approx(5.5 / 10, abs=1e-12)


def test_precision_uses_exact_distances_to_segments() -> None:
    seg = SQUARE[:1]
    pts = np.array([
        [5.0, 0.249],   # 0.249 m from the segment, 0.2502 m from the nearest sample at 0.05 m
        [10.2, 0.1],    # beyond the end: 0.224 m from it
        [10.2, 0.2],    # beyond the end: 0.283 m, though only 0.2 m from the segment's line
        [5.0, -0.251],
    ])  # fmt: skip
    s = wall_scores(pts, seg)
    assert s.points_near == 2
    s = wall_scores(np.array([[5.0, 0.2], [4.0, 0.26]]), seg, sample_m=1.0)  # samples 0.54 m from the first
    assert s.points_near == 1


@pytest.mark.parametrize(("tolerance", "sample"), [(0.4, 0.3), (0.25, 0.05), (0.1, 2.0), (1.0, 0.5)])
def test_precision_matches_brute_force_on_random_data(tolerance: float, sample: float) -> None:
    rng = np.random.default_rng(3)
    seg = rng.uniform(0, 20, (60, 2, 2))
    seg[:5, 1] = seg[:5, 0]  # some segments of zero length
    pts = rng.uniform(-1, 21, (4000, 2))
    s = wall_scores(pts, seg, tolerance_m=tolerance, sample_m=sample)
    n = len(pts)
    d = np.min([point_segment_distances(pts, np.repeat(a[None], n, 0), np.repeat(b[None], n, 0)) for a, b in seg], 0)
    assert s.points_near == int((d <= tolerance).sum())
    assert 0.0 < s.precision < 1.0 and 0.0 < s.recall <= 1.0


def test_no_points_and_bad_input() -> None:
    s = wall_scores(np.empty((0, 2)), SQUARE)
    assert (s.precision, s.recall, s.points) == (0.0, 0.0, 0)
    with pytest.raises(ParameterError, match="no traced segments"):
        wall_scores(ON_SQUARE, np.empty((0, 2, 2)))
    with pytest.raises(ParameterError, match=r"\(K, 2, 2\)"):
        wall_scores(ON_SQUARE, SQUARE.reshape(-1, 4))
    with pytest.raises(ParameterError, match="tolerance"):
        wall_scores(ON_SQUARE, SQUARE, tolerance_m=-1)
    with pytest.raises(ParameterError, match="sample"):
        wall_scores(ON_SQUARE, SQUARE, sample_m=0)


def test_clip_segments_to_the_drawing() -> None:
    seg = np.array([[[-10, 5], [30, 5]], [[5, -5], [5, 5]], [[50, 50], [60, 60]], [[2, 2], [8, 8]]], dtype=float)
    out, cut = clip_segments(seg, 20, 10)
    np.testing.assert_allclose(out, [[[0, 5], [20, 5]], [[5, 0], [5, 5]], [[2, 2], [8, 8]]])
    assert cut == pytest.approx(20 + 5 + np.hypot(10, 10))


# ------------------------------------------------------------------------------- readers on tiny files

W, H = 200, 100


def _drawing(path: Path, line_px: tuple[tuple[int, int], tuple[int, int]]) -> Path:
    img = np.full((H, W), 255, np.uint8)
    cv2.line(img, line_px[0], line_px[1], 0, 3)
    cv2.imwrite(str(path), img)
    return path


def _rmf(tmp: Path, **level: Any) -> Path:
    _drawing(tmp / "plan.png", ((20, 30), (120, 30)))
    lv: dict[str, Any] = {
        "drawing": {"filename": "plan.png"},
        "elevation": 0,
        "vertices": [[20.0, 30.0, 0, ""], [120.0, 30.0, 0, ""], [20.0, 80.0, 0, ""], [120.0, 80.0, 0, "m"],
                     [150.0, 10.0, 0, ""], [260.0, 10.0, 0, ""]],
        "walls": [[0, 1, {"alpha": [3, 1], "texture_name": [1, "default"]}]],
        "measurements": [[2, 3, {"distance": [3, 5.0]}]],
    }  # fmt: skip
    lv.update(level)
    path = tmp / "site.building.yaml"
    path.write_text(yaml.safe_dump({"coordinate_system": "reference_image", "levels": {"L1": lv, "L2": {"walls": []}},
                                    "name": "site"}), encoding="utf-8")  # fmt: skip
    return path


def test_rmf_reader_maps_a_known_wall(tmp_path: Path) -> None:
    path = _rmf(tmp_path)
    assert rmf_levels(path) == ["L1"]
    tw = read_rmf_level(path, "L1")
    assert tw.metres_per_pixel == pytest.approx(0.05)  # 100 px measured as 5 m
    assert (tw.width_px, tw.height_px, tw.origin_px) == (W, H, (0.0, float(H)))
    np.testing.assert_allclose(tw.segments, [[[1.0, 3.5], [6.0, 3.5]]])  # ((u, H - v) * 0.05)
    np.testing.assert_allclose(tw.pixel_to_map().inverse(tw.segments.reshape(-1, 2)).reshape(-1, 2, 2),
                               tw.segments_px)  # fmt: skip
    assert tw.cli_scale_args() == ["--pair", "20,80 120,80 5"]
    assert tw.pairs[0].length_m == 5.0 and tw.clipped_length_m == 0.0
    res = build_map(tw.drawing, gap_m=0.1, **tw.build_options())  # the drawn line is the traced wall
    s = wall_scores(res.wall_points_xy, tw.segments)
    assert s.precision == 1.0 and s.recall >= 0.99


def test_rmf_reader_fits_the_scale_and_clips(tmp_path: Path) -> None:
    path = _rmf(tmp_path, walls=[[0, 1, {}], [4, 5, {}]],
                measurements=[[2, 3, {"distance": [3, 5.0]}], [0, 2, {"distance": [3, 3.0]}]])  # fmt: skip
    tw = read_rmf_level(path, "L1")
    assert tw.metres_per_pixel == pytest.approx((100 * 5.0 + 50 * 3.0) / (100**2 + 50**2))  # least squares
    assert len(tw.segments) == 2 and tw.segments_px[1, 1, 0] == pytest.approx(W)  # cut at the drawing's edge
    assert tw.clipped_length_m == pytest.approx(60 * tw.metres_per_pixel)
    assert len(read_rmf_level(path, "L1", clip=False).segments) == 2


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"measurements": []}, "no measurements"),
        ({"walls": []}, "no walls"),
        ({"walls": [[0, 9, {}]]}, "vertex 9"),
        ({"drawing": {"filename": "missing.png"}}, "drawing not found"),
        ({"measurements": [[2, 3, {}]]}, "no distance"),
        ({"vertices": [["a", 1, 0, ""]]}, "vertices"),
    ],
)
def test_rmf_reader_refuses_bad_levels(tmp_path: Path, change: dict[str, Any], message: str) -> None:
    path = _rmf(tmp_path, **change)
    with pytest.raises(InputError, match=message) as err:
        read_rmf_level(path, "L1")
    assert "\n" not in str(err.value)


def test_rmf_reader_refuses_bad_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found"):
        read_rmf_level(tmp_path / "none.building.yaml", "L1")
    path = _rmf(tmp_path)
    with pytest.raises(InputError, match="no level 'L9'"):
        read_rmf_level(path, "L9")
    path.write_text("levels: [1, 2]\n", encoding="utf-8")
    with pytest.raises(InputError, match="'levels' mapping"):
        read_rmf_level(path, "L1")
    path.write_text("coordinate_system: web_mercator\nlevels: {}\n", encoding="utf-8")
    with pytest.raises(InputError, match="web_mercator"):
        read_rmf_level(path, "L1")
    path.write_text("levels: {L1: [\n", encoding="utf-8")
    with pytest.raises(InputError, match="not valid YAML"):
        read_rmf_level(path, "L1")


SCALE = 20.0  # pixels per metre


def _mlstruct(tmp: Path, rects: dict[str, Any] | None = None, floor: dict[str, Any] | None = None) -> Path:
    # a horizontal wall 0.5 m thick with its centre line from (2, -3) to (8, -3) m: pixels (40, 60) to (160, 60)
    _drawing(tmp / "abc.png", ((40, 60), (160, 60)))
    wall = {"angle": 0.0, "floorID": 7, "length": 6.0, "thickness": 0.5, "wallID": 1,
            "x": [2.0, 8.0, 8.0, 2.0], "y": [-2.75, -2.75, -3.25, -3.25]}  # fmt: skip
    pillar = {"angle": 90.0, "floorID": 8, "thickness": 0.2, "x": [1.0, 1.0, 1.2, 1.2], "y": [-1.0, -2.0, -2.0, -1.0]}
    data = {
        "rect": rects if rects is not None else {"1": wall, "2": pillar},
        "slab": {},
        "floor": {"7": floor or {"image": "abc.png", "scale": SCALE}, "8": {"image": "abc.png", "scale": SCALE},
                  "9": {"image": "abc.png", "scale": SCALE}},
    }  # fmt: skip
    path = tmp / "fp.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def test_mlstruct_reader_maps_a_known_wall(tmp_path: Path) -> None:
    path = _mlstruct(tmp_path)
    assert mlstruct_floors(path) == ["7", "8"]
    tw = read_mlstruct_floor(path, 7)
    assert tw.metres_per_pixel == pytest.approx(1 / SCALE) and tw.pairs == ()
    np.testing.assert_allclose(np.sort(tw.segments_px, axis=1), [[[40, 60], [160, 60]]])  # (x * scale, -y * scale)
    np.testing.assert_allclose(np.sort(tw.segments, axis=1), [[[2.0, 2.0], [8.0, 2.0]]])  # (x, y + H / scale)
    assert tw.cli_scale_args() == ["--metres-per-pixel", "0.05"]
    res = build_map(tw.drawing, gap_m=0.1, **tw.build_options())
    s = wall_scores(res.wall_points_xy, tw.segments)
    assert s.precision == 1.0 and s.recall >= 0.99
    vertical = read_mlstruct_floor(path, "8")  # corners listed from a long side: still the centre line
    np.testing.assert_allclose(np.sort(vertical.segments, axis=1), [[[1.1, 3.0], [1.1, 4.0]]])


@pytest.mark.parametrize(
    ("rects", "floor", "message"),
    [
        ({}, None, "no wall rectangles"),
        ({"1": {"floorID": 7, "x": [1, 2, 3], "y": [1, 2, 3]}}, None, "four corners"),
        ({"1": {"floorID": 7, "x": [1, 2, 2, "a"], "y": [-1, -1, -2, -2]}}, None, "four corners"),
        (None, {"image": "abc.png", "scale": 0}, "scale must be positive"),
        (None, {"image": "nothere.png", "scale": 20}, "drawing not found"),
        (None, {"scale": 20}, "no image"),
        ({"1": {"floorID": 7, "x": [50, 60, 60, 50], "y": [-1, -1, -2, -2]}}, None, "no traced wall lies on"),
    ],
)
def test_mlstruct_reader_refuses_bad_floors(
    tmp_path: Path, rects: dict[str, Any] | None, floor: dict[str, Any] | None, message: str
) -> None:
    path = _mlstruct(tmp_path, rects, floor)
    with pytest.raises(InputError, match=message) as err:
        read_mlstruct_floor(path, 7)
    assert "\n" not in str(err.value)


def test_mlstruct_reader_refuses_bad_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found"):
        read_mlstruct_floor(tmp_path / "fp.json", 7)
    path = _mlstruct(tmp_path)
    with pytest.raises(InputError, match="no floor '99'"):
        read_mlstruct_floor(path, 99)
    path.write_text("[1, 2]", encoding="utf-8")
    with pytest.raises(InputError, match="'rect' and 'floor'"):
        read_mlstruct_floor(path, 7)
    path.write_text("{", encoding="utf-8")
    with pytest.raises(InputError, match="not valid JSON"):
        read_mlstruct_floor(path, 7)


# ------------------------------------------------------------------------------------------- real data

RMF = ["clinic", "airport_terminal", "hotel"]
# What benchmarks/bench_real_drawings.py printed for clinic.png (level L1, walls=fill, gap 0.1 m, tolerance
# 0.25 m); see docs/drawings.md. A change of wall finding that loses more than 0.03 of either fails here.
CLINIC_PRECISION, CLINIC_RECALL = 0.346, 0.970


def _plausible(tw: Any, max_extent_m: float) -> None:
    """Bounds a building's traced walls keep: on the drawing, many segments, building-sized extents."""
    lengths = tw.lengths_m
    pts = tw.segments.reshape(-1, 2)
    assert 0.001 < tw.metres_per_pixel < 0.2
    assert len(lengths) >= 20 and (lengths > 0).all()
    assert 0.3 <= float(np.median(lengths)) <= 15.0
    assert lengths.max() < max_extent_m
    extent = pts.max(axis=0) - pts.min(axis=0)
    assert 10.0 <= extent.max() <= max_extent_m and extent.min() >= 5.0
    assert 50.0 <= tw.total_length_m <= 5000.0
    size_m = np.array([tw.width_px, tw.height_px]) * tw.metres_per_pixel
    assert (pts >= -1e-9).all() and (pts <= size_m + 1e-9).all()  # clipped to the drawing


@pytest.mark.parametrize("building", RMF)
def test_real_rmf_levels_are_plausible(shared_data: Path, building: str) -> None:
    path = shared_data / "floorplans_rmf" / f"{building}.building.yaml"
    if not path.is_file():
        pytest.skip(f"{path} not present")
    levels = rmf_levels(path)
    assert levels
    for lv in levels:
        _plausible(read_rmf_level(path, lv), max_extent_m=300.0)


def test_real_mlstruct_floors_are_plausible(shared_data: Path) -> None:
    path = shared_data / "floorplans_mlstruct" / "fp.json"
    if not path.is_file():
        pytest.skip(f"{path} not present")
    floors = mlstruct_floors(path)
    assert len(floors) == 7
    for fid in floors:
        tw = read_mlstruct_floor(path, fid)
        _plausible(tw, max_extent_m=100.0)
        assert tw.clipped_length_m < 0.25 * (tw.total_length_m + tw.clipped_length_m)


def test_wall_finding_on_clinic_keeps_its_figures(shared_data: Path) -> None:
    path = shared_data / "floorplans_rmf" / "clinic.building.yaml"
    if not path.is_file():
        pytest.skip(f"{path} not present")
    tw = read_rmf_level(path, "L1")
    res = build_map(tw.drawing, metres_per_pixel=tw.metres_per_pixel, gap_m=0.1, walls="fill", ink="all")
    s = wall_scores(res.wall_points_xy, tw.segments)
    assert s.precision >= CLINIC_PRECISION - 0.03
    assert s.recall >= CLINIC_RECALL - 0.03
    # with --walls auto (the default: the faces map here) and --ink classify, as docs/drawings.md reports them
    res = build_map(tw.drawing, metres_per_pixel=tw.metres_per_pixel, gap_m=0.1, ink="classify")
    assert res.report.figures["walls_chosen"] == "faces"
    s = wall_scores(res.wall_points_xy, tw.segments)
    assert s.precision >= 0.446 - 0.03 and s.recall >= 0.893 - 0.03


# What benchmarks/bench_real_drawings.py --ink classify printed (walls=fill, gap 0.1 m, tolerance 0.25 m); see
# docs/drawings.md. Ink classification that loses more than 0.03 of either on one of these fails here.
CLASSIFIED = {
    ("clinic", "L1"): (0.463, 0.941),
    ("airport_terminal", "L1"): (0.557, 0.653),
    ("hotel", "L1"): (0.550, 0.930),
}


@pytest.mark.parametrize(("building", "level"), sorted(CLASSIFIED))
def test_ink_classification_on_real_drawings_keeps_its_figures(shared_data: Path, building: str,
                                                               level: str) -> None:  # fmt: skip
    path = shared_data / "floorplans_rmf" / f"{building}.building.yaml"
    if not path.is_file():
        pytest.skip(f"{path} not present")
    tw = read_rmf_level(path, level)
    res = build_map(tw.drawing, metres_per_pixel=tw.metres_per_pixel, gap_m=0.1, walls="fill", ink="classify")
    s = wall_scores(res.wall_points_xy, tw.segments)
    precision, recall = CLASSIFIED[(building, level)]
    assert s.precision >= precision - 0.03
    assert s.recall >= recall - 0.03
    everything = wall_scores(
        build_map(tw.drawing, metres_per_pixel=tw.metres_per_pixel, gap_m=0.1, walls="fill", ink="all").wall_points_xy,
        tw.segments,
    )
    assert s.precision > everything.precision  # classification must pay for itself


# What benchmarks/bench_real_drawings.py --walls auto printed with every other option at its default (the faces
# map on these three; see docs/drawings.md). Losing more than 0.03 of either fails here.
DEFAULTS = {
    ("clinic", "L1"): (0.298, 0.880),
    ("airport_terminal", "L1"): (0.456, 0.701),
    ("hotel", "L1"): (0.414, 0.874),
}


@pytest.mark.parametrize(("building", "level"), sorted(DEFAULTS))
def test_the_default_map_of_real_drawings_keeps_its_figures(shared_data: Path, building: str, level: str) -> None:
    path = shared_data / "floorplans_rmf" / f"{building}.building.yaml"
    if not path.is_file():
        pytest.skip(f"{path} not present")
    tw = read_rmf_level(path, level)
    res = build_map(tw.drawing, metres_per_pixel=tw.metres_per_pixel, gap_m=0.1)
    assert res.report.figures["walls_chosen"] == "faces"
    s = wall_scores(res.wall_points_xy, tw.segments)
    precision, recall = DEFAULTS[(building, level)]
    assert s.precision >= precision - 0.03 and s.recall >= recall - 0.03


def test_edges_find_the_zone_borders_of_the_airport(shared_data: Path) -> None:
    """The airport draws its zones as fill colours whose borders are the traced walls: edge binarization (with
    the symbols' outlines dropped, as bench_real_drawings.py --user-options builds it) finds them where Otsu
    does not. Its figures (docs/drawings.md) less 0.03, and recall above Otsu's by far."""
    path = shared_data / "floorplans_rmf" / "airport_terminal.building.yaml"
    if not path.is_file():
        pytest.skip(f"{path} not present")
    tw = read_rmf_level(path, "L1")
    res = build_map(tw.drawing, metres_per_pixel=tw.metres_per_pixel, gap_m=0.1, walls="fill", binarization="edges",
                    min_area_px=800)  # fmt: skip
    s = wall_scores(res.wall_points_xy, tw.segments)
    assert s.precision >= 0.625 - 0.03 and s.recall >= 0.924 - 0.03
    otsu = build_map(tw.drawing, metres_per_pixel=tw.metres_per_pixel, gap_m=0.1, walls="fill", min_area_px=800)
    assert s.recall > wall_scores(otsu.wall_points_xy, tw.segments).recall + 0.1


# ------------------------------------------------------------------------------------------- the traced building

AUTO_848_PASSES = 0.91  # what benchmarks/bench_real_localization.py printed for floor 848 with the defaults


def _walls_drawing(tmp: Path) -> TracedWalls:
    """A 0.05 m/px drawing: a filled wall 6 px (0.3 m) thick along v = 40, and a wall of two 1 px lines 8 px
    (0.4 m) apart around v = 120; each traced along its centre line."""
    img = np.full((200, 300), 255, np.uint8)
    img[37:43, 20:280] = 0
    img[116, 20:280] = 0
    img[124, 20:280] = 0
    cv2.imwrite(str(tmp / "walls.png"), img)
    seg_px = np.array([[[20.0, 40.0], [280.0, 40.0]], [[20.0, 120.5], [280.0, 120.5]]])
    seg_m = np.stack([seg_px[..., 0] * 0.05, (200 - seg_px[..., 1]) * 0.05], axis=-1)
    return TracedWalls("walls.png", tmp / "walls.png", 300, 200, 0.05, seg_m, seg_px, (0.0, 200.0))


def test_traced_walls_take_the_thickness_of_their_ink(tmp_path: Path) -> None:
    tw = _walls_drawing(tmp_path)
    np.testing.assert_allclose(wall_thicknesses(tw), [0.3, 0.4], atol=0.05)
    scene = traced_scene(tw, height_m=2.5)
    v = scene.triangles[0].vertices_m
    assert len(scene.triangles[0].faces) == 2 * 12 and scene.floor
    first, second = v[:8], v[8:]
    np.testing.assert_allclose(sorted({round(float(y), 3) for y in first[:, 1]}), [8.0 - 0.15, 8.0 + 0.15],
                               atol=0.025)  # fmt: skip
    np.testing.assert_allclose(sorted({round(float(y), 3) for y in second[:, 1]}), [3.975 - 0.2, 3.975 + 0.2],
                               atol=0.025)  # fmt: skip
    assert set(np.round(v[:, 2], 6)) == {0.0, 2.5} and v[:, 0].min() == 1.0 and v[:, 0].max() == 14.0


def test_a_map_localizes_in_the_building_traced_on_its_drawing(shared_data: Path) -> None:
    """MLSTRUCT floor 848 in the building its tracing describes (benchmarks/bench_real_localization.py, see
    docs/drawings.md): the default map passes most starts, the paper's fill map none."""
    pytest.importorskip("open3d")
    from plan2pcd.evaluation.assess import AssessConfig, assess_map

    path = shared_data / "floorplans_mlstruct" / "fp.json"
    if not path.is_file():
        pytest.skip(f"{path} not present")
    tw = read_mlstruct_floor(path, "848")
    scene = traced_scene(tw)
    cfg = AssessConfig(spacing_m=4.0, headings=2, trials=1)
    shares = {}
    paper: dict[str, Any] = {"walls": "fill", "ink": "all"}
    for name, opts in (("auto", {}), ("fill", paper)):  # the defaults; the paper's map
        res = build_map(tw.drawing, metres_per_pixel=tw.metres_per_pixel, gap_m=0.2, **opts)
        s = assess_map(res.points, res.recipe, scene, cfg).summary()
        shares[name] = s["passes"] / s["starts"]
    assert shares["auto"] >= AUTO_848_PASSES - 0.05 and shares["fill"] <= 0.05
