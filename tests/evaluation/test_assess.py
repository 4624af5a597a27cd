"""The localizability map: a room passes, a long featureless corridor shows its weak direction."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from plan2pcd import build_map
from plan2pcd.drawing.survey import InkFaces
from plan2pcd.errors import OutputError, ParameterError
from plan2pcd.evaluation.assess import AssessConfig, Cell, assess_map, write_assessment
from tests.helpers import draw_walls

MPP = 0.05
H_PX = 220  # 11 m
# A 10 x 10 m room (walls 0.2 m), open on its right to a corridor 2.5 m wide that runs 32 m to x = 42 m.
WALLS_M = [(0, 0, 10, 0.2), (0, 9.8, 10, 10), (0, 0, 0.2, 10), (9.8, 0, 10, 3.75), (9.8, 6.25, 10, 10),
           (10, 3.55, 42, 3.75), (10, 6.25, 42, 6.45), (41.8, 3.75, 42, 6.25)]  # fmt: skip


def _px(r: tuple[float, float, float, float]) -> tuple[int, int, int, int]:
    x0, y0, x1, y1 = r
    return (round(x0 / MPP), H_PX - round(y1 / MPP), round(x1 / MPP), H_PX - round(y0 / MPP))


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    d = tmp_path_factory.mktemp("corridor")
    draw_walls(d / "plan.png", (round(42.5 / MPP), H_PX), [_px(r) for r in WALLS_M])
    res = build_map(d / "plan.png", d / "map.pcd", metres_per_pixel=MPP, gap_m=0.2, walls="survey",
                    survey_close_m=0.5, survey_spacing_m=1.0)  # fmt: skip
    return d, res


def _ratio(c: Cell) -> float:
    return c.ellipse_m[0] / c.ellipse_m[1]


def test_room_passes_corridor_is_weak_along_its_length(site: tuple[Path, object], tmp_path: Path) -> None:
    _, res = site
    cfg = AssessConfig(spacing_m=1.0, headings=2, trials=1, drift_m=0.1, drift_deg=1.0, seed=3)
    a = assess_map(res.points, res.recipe, config=cfg)  # type: ignore[attr-defined]
    room = [c for c in a.cells if c.x < 9.5]
    corridor = [c for c in a.cells if 14 < c.x < 38]
    assert len(room) >= 40 and len(corridor) >= 40 and all(3.75 < c.y < 6.25 for c in corridor)
    assert np.mean([a.localizes(c) for c in room]) >= 0.85
    # The corridor's position ellipses are long along it (x), the room's round.
    along = [c for c in corridor if math.isfinite(c.ellipse_m[0])]
    assert len(along) >= 0.7 * len(corridor)
    assert np.median([_ratio(c) for c in along]) > 2 * np.nanmedian([_ratio(c) for c in room])
    assert np.median([min(c.ellipse_m[2], 180 - c.ellipse_m[2]) for c in along]) < 10
    for c in corridor:  # each corridor cell fails, or shows its weak direction along the corridor
        assert not a.localizes(c) or (_ratio(c) > 1.8 and min(c.ellipse_m[2], 180 - c.ellipse_m[2]) < 20), c
    # a cell where no start passed has no ellipse (NaN), which the files must write as null
    a.cells[0] = dataclasses.replace(a.cells[0], passes=0, ellipse_m=(math.nan, math.nan, math.nan))
    files = write_assessment(tmp_path / "out", a, res.recipe)  # type: ignore[attr-defined]
    assert [p.name for p in files] == ["heatmap.png", "cells.csv", "cells.geojson", "summary.json"]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["cells"] == len(a.cells) and summary["share_localized"] == pytest.approx(a.share_localized, 1e-3)
    def strict(text: str) -> Any:  # JSON has no NaN or Infinity: a cell without an ellipse writes null
        return json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))

    geo = strict((tmp_path / "out" / "cells.geojson").read_text())
    strict((tmp_path / "out" / "summary.json").read_text())
    assert len(geo["features"]) == len(a.cells)
    assert any(f["properties"]["ellipse_m"][0] is None for f in geo["features"])
    assert (tmp_path / "out" / "cells.csv").read_text().count("\n") == len(a.cells) + 1
    with pytest.raises(OutputError, match="exists"):
        write_assessment(tmp_path / "out", a, res.recipe)  # type: ignore[attr-defined]


def test_dask_workers_give_the_same_cells(site: tuple[Path, object]) -> None:
    from distributed import LocalCluster

    _, res = site
    cfg = AssessConfig(spacing_m=3.0, headings=1, trials=1, seed=1)
    here = assess_map(res.points, res.recipe, config=cfg)  # type: ignore[attr-defined]
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        there = assess_map(res.points, res.recipe, config=cfg, scheduler=cluster.scheduler_address,  # type: ignore[attr-defined]
                           chunks=3)  # fmt: skip
    assert json.dumps([c.to_dict() for c in there.cells]) == json.dumps([c.to_dict() for c in here.cells])  # NaN too


def test_bad_configs() -> None:
    with pytest.raises(ParameterError, match="spacing_m > 0"):
        AssessConfig(spacing_m=0)
    with pytest.raises(ParameterError, match="trials >= 1"):
        AssessConfig(trials=0)
    with pytest.raises(ParameterError, match="finite"):
        AssessConfig(drift_m=math.nan)


def test_autoware_judge_and_the_initial_pose_search(site: tuple[Path, object]) -> None:
    _, res = site
    cfg = AssessConfig(spacing_m=4.0, headings=1, trials=1, seed=2, judge="autoware", initial_particles=12)
    a = assess_map(res.points, res.recipe, config=cfg)  # type: ignore[attr-defined]
    s = a.summary()
    assert s["judge"] == "autoware" and a.judge == "autoware"
    assert all(c.initial_found in (0.0, 1.0) for c in a.cells)
    assert s["initial_pose_found"] == pytest.approx(np.mean([c.initial_found for c in a.cells]), abs=1e-4)
    assert s["skipped_starts"] == sum(c.skipped for c in a.cells)
    # Autoware's covariance is raised to its fixed 0.0225 m^2 along the vehicle's axes, so each trace is at least
    # 0.045 and no ellipse's major axis is under 0.15 m.
    majors = [c.ellipse_m[0] for c in a.cells if math.isfinite(c.ellipse_m[0])]
    assert majors and min(majors) >= math.sqrt(0.0225) - 1e-6
    assert any(c.passes for c in a.cells)


def test_a_map_off_the_drawing_is_refused_with_both_extents(site: tuple[Path, object]) -> None:
    from plan2pcd.errors import InputError

    _, res = site
    far = res.points + np.array([500.0, 0.0, 0.0])  # type: ignore[attr-defined]
    with pytest.raises(InputError, match=r"do not overlap: the map spans x 500\.\d\.\.5\d\d\.\d.*drawing's walls x"):
        assess_map(far, res.recipe, config=AssessConfig(spacing_m=4.0, headings=1, trials=1))  # type: ignore[attr-defined]
    with pytest.raises(ParameterError, match="judge pcl or autoware"):
        AssessConfig(judge="gicp")


def test_a_scene_without_free_space_or_returns_is_refused(site: tuple[Path, object]) -> None:
    from plan2pcd.errors import InputError
    from plan2pcd.simulation.scene import Box, Scene, Wall

    _, res = site
    cfg = AssessConfig(spacing_m=4.0, headings=1, trials=1)
    solid = Scene(boxes=[Box(rect_m=(-1, -1, 43, 11), height_m=3.0)])  # the whole floor filled
    with pytest.raises(InputError, match="no free space at the drawing's places: all"):
        assess_map(res.points, res.recipe, solid, config=cfg)  # type: ignore[attr-defined]
    elsewhere = Scene(walls=[Wall(rect_m=(500, 500, 510, 500.2))], floor=False)  # nothing near the places
    with pytest.raises(InputError, match="nothing to see at the drawing's places"):
        assess_map(res.points, res.recipe, elsewhere, config=cfg)  # type: ignore[attr-defined]


def test_a_scene_alone_gives_the_floor(tmp_path: Path) -> None:
    from plan2pcd.errors import InputError
    from plan2pcd.simulation.lidar import VLP16
    from plan2pcd.simulation.run import lidar_map, simulate_scans
    from plan2pcd.simulation.scene import Box, Scene, Wall
    from plan2pcd.simulation.trajectory import TestPointsTrajectory, Trajectory

    # A 12 x 9 m room with a partition and a 1.5 m machine; its LiDAR map from a short drive.
    scene = Scene(walls=[Wall(rect_m=(0, 0, 12, 0.2)), Wall(rect_m=(0, 8.8, 12, 9)), Wall(rect_m=(0, 0.2, 0.2, 8.8)),
                         Wall(rect_m=(11.8, 0.2, 12, 8.8)), Wall(rect_m=(4, 3, 4.5, 6))],
                  boxes=[Box(rect_m=(8, 2, 9, 3), height_m=1.5)], test_points={"A": (2.0, 7.0, 0.0)})  # fmt: skip
    run = simulate_scans(scene, VLP16, Trajectory(test_points=TestPointsTrajectory(order=["A"], dwell_s=0.3)), seed=0)
    cfg = AssessConfig(spacing_m=1.5, headings=1, trials=1, seed=4)
    a = assess_map(lidar_map(run, 0.1), None, scene, cfg)
    xy = np.array([(c.x, c.y) for c in a.cells])
    assert len(xy) >= 20
    assert ((xy > [0.7, 0.7]) & (xy < [11.3, 8.3])).all()  # inside the room, clear of its walls
    in_partition = (xy[:, 0] > 3.9) & (xy[:, 0] < 4.6) & (xy[:, 1] > 2.9) & (xy[:, 1] < 6.1)
    in_machine = (xy[:, 0] > 7.9) & (xy[:, 0] < 9.1) & (xy[:, 1] > 1.9) & (xy[:, 1] < 3.1)
    assert not in_partition.any() and not in_machine.any()
    assert a.share_localized > 0.5 and a.summary()["floor"] == "the scene"  # a map of one short stop
    assert (tmp_path / "out" / "heatmap.png") in write_assessment(tmp_path / "out", a)
    open_plan = Scene(walls=[Wall(rect_m=(0, 0, 12, 0.2))])  # one wall encloses nothing
    with pytest.raises(InputError, match="no free space enclosed by its walls"):
        assess_map(lidar_map(run, 0.1), None, open_plan, cfg)
    with pytest.raises(ParameterError, match="got neither"):
        assess_map(lidar_map(run, 0.1), None, None, cfg)


def test_an_occupancy_maps_building_has_its_surfaces_at_the_cells_centres(tmp_path: Path) -> None:
    """With no scene, an occupancy map's building is its cells extruded, and the simulated scans' hits lie at the
    occupied cells' centres, where its survey map has its walls: the survey map of a room localizes there."""
    import cv2
    import yaml

    from plan2pcd.evaluation.assess import drawing_floor
    from plan2pcd.simulation.lidar import VLP16
    from plan2pcd.simulation.raycast import Raycaster
    from plan2pcd.validation import revised

    pytest.importorskip("open3d")
    res_m, origin = 0.1, (1.5, -2.0)
    img = np.full((60, 80), 205, dtype=np.uint8)
    img[5:55, 5:75] = 0
    img[6:54, 6:74] = 254  # a 6.8 x 4.8 m room inside walls one cell thick
    cv2.imwrite(str(tmp_path / "room.pgm"), img)
    (tmp_path / "room.yaml").write_text(yaml.safe_dump({"image": "room.pgm", "resolution": res_m, "negate": 0,
                                                        "origin": [origin[0], origin[1], 0.0], "occupied_thresh": 0.65,
                                                        "free_thresh": 0.196}))  # fmt: skip
    built = build_map(tmp_path / "room.yaml", gap_m=0.2, walls="survey")
    _, model, _, surface = drawing_floor(built.recipe, 2.0, 0.5)
    assert surface is not None
    truth = np.eye(4)
    truth[:3, 3] = (origin[0] + 4.0, origin[1] + 3.0, VLP16.mount_height_m)
    rc = Raycaster(model, revised(VLP16, range_noise_m=0.0))
    for moved, x in ((None, origin[0] + 0.6), (surface.move, origin[0] + 0.55)):  # the boxes' face, column 5's centre
        scan = rc.scan(truth, np.random.default_rng(0), moved=moved) + truth[:3, 3]
        west = (scan[:, 0] < origin[0] + 1.0) & (scan[:, 2] > 0.2) & (np.abs(scan[:, 1] - truth[1, 3]) < 1.0)
        assert west.sum() > 20
        np.testing.assert_allclose(scan[west, 0], x, atol=1e-4)
    noisy = Raycaster(model, VLP16).scan(truth, np.random.default_rng(0), moved=surface.move) + truth[:3, 3]
    west = (noisy[:, 0] < origin[0] + 1.0) & (noisy[:, 2] > 0.2) & (np.abs(noisy[:, 1] - truth[1, 3]) < 1.0)
    assert abs(float(np.median(noisy[west, 0])) - (origin[0] + 0.55)) < 0.01  # the range noise added after
    # 1 m voxels: 2 m ones are coarse in a room this small
    cfg = AssessConfig(spacing_m=2.0, headings=2, trials=2, resolution_m=1.0, leaf_m=0.5)
    a = assess_map(built.points, built.recipe, config=cfg)
    assert sum(c.passes for c in a.cells) >= 0.85 * sum(c.starts for c in a.cells) and a.figures["places"] >= 4
    cv2.imwrite(str(tmp_path / "room.png"), img)
    drawn = build_map(tmp_path / "room.png", metres_per_pixel=res_m, threshold=100, gap_m=0.2, walls="survey")
    # a drawing's surfaces are its ink's faces: here, with cells of one pixel, its boxes' faces (column 6's west
    # edge, 0.6 m from the drawing's left edge, where its map frame starts)
    _, model, _, surface = drawing_floor(drawn.recipe, 2.0, 0.5)
    assert isinstance(surface, InkFaces)
    scan = Raycaster(model, revised(VLP16, range_noise_m=0.0)).scan(truth, np.random.default_rng(0),
                                                                   moved=surface.move) + truth[:3, 3]  # fmt: skip
    west = (scan[:, 0] < 1.0) & (scan[:, 2] > 0.2) & (np.abs(scan[:, 1] - 3.0) < 1.0)
    assert west.sum() > 20
    np.testing.assert_allclose(scan[west, 0], 0.6, atol=1e-4)
