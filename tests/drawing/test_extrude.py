from __future__ import annotations

import numpy as np

from plan2pcd.drawing.extrude import building_inside, interior_cells, outer_walls, without_pockets


def _building() -> np.ndarray:
    """A 30 x 50 cell building (1-cell walls) with a 2-cell door in its south wall; inside it a closed 3 x 3 cell
    store room, and a pocket 1 cell wide and 30 long between the two lines of a double-line wall."""
    occ = np.zeros((40, 60), dtype=np.uint8)
    occ[5, 5:56] = occ[35, 5:56] = 1
    occ[5:36, 5] = occ[5:36, 55] = 1
    occ[35, 20:22] = 0  # the door
    occ[9:14, 40:45] = 1
    occ[10:13, 41:44] = 0  # the store room's 3 x 3 free cells
    occ[20, 10:42] = occ[22, 10:42] = 1
    occ[20:23, 10] = occ[20:23, 41] = 1  # the double line's ends: the pocket is row 21, columns 11 to 40
    return occ


def test_interior_cells_close_the_door_or_let_the_outside_in() -> None:
    occ = _building()
    closed = interior_cells(occ, 3)
    assert closed[6:35, 6:55][occ[6:35, 6:55] == 0].all()  # every free cell inside the walls
    assert not closed[occ > 0].any() and not closed[:5].any() and not closed[36:].any()
    opened = interior_cells(occ, 1)  # a door wider than the closing: the hall is outside
    assert not opened[30, 30] and opened[11, 42] and opened[21, 25]  # the enclosed rooms stay inside


def test_without_pockets_by_area_and_by_width() -> None:
    inside = interior_cells(_building(), 3)
    hall, store, pocket = (30, 30), (11, 42), (21, 25)
    by_area = without_pockets(inside, 20)
    assert by_area[hall] and not by_area[store] and by_area[pocket]  # 9 cells go, the 30-cell pocket stays
    by_width = without_pockets(inside, 20, 2.5)
    assert by_width[hall] and not by_width[store] and not by_width[pocket]  # 2 cells wide at most
    np.testing.assert_array_equal(by_width, building_inside(_building(), 3, 20, 2.5))
    assert int(by_width.sum()) == int(inside.sum()) - 9 - 30
    assert not without_pockets(np.zeros((5, 5), dtype=bool), 1, 2.0).any()


def test_outer_walls_are_the_cells_next_to_the_outside() -> None:
    occ = _building()
    occ[6:9, 5] = 0  # a 3-cell gap in the west wall: closed by the closing, the wall beside it still outer
    occ[6:34, 57] = 1  # a second wall line 2 cells outside the east wall
    outer = outer_walls(occ, 5, 1.5)
    # the four walls, and the east wall's outer line; the east wall itself lies 3 cells in (the cells between
    # the lines are closed by the closing, so they are not outside)
    assert outer[5, 5:56].all() and outer[35, 5:20].all() and outer[9:36, 5].all() and outer[6:34, 57].all()
    assert not outer[7:33, 55].any()  # (its end cells lie diagonally beside the outside past the line's ends)
    # the store room, the double line and everything else inside stand inside
    assert not outer[9:14, 40:45].any() and not outer[20:23, 10:42].any()
    expected = occ.copy()
    expected[6:35, 6:56] = 0  # inside the west wall's line, the east wall (but its end cells) included
    expected[6, 55] = expected[33:35, 55] = 1
    np.testing.assert_array_equal(outer, expected)
    deeper = outer_walls(occ, 5, 3.0)  # 3 cells deep: the east wall too
    assert deeper[6:34, 55].all() and not deeper[9:14, 40:45].any()
    # a wall along the grid's edge is outer; so is every cell where nothing is enclosed
    edge = np.zeros((10, 10), dtype=np.uint8)
    edge[0, :] = edge[9, :] = edge[:, 0] = edge[:, 9] = 1
    edge[4:6, 4:6] = 1
    np.testing.assert_array_equal(outer_walls(edge, 1, 1.0), edge - (np.arange(10)[:, None] // 4 == 1) *
                                  (np.arange(10)[None, :] // 4 == 1) * edge)  # fmt: skip
    line = np.zeros((10, 10), dtype=np.uint8)
    line[5, 1:9] = 1
    np.testing.assert_array_equal(outer_walls(line, 1, 1.0), line)
