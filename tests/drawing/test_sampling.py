from __future__ import annotations

import numpy as np
import pytest

from plan2pcd.drawing.sampling import cell_links, jitter, upsample_links, voxel_grid_2d
from plan2pcd.errors import ParameterError


def _reference_vgf(mask: np.ndarray, cell: float) -> dict[tuple[int, int], tuple[float, float]]:
    rows, cols = np.nonzero(mask)
    u, v = cols + 0.5, rows + 0.5
    cx, cy = np.floor(u / cell).astype(int), np.floor(v / cell).astype(int)
    out: dict[tuple[int, int], list[tuple[float, float]]] = {}
    for a, b, uu, vv in zip(cx, cy, u, v, strict=True):
        out.setdefault((a, b), []).append((uu, vv))
    return {k: tuple(np.mean(p, axis=0)) for k, p in out.items()}


@pytest.mark.parametrize("cell", [1.0, 3.0, 4.7, 10.0])
def test_voxel_grid_matches_centroids_by_definition(cell: float) -> None:
    rng = np.random.default_rng(7)
    mask = (rng.random((53, 71)) < 0.2).astype(np.uint8)
    s = voxel_grid_2d(mask, cell)
    ref = _reference_vgf(mask, cell)
    assert len(s.cells) == len(ref)
    for (cx, cy), c in zip(s.cells, s.centroids_px, strict=True):
        np.testing.assert_allclose(c, ref[(cx, cy)], atol=1e-12)
    assert s.counts.sum() == mask.sum()


def test_voxel_grid_one_cell_by_hand() -> None:
    mask = np.zeros((4, 4), dtype=np.uint8)
    mask[0, 0] = mask[0, 1] = mask[3, 0] = 1
    s = voxel_grid_2d(mask, 4)
    np.testing.assert_allclose(s.centroids_px, [[(0.5 + 1.5 + 0.5) / 3, (0.5 + 0.5 + 3.5) / 3]])


def test_voxel_grid_rejects_bad_cell() -> None:
    with pytest.raises(ParameterError):
        voxel_grid_2d(np.ones((3, 3), np.uint8), 0)


def test_links_join_connected_cells_but_not_across_a_door() -> None:
    mask = np.zeros((10, 60), dtype=np.uint8)
    mask[1:3, 0:28] = 1
    mask[1:3, 31:60] = 1  # a 3 px opening at columns 28..30
    s = voxel_grid_2d(mask, 5)
    links = cell_links(mask, s)
    cells = s.cells
    joined = {(int(cells[a, 0]), int(cells[b, 0])) for a, b in links}
    assert (4, 5) in joined or (5, 4) in joined  # cell 5 holds 25..27 and 4 holds 20..24: connected
    assert (5, 6) not in joined and (6, 5) not in joined  # the opening separates them
    assert len(links) == len(cells) - 2  # a chain broken once


def test_upsampling_fills_links_to_the_gap_and_skips_block_diagonals() -> None:
    pts = np.array([[0.0, 0.0], [1.0, 0.0]])
    added = upsample_links(pts, np.array([[0, 1]]), gap=0.3, tolerance=0.0)
    np.testing.assert_allclose(added, [[0.25, 0], [0.5, 0], [0.75, 0]])
    # A 2 x 2 block of full cells: the diagonals are not edges of the neighbourhood graph.
    block = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    links = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
    assert len(upsample_links(block, links, gap=1.0)) == 0


def test_jitter_is_seeded_and_of_the_given_size() -> None:
    pts = np.zeros((20000, 3))
    a, b = jitter(pts, 0.05, seed=3), jitter(pts, 0.05, seed=3)
    np.testing.assert_array_equal(a, b)
    assert abs(a[:, :2].std() - 0.05) < 0.002 and not a[:, 2].any()
    assert not np.array_equal(a, jitter(pts, 0.05, seed=4))
