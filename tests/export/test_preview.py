from __future__ import annotations

import numpy as np

from plan2pcd.export.preview import CLASS_BGR, POINT_BGR, WALL_BGR, render_build_preview
from plan2pcd.geometry.calibration import PixelToMap
from plan2pcd.modes import InkClass


def test_classes_in_the_map_are_full_colour_and_left_out_ones_pale() -> None:
    image = np.full((40, 60), 255, np.uint8)
    labels = np.zeros((40, 60), np.uint8)
    labels[5:10, 5:55] = InkClass.WALL.code
    labels[20:25, 10:20] = InkClass.FURNITURE.code  # in the map (at its own height)
    labels[30:35, 30:40] = InkClass.TEXT.code  # left out
    image[labels > 0] = 0
    mask = np.isin(labels, [InkClass.WALL.code, InkClass.FURNITURE.code]).astype(np.uint8)
    to_map = PixelToMap(0.1, (0.0, 40.0))
    canvas = render_build_preview(image, mask, np.empty((0, 2)), to_map, ink_labels=labels)
    assert tuple(canvas[7, 30]) == WALL_BGR
    assert tuple(canvas[22, 15]) == CLASS_BGR[InkClass.FURNITURE]  # not painted over as wall
    pale = canvas[32, 35].astype(int)
    text = np.array(CLASS_BGR[InkClass.TEXT])
    assert tuple(pale) != tuple(text) and np.abs(pale - (0.45 * text + 0.55 * 160)).max() <= 1
    assert tuple(canvas[0, 0]) == (255, 255, 255)  # paper, faded to white
    # The map's points are drawn over everything.
    points = to_map.apply(np.array([[30.0, 7.0]]))
    dotted = render_build_preview(image, mask, points, to_map, ink_labels=labels)
    assert tuple(dotted[7, 30]) == POINT_BGR
