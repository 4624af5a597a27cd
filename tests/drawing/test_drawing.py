from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from plan2pcd.drawing.cleanup import (
    Binarization,
    binarize,
    check_wall_fraction,
    clear_regions,
    colour_edges,
    outline,
    remove_small_components,
    remove_thin_strokes,
    select_colour,
    to_grey,
    wall_mask,
)
from plan2pcd.errors import DrawingError, ParameterError
from plan2pcd.recipe.model import Preprocess
from plan2pcd.validation import parse_colour


def _grey_with_wall() -> np.ndarray:
    img = np.full((50, 60), 240, dtype=np.uint8)
    img[10:20, 5:55] = 30
    return img


@pytest.mark.parametrize(
    ("method", "kwargs"),
    [(Binarization.OTSU, {}), (Binarization.FIXED, {"threshold": 128}), (Binarization.ADAPTIVE, {"block_size_px": 51})],
)
def test_binarize_finds_the_dark_wall(method: Binarization, kwargs: dict[str, Any]) -> None:
    mask = binarize(_grey_with_wall(), method, **kwargs)
    expected = np.zeros((50, 60), dtype=np.uint8)
    expected[10:20, 5:55] = 1
    if method is Binarization.ADAPTIVE:  # compares with the local mean: the wall's core must be ink, paper free
        assert mask[12:18, 10:50].all() and not mask[30:, :].any()
    else:
        np.testing.assert_array_equal(mask, expected)


def test_fixed_threshold_is_strictly_darker() -> None:
    grey = np.array([[99, 100, 101]], dtype=np.uint8)
    np.testing.assert_array_equal(binarize(grey, Binarization.FIXED, threshold=100), [[1, 0, 0]])
    np.testing.assert_array_equal(binarize(grey, Binarization.FIXED, threshold=100, invert=True), [[0, 0, 1]])


def test_otsu_on_a_uniform_image_names_the_problem() -> None:
    with pytest.raises(DrawingError, match="all black"):
        binarize(np.zeros((10, 10), np.uint8))
    with pytest.raises(DrawingError, match="all white"):
        binarize(np.full((10, 10), 255, np.uint8))


def test_otsu_refuses_an_occupancy_grid() -> None:
    """map_saver's grid (occupied 0, unknown 205, free 254): Otsu would split the unknown grey from the free white,
    so the unknown space would be wall; it stops and names the fix. A fixed threshold takes the occupied cells."""
    grid = np.full((80, 100), 205, np.uint8)  # unknown all around
    grid[20:60, 20:80] = 254  # the free space seen
    grid[20:22, 20:80] = 0  # a wall
    with pytest.raises(DrawingError, match=r"^the drawing looks like a ROS occupancy grid \(\d+% of its pixels are "
                                           r"the unknown grey .*give --threshold 100"):  # fmt: skip
        binarize(grid)
    expected = np.zeros_like(grid)
    expected[20:22, 20:80] = 1
    np.testing.assert_array_equal(binarize(grid, Binarization.FIXED, threshold=100), expected)
    # a drawing with a light grey zone (6 % of it, as grey fills on plans): still binarized by Otsu
    drawing = np.full((100, 100), 255, np.uint8)
    drawing[70:76, :] = 205
    drawing[10:14, 10:90] = 0
    assert binarize(drawing)[10:14, 10:90].all()


def test_adaptive_needs_odd_block() -> None:
    with pytest.raises(ParameterError, match="odd"):
        binarize(_grey_with_wall(), Binarization.ADAPTIVE, block_size_px=10)


def test_adaptive_handles_uneven_light() -> None:
    # A gradient from dark to light paper, with walls darker than their surroundings everywhere.
    x = np.linspace(60, 250, 200)
    img = np.tile(x, (100, 1)).astype(np.uint8)
    img[40:50, :] = (x * 0.4).astype(np.uint8)
    mask = binarize(img, Binarization.ADAPTIVE, block_size_px=31, adaptive_offset=10)
    assert mask[42:48, 20:180].mean() > 0.95
    assert mask[:30, 20:180].mean() < 0.01
    otsu = binarize(img, Binarization.OTSU)
    assert otsu[:30, :40].mean() > 0.9  # a global threshold takes the dark paper for ink


