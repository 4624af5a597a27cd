from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
from scipy.spatial import cKDTree

from plan2pcd import build_map, load_recipe
from plan2pcd.edits.merging import merge_points
from plan2pcd.edits.registration import pose_from_correspondences
from plan2pcd.errors import PlacementError
from plan2pcd.geometry.transforms import matrix_from_xyzrpy, pose_error, pose_from_at, transform_points
from plan2pcd.io.pcd import read_pcd, write_pcd
from plan2pcd.pipeline.edit import merge_scan
from tests.helpers import draw_walls

MPP = 0.01
# A 10 x 8 m room with 0.2 m walls; inner faces at x = 0.2, 9.8 and y = 0.2, 7.8.
ROOM = [(0, 0, 1000, 20), (0, 780, 1000, 800), (0, 20, 20, 780), (980, 20, 1000, 780)]
BOX = (8.5, 0.8, 9.3, 1.4, 0.9)  # x0, y0, x1, y1, height: a machine the drawing does not show
T_TRUE = matrix_from_xyzrpy(8.0, 1.5, 0.0, 0.0, 0.0, math.radians(30))


def _rect_surface(
    rng: np.random.Generator, o: npt.ArrayLike, u: npt.ArrayLike, v: npt.ArrayLike, density: float = 400
) -> npt.NDArray[np.float64]:
    o, u, v = map(np.asarray, (o, u, v))
    n = int(np.linalg.norm(np.cross(u, v)) * density)
    a, b = rng.random((2, n))
    pts: npt.NDArray[np.float64] = o + a[:, None] * u + b[:, None] * v
    return pts


def _scan_in_map(rng: np.random.Generator, with_keyframe: bool = True) -> npt.NDArray[np.float64]:
    x0, y0, x1, y1, h = BOX
    parts = [
        _rect_surface(rng, (x0, y0, h), (x1 - x0, 0, 0), (0, y1 - y0, 0)),
        _rect_surface(rng, (x0, y0, 0), (x1 - x0, 0, 0), (0, 0, h)),
        _rect_surface(rng, (x0, y1, 0), (x1 - x0, 0, 0), (0, 0, h)),
        _rect_surface(rng, (x0, y0, 0), (0, y1 - y0, 0), (0, 0, h)),
        _rect_surface(rng, (x1, y0, 0), (0, y1 - y0, 0), (0, 0, h)),
    ]
    if with_keyframe:  # the room's corner, scanned with the machine
        parts += [_rect_surface(rng, (9.8, 0.2, 0), (0, 2.3, 0), (0, 0, 2.0)),
                  _rect_surface(rng, (7.3, 0.2, 0), (2.5, 0, 0), (0, 0, 2.0))]  # fmt: skip
    return np.concatenate(parts) + rng.normal(0, 0.005, (sum(len(p) for p in parts), 3))


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("site")
    draw_walls(d / "room.png", (1000, 800), ROOM)
    build_map(d / "room.png", d / "map.pcd", metres_per_pixel=MPP, gap_m=0.1, height_m=2.5, walls="outline")
    rng = np.random.default_rng(5)
    # numpy's stub types linalg.inv of a float64 matrix as floating[Any]; the result is float64.
    write_pcd(d / "scan.pcd", transform_points(np.linalg.inv(T_TRUE), _scan_in_map(rng)))  # type: ignore[arg-type]
    return {"dir": d}


def test_recovers_a_start_1m_and_15deg_off(site: dict[str, Path], tmp_path: Path) -> None:
    d = site["dir"]
    start = T_TRUE @ matrix_from_xyzrpy(0.7, -0.7, 0, 0, 0, math.radians(15))  # 0.99 m and 15 degrees off
    rep = merge_scan(d / "map.pcd", d / "scan.pcd", tmp_path / "out.pcd", T_map_scan_init=start,
                     preview=tmp_path / "p.png")  # fmt: skip
    dt, dr = pose_error(rep.placement.T_map_scan, T_TRUE)
    assert dt < 0.02 and dr < 0.5, (dt, dr)
    assert rep.placement.verdict == "good" and rep.rebuildable
    assert (tmp_path / "p.png").stat().st_size > 10_000


