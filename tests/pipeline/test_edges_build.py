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