def test_colour_selection() -> None:
    img = np.full((20, 20, 3), 255, dtype=np.uint8)
    img[2:5, :] = (0, 0, 200)  # red in BGR
    img[10:12, :] = (0, 0, 0)  # black: not the wall colour
    mask = select_colour(img, parse_colour("#C80000"), 30)
    assert mask[2:5].all() and mask.sum() == 60
    assert parse_colour("200,0,0") == (200, 0, 0)
    with pytest.raises(ParameterError, match="#RRGGBB"):
        parse_colour("red")


def test_small_components_and_thin_strokes_go() -> None:
    mask = np.zeros((60, 60), dtype=np.uint8)
    mask[5:15, 5:55] = 1  # wall, 10 px thick, 500 px
    mask[30:33, 30:33] = 1  # a 9 px speck
    mask[45, 5:55] = 1  # a 1 px dimension line, 50 px
    out = remove_small_components(mask, 20)
    assert out[30:33, 30:33].sum() == 0 and out[45].sum() == 50 and out[5:15, 5:55].all()
    thin = remove_thin_strokes(mask, 3)
    assert thin[45].sum() == 0 and thin[5:15, 5:55].all() and thin[30:33, 30:33].all() and thin.sum() == 509
    assert mask.sum() == 559  # the caller's mask as it was
    own = mask.copy()
    assert remove_thin_strokes(own, 3, in_place=True) is own  # the same opening, over the mask
    np.testing.assert_array_equal(own, thin)


def test_wall_mask_names_the_filter_that_removed_the_last_ink() -> None:
    """The filters run in turn (--ignore, --min-thickness, --min-area); the one that leaves no ink is named with
    the ink it was given, which is what the filters before it left."""
    grey = np.full((60, 60), 255, dtype=np.uint8)
    grey[5:15, 5:15] = 0  # a 10 x 10 pillar, 100 px
    grey[45, 5:55] = 0  # a dimension line, 50 px
    grey[30:40, 40:50] = 0  # another pillar, cleared by --ignore
    kept = wall_mask(grey, Preprocess(min_thickness_px=3, ignore=[(40, 30, 50, 40)]))
    assert kept.sum() == 100 and kept[5:15, 5:15].all()
    with pytest.raises(DrawingError, match=r"--min-area 101 removed every wall pixel \(100 px of ink before it\)"):
        wall_mask(grey, Preprocess(min_thickness_px=3, min_area_px=101, ignore=[(40, 30, 50, 40)]))
    with pytest.raises(DrawingError, match=r"--min-thickness 11 removed every wall pixel \(250 px of ink"):
        wall_mask(grey, Preprocess(min_thickness_px=11))


def test_clear_regions_in_full_drawing_frame() -> None:
    mask = np.ones((10, 10), dtype=np.uint8)
    out = clear_regions(mask, [(12, 12, 15, 15)], offset=(10, 10))
    assert out[2:5, 2:5].sum() == 0 and out.sum() == 91


def test_outline_keeps_faces_only() -> None:
    mask = np.zeros((20, 20), dtype=np.uint8)
    mask[5:15, 5:15] = 1
    out = outline(mask)
    assert out.sum() == 36  # the ring of a 10 x 10 square
    assert out[6:14, 6:14].sum() == 0
    # A wall cut by the image edge has no face along the edge.
    edge = np.zeros((10, 10), dtype=np.uint8)
    edge[:, :3] = 1
    assert outline(edge)[:, 0].sum() == 0 and outline(edge)[:, 2].sum() == 10