def test_merged_map_has_the_machine_at_the_map_density(site: dict[str, Path], tmp_path: Path) -> None:
    d = site["dir"]
    rep = merge_scan(d / "map.pcd", d / "scan.pcd", tmp_path / "out.pcd", T_map_scan_init=pose_from_at(8.1, 1.4, 28))
    base = read_pcd(d / "map.pcd").points
    out = read_pcd(tmp_path / "out.pcd").points
    assert len(out) == len(base) + rep.outcome.added
    added = out[len(base) :]
    x0, y0, x1, y1, h = BOX
    near_box = (added[:, 0] > x0 - 0.1) & (added[:, 0] < x1 + 0.1) & (added[:, 1] > y0 - 0.1) & (added[:, 1] < y1 + 0.1)
    assert near_box.mean() > 0.95 and added[:, 2].max() <= h + 0.05  # only the machine was added
    assert rep.outcome.keyframe_dropped > 0.3 * (rep.outcome.keyframe_dropped + rep.outcome.added)
    # Voxel filtered to the 0.1 m gap: one point per 0.1 m voxel, about one per 0.1 x 0.1 m of surface.
    assert _one_per_voxel(added, 0.1)
    area = (x1 - x0) * (y1 - y0) + 2 * (x1 - x0 + y1 - y0) * h
    assert 0.7 < len(added) / (area / 0.1**2) < 1.6
    # The recipe beside the merged map rebuilds it byte for byte.
    recipe = load_recipe(tmp_path / "out.yaml")
    assert len(recipe.merges) == 1 and recipe.merges[0].scan_sha256
    build_map(recipe, tmp_path / "again.pcd")
    assert (tmp_path / "again.pcd").read_bytes() == (tmp_path / "out.pcd").read_bytes()


def test_a_scan_with_nothing_in_common_is_refused(site: dict[str, Path], tmp_path: Path) -> None:
    d = site["dir"]
    rng = np.random.default_rng(1)
    write_pcd(tmp_path / "blob.pcd", rng.normal(0, 0.3, (3000, 3)) + np.array([0, 0, 1.0]))
    with pytest.raises(PlacementError, match="too little in common"):
        merge_scan(d / "map.pcd", tmp_path / "blob.pcd", tmp_path / "out.pcd", T_map_scan_init=pose_from_at(5, 4, 0))
    assert not (tmp_path / "out.pcd").exists() and not (tmp_path / "out.yaml").exists()


def test_replace_footprint() -> None:
    rng = np.random.default_rng(2)
    wall = _rect_surface(rng, (0, 0, 0), (10, 0, 0), (0, 0, 2))
    stale: np.ndarray = _rect_surface(rng, (4, 4, 0), (1, 0, 0), (0, 0, 2))  # a "machine" that has been moved away
    map_pts = np.concatenate([wall, stale])
    obj = _rect_surface(rng, (3.8, 3.8, 1.0), (1.4, 0, 0), (0, 0.6, 0))  # the real object's top, over the stale one
    kept = merge_points(map_pts, obj, 0.1, replace_footprint=False)
    gone = merge_points(map_pts, obj, 0.1, replace_footprint=True, floor_z=0.0)
    assert kept.map_removed == 0 and gone.map_removed > 0
    stale = (gone.points[:, 1] > 3.9) & (gone.points[:, 1] < 4.1) & (gone.points[:, 2] < 0.9)
    assert not stale.any()
    assert (np.abs(gone.points[:, 1]) < 0.01).sum() == (np.abs(map_pts[:, 1]) < 0.01).sum()  # the wall stays


def test_pose_from_two_correspondences() -> None:
    scan_xy = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    t = pose_from_at(3.0, -1.0, 40.0)
    map_xy = transform_points(t, np.c_[scan_xy, np.zeros(3)])[:, :2]
    est = pose_from_correspondences(scan_xy[:2], map_xy[:2])
    np.testing.assert_allclose(est, t, atol=1e-9)
    from plan2pcd.errors import ParameterError

    with pytest.raises(ParameterError, match="two or more"):
        pose_from_correspondences(scan_xy[:1], map_xy[:1])


def test_chair_scan_lands_where_it_was_put(shared_data: Path, site: dict[str, Path], tmp_path: Path) -> None:
    chair = shared_data / "tablet_scan_chair" / "export.obj"
    d = site["dir"]
    at = pose_from_at(5.0, 4.0, 90.0)
    rep = merge_scan(d / "map.pcd", chair, tmp_path / "out.pcd", T_map_scan_init=at, up="y", refine=False)
    from plan2pcd.io.scans import read_scan

    scan = read_scan(chair, up="y")
    expected_centre = transform_points(at, scan.points).mean(axis=0)
    added = read_pcd(tmp_path / "out.pcd").points[-rep.outcome.added :]
    assert np.abs(added.mean(axis=0) - expected_centre).max() < 0.1
    assert _one_per_voxel(added, 0.1)
    spacing = cKDTree(added).query(added, k=2)[0][:, 1]
    assert 0.03 < np.median(spacing) < 0.12


