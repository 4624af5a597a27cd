"""Real floor plans and a real occupancy map (``../shared/data``): they build, and the map's walls are the
drawing's wall pixels."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from scipy.spatial import cKDTree

from plan2pcd import build_map
from plan2pcd.errors import DrawingError

PLANS = [
    ("floorplans_fp2b/example.png", {}),
    ("floorplans_fp2b/example2.png", {}),
    ("floorplans_fp2b/example3.png", {}),
    ("floorplans_fp2b/example4.png", {}),
    ("floorplans_fp2b/example5.png", {"walls": "outline"}),
    ("floorplans_fp2b/example6.png", {"binarization": "adaptive", "block_size_px": 51, "min_area_px": 200}),
    ("floorplans_deepfloorplan/45719584.jpg", {}),
    ("floorplans_deepfloorplan/45765448.jpg", {"walls": "outline"}),
    ("floorplans_deepfloorplan/47541863.jpg", {}),
    ("occupancy_willow_garage/willow-full-0.05.pgm", {"threshold": 100, "binarization": "fixed"}),
    ("occupancy_willow_garage/willow-full.pgm", {"threshold": 100, "binarization": "fixed"}),
]


@pytest.mark.parametrize(("name", "options"), PLANS, ids=[Path(p).name for p, _ in PLANS])
def test_real_plan_builds_with_walls_on_the_wall_pixels(shared_data: Path, name: str, options: dict[str, Any]) -> None:
    path = shared_data / name
    if not path.is_file():
        pytest.skip(f"{path} not present")
    mpp = 0.1 if name.endswith("willow-full.pgm") else 0.05 if "willow" in name else 0.02
    gap = 0.2
    res = build_map(path, metres_per_pixel=mpp, gap_m=gap, **{"walls": "fill", "ink": "all", **options})
    assert res.wall_mask is not None
    mask = res.wall_mask
    from plan2pcd.drawing.cleanup import outline

    surface = outline(mask) if options.get("walls") == "outline" else mask
    # Every map point lies within gap/2 + one pixel of a wall pixel ...
    dist_px = cv2.distanceTransform((surface == 0).astype(np.uint8), cv2.DIST_L2, 5)
    uv = res.pixel_to_map.inverse(res.wall_points_xy)
    col = np.clip(np.floor(uv[:, 0]).astype(int), 0, mask.shape[1] - 1)
    row = np.clip(np.floor(uv[:, 1]).astype(int), 0, mask.shape[0] - 1)
    assert (dist_px[row, col] * mpp).max() <= gap / 2 + mpp + 1e-6
    # ... and every wall pixel has a map point within a gap (plus a pixel, for centroids of coarse pixels).
    ink = np.argwhere(surface)[:, ::-1] + 0.5
    # numpy's stubs type an integer array plus a float as floating[Any]; the result is float64.
    d, _ = cKDTree(res.wall_points_xy).query(res.pixel_to_map.apply(ink))  # type: ignore[arg-type]
    assert d.max() <= gap + mpp
    z = np.unique(res.points[:, 2])
    assert len(res.points) == len(res.wall_points_xy) * len(z)


def test_classify_refuses_an_occupancy_grid_given_as_an_image(shared_data: Path) -> None:
    """A SLAM map's cells are not a drawing's ink: --ink classify keeps 0.1 % of them as walls and stops."""
    path = shared_data / "occupancy_willow_garage" / "willow-full-0.05.pgm"
    if not path.is_file():
        pytest.skip(f"{path} not present")
    with pytest.raises(DrawingError, match=r"--ink classify took only 0\.1% of the ink as walls or columns .*"
                                           r"build it from its map\.yaml"):  # fmt: skip
        build_map(path, metres_per_pixel=0.05, gap_m=0.2, walls="fill", threshold=90, ink="classify")


def test_an_occupancy_grid_image_is_refused_with_otsu(shared_data: Path) -> None:
    """A SLAM map's PGM given as a drawing: Otsu would make its unknown space wall (44,892 wall points against
    5,454 with --threshold 90); the build stops and names the fix."""
    path = shared_data / "occupancy_willow_garage" / "willow-full-0.05.pgm"
    if not path.is_file():
        pytest.skip(f"{path} not present")
    with pytest.raises(DrawingError, match=r"looks like a ROS occupancy grid \(46% of its pixels are the unknown"):
        build_map(path, metres_per_pixel=0.05, gap_m=0.2, walls="fill")