def test_wall_fraction_checks() -> None:
    with pytest.raises(DrawingError, match="no wall pixels"):
        check_wall_fraction(np.zeros((5, 5), np.uint8))
    with pytest.raises(DrawingError, match="inverted"):
        check_wall_fraction(np.ones((5, 5), np.uint8))
    assert check_wall_fraction(np.eye(5, dtype=np.uint8)) == 5


def _zones() -> np.ndarray:
    """A 60 x 80 px BGR plan on white paper: a lilac zone (rows 10-29, columns 10-39) beside a pale orange one
    (rows 10-29, columns 40-69), with no line between them; below, a black line one pixel wide (row 45) and a
    grey band three pixels wide (rows 50-52), both from column 10 to 69."""
    img = np.full((60, 80, 3), 254, dtype=np.uint8)
    img[10:30, 10:40] = (248, 205, 225)  # BGR of RGB (225, 205, 248)
    img[10:30, 40:70] = (207, 228, 255)  # RGB (255, 228, 207)
    img[45, 10:70] = 0
    img[50:53, 10:70] = 128
    return img


def test_colour_edges_are_the_borders_of_zones_and_the_lines() -> None:
    img = _zones()
    edges = colour_edges(img, 16)
    expected = np.zeros((60, 80), dtype=np.uint8)
    # the lilac zone is darker than the orange one and the paper: its edge is its own outermost pixels
    expected[10, 10:40] = expected[29, 10:40] = expected[10:30, 10] = expected[10:30, 39] = 1
    # the orange zone's edge against the paper (its side against the lilac zone is the lilac's)
    expected[10, 40:70] = expected[29, 40:70] = expected[10:30, 69] = 1
    expected[45, 10:70] = 1  # a one-pixel line is its own pixels
    expected[50, 10:70] = expected[52, 10:70] = 1  # a wider band gives its two faces ...
    expected[50:53, 10] = expected[50:53, 69] = 1  # ... and its ends
    np.testing.assert_array_equal(edges, expected)
    # Otsu takes the black line and the grey band, and neither zone (both lighter than its threshold)
    otsu = binarize(to_grey(img), Binarization.OTSU)
    assert otsu[45, 10:70].all() and not otsu[10:30, 10:70].any()
    # a step above the zones' own contrast with the paper and each other leaves only the lines
    strong = colour_edges(img, 140)
    assert strong[45, 10:70].all() and not strong[10:30].any()
    np.testing.assert_array_equal(colour_edges(to_grey(img), 16)[45], edges[45])  # grey images too


def test_edge_binarization_in_wall_mask_and_its_errors() -> None:
    img = _zones()
    np.testing.assert_array_equal(wall_mask(img, Preprocess(binarization=Binarization.EDGES)), colour_edges(img, 16))
    with pytest.raises(DrawingError, match="no colour edges"):
        wall_mask(np.full((20, 20, 3), 200, dtype=np.uint8), Preprocess(binarization=Binarization.EDGES))
    with pytest.raises(ParameterError, match="edge step must be 1 to 255"):
        colour_edges(img, 0)
    with pytest.raises(ValueError, match="not a threshold and --invert"):
        Preprocess(binarization=Binarization.EDGES, threshold=100, invert=True)


def test_colour_edges_match_a_reference_on_random_colours() -> None:
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, (40, 50, 3), dtype=np.uint8)
    img[rng.random((40, 50)) < 0.5] = 200  # runs of one colour, so that not every pair is an edge
    ref = np.zeros((40, 50), dtype=np.uint8)
    grey = to_grey(img).astype(int)
    wide = img.astype(int)
    for (y, x), (y2, x2) in [(((y, x)), (y, x + 1)) for y in range(40) for x in range(49)] + \
            [((y, x), (y + 1, x)) for y in range(39) for x in range(50)]:  # fmt: skip
        if np.abs(wide[y, x] - wide[y2, x2]).max() > 30:
            ref[(y, x) if grey[y, x] <= grey[y2, x2] else (y2, x2)] = 1
    np.testing.assert_array_equal(colour_edges(img, 30), ref)
    assert 0 < ref.sum() < ref.size