def _one_per_voxel(points: np.ndarray, size: float) -> bool:
    keys = np.floor(points.astype(np.float32) * np.float32(1 / size)).astype(np.int64)
    return len(np.unique(keys, axis=0)) == len(points)


def test_merge_command(site: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from plan2pcd.cli import main

    d = site["dir"]
    code = main(["merge", str(d / "map.pcd"), str(d / "scan.pcd"), "-o", str(tmp_path / "o.pcd"),
                 "--at", "8.2,1.3,25", "--json"])  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["placement"]["verdict"] == "good" and out["added"] > 0
    code = main(["merge", str(d / "map.pcd"), str(d / "scan.pcd"), "-o", str(tmp_path / "o.pcd")])
    assert code == 1 and "expected a rough pose" in capsys.readouterr().err
    code = main(["merge", str(d / "map.pcd"), str(tmp_path / "none.ply"), "-o", str(tmp_path / "p.pcd"),
                 "--at", "1,1,0"])  # fmt: skip
    assert code == 1 and "scan not found" in capsys.readouterr().err


def _stairway_ply(path: Path, T_map_scan: np.ndarray, rng: np.random.Generator) -> None:
    """A vertex-only PLY (what scanning apps export as a point cloud) of an 8-step flight against the room's
    wall y = 0.2, without the wall itself: nothing level in an outline map constrains its height or tilt."""
    parts = []
    for k in range(8):
        parts.append(_rect_surface(rng, (6.0 + 0.3 * k, 0.2, 0.2 * (k + 1)), (0.3, 0, 0), (0, 1.0, 0), 900))
        parts.append(_rect_surface(rng, (6.0 + 0.3 * k, 0.2, 0.2 * k), (0, 1.0, 0), (0, 0, 0.2), 900))
    # numpy's stub types linalg.inv of a float64 matrix as floating[Any]; the result is float64.
    local = transform_points(np.linalg.inv(T_MAP_STAIRS), np.concatenate(parts))  # type: ignore[arg-type]
    header = (f"ply\nformat ascii 1.0\nelement vertex {len(local)}\n"
              "property float x\nproperty float y\nproperty float z\nend_header\n")  # fmt: skip
    with path.open("w") as f:
        f.write(header)
        np.savetxt(f, local, fmt="%.4f")


T_MAP_STAIRS = matrix_from_xyzrpy(6.5, 0.8, 0.0, 0.0, 0.0, math.radians(20))


def test_merge_of_a_point_cloud_ply_onto_an_outline_map_ends_cleanly(
    site: dict[str, Path], tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    # An outline map has no floor, so the registration keeps the given height; a tilt it finds used to meet a
    # read-only matrix from Open3D ("assignment destination is read-only"), and a vertex-only PLY made Open3D
    # print a warning in colour codes before anything else.
    from plan2pcd.cli import main

    _stairway_ply(tmp_path / "stairs.ply", T_MAP_STAIRS, np.random.default_rng(3))
    capfd.readouterr()
    code = main(["merge", str(site["dir"] / "map.pcd"), str(tmp_path / "stairs.ply"), "--at", "6.8,0.6,15",
                 "-o", str(tmp_path / "out.pcd"), "--json"])  # fmt: skip
    out, err = capfd.readouterr()
    assert "Open3D" not in out + err and "\x1b[" not in out + err
    if code == 0:
        rep = json.loads(out)
        placed = np.array(rep["placement"]["T_map_scan"])
        assert placed[2, 3] == 0.0  # the given height is kept: walls alone do not tell it
        assert rep["added"] > 0 and (tmp_path / "out.pcd").is_file()
    else:  # refused with one line, nothing written
        assert code == 1 and err.startswith("plan2pcd: error: ") and err.count("\n") == 1
        assert not (tmp_path / "out.pcd").exists()


def test_a_scan_placed_far_off_is_refused() -> None:
    from plan2pcd.errors import InputError

    room = np.random.default_rng(0).uniform(0, 10, (500, 3))
    with pytest.raises(InputError, match="the scan placed in the map: expected coordinates within 1e\\+06 m"):
        merge_points(room, room + np.array([1e12, 0.0, 0.0]), 0.2)
