"""Edge binarization in a build: a colour-coded plan whose zones meet without a line between them, built into a
map whose walls lie on the zones' borders, and rebuilt from its recipe."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from plan2pcd import build_map, load_recipe

MPP = 0.05


def test_zone_borders_become_walls(tmp_path: Path) -> None:
    img = np.full((120, 160, 3), 254, dtype=np.uint8)
    img[20:60, 20:80] = (248, 205, 225)  # a lilac zone, 3 x 2 m
    img[20:60, 80:140] = (207, 228, 255)  # a pale orange one beside it, no line between
    path = tmp_path / "zones.png"
    cv2.imwrite(str(path), img)
    res = build_map(path, tmp_path / "zones.pcd", metres_per_pixel=MPP, gap_m=MPP, walls="fill",
                    binarization="edges")  # fmt: skip
    # the border between the zones is the lilac zone's column 79: x = 79.5 px
    xy = res.wall_points_xy
    border = np.abs(xy[:, 0] - 79.5 * MPP) < 1e-6
    ys = np.sort(xy[border, 1])
    np.testing.assert_allclose(ys, (120 - np.arange(59, 19, -1) - 0.5) * MPP, atol=1e-6)
    # every point lies on the outline of the two zones
    u, v = xy[:, 0] / MPP - 0.5, 120 - xy[:, 1] / MPP - 0.5
    on_rect = ((np.isclose(v, 20) | np.isclose(v, 59)) & (u > 19.5) & (u < 139.5)) | \
        ((np.isclose(u, 20) | np.isclose(u, 79) | np.isclose(u, 139)) & (v > 19.5) & (v < 59.5))  # fmt: skip
    assert on_rect.all() and len(xy) == 2 * 120 + 3 * 38
    assert res.recipe_path is not None
    rebuilt = build_map(load_recipe(res.recipe_path), tmp_path / "again.pcd")
    assert (tmp_path / "again.pcd").read_bytes() == (tmp_path / "zones.pcd").read_bytes()
    assert rebuilt.recipe.preprocess.binarization.value == "edges"


def test_a_plan_of_coloured_zones_is_told_to_take_their_borders(tmp_path: Path) -> None:
    img = np.full((200, 200, 3), 254, dtype=np.uint8)
    img[20:180, 20:100] = (248, 205, 225)  # two zones over 64 % of the sheet
    img[20:180, 100:180] = (207, 228, 255)
    cv2.rectangle(img, (10, 10), (190, 190), (0, 0, 0), 3)  # an outer wall in ink
    path = tmp_path / "zones.png"
    cv2.imwrite(str(path), img)
    src = build_map(path, metres_per_pixel=MPP, walls="fill").report.figures["source"]
    assert src["suggested_options"] == ["--binarization", "edges"]
    # judged on every fourth pixel: 40 x 40 of 50 x 50 samples are zone, less the rims of one sample where the
    # zones meet the paper or each other (156 + 80)
    assert abs(src["flat_tint_share"] - (1600 - 156 - 80) / 2500) < 0.002
    edged = build_map(path, metres_per_pixel=MPP, walls="fill", binarization="edges")
    assert "source" not in edged.report.figures  # given: nothing to suggest
    ink_only = img.copy()
    ink_only[20:180, 20:180] = 254
    cv2.imwrite(str(path), ink_only)
    assert "source" not in build_map(path, metres_per_pixel=MPP, walls="fill").report.figures
