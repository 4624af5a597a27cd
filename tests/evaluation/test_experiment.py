from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("open3d")


def test_paper_experiment_small(tmp_path: Path) -> None:
    from plan2pcd.evaluation.experiment import paper_experiment

    res = paper_experiment(tmp_path, repetitions=1, dwell_s=0.5, speed_m_s=2.0, gaps=(0.4, 0.2))
    s = {x["map"]: x for x in res.summary}
    assert {"NonStairway0.4", "Stairway0.4", "rdm_NonStairway0.4", "LiDARmap", "faces0.2", "survey0.2"} <= set(s)
    # The map made by driving a LiDAR scores highest; the faces and survey maps from the drawing localize to
    # centimetres.
    assert s["LiDARmap"]["tp_mean"] == max(x["tp_mean"] for x in res.summary)
    for name in ("faces0.2", "survey0.2"):
        assert s[name]["error_m_median"] < 0.05 and s[name]["failures"] == 0, name
    # The stairway scan adds points to the map.
    assert (tmp_path / "maps" / "Stairway0.4.pcd").stat().st_size > (
        tmp_path / "maps" / "NonStairway0.4.pcd"
    ).stat().st_size
    for name in ("summary.md", "summary.json", "fig12_a_gap_tp.png", "fig12_b_tablet_tp.png", "fig12_c_random_tp.png",
                 "fig12_d_walls_error.png"):  # fmt: skip
        assert (tmp_path / name).is_file(), name


def test_recommend_gap_on_the_drawing_model(tmp_path: Path) -> None:
    from plan2pcd.evaluation.recommend import recommend_gap
    from plan2pcd.recipe.model import BuildRecipe
    from tests.helpers import draw_walls

    rects = [(0, 0, 1000, 20), (0, 780, 1000, 800), (0, 20, 20, 780), (980, 20, 1000, 780), (300, 300, 340, 340),
             (600, 500, 640, 540), (500, 100, 520, 300)]  # fmt: skip
    draw_walls(tmp_path / "room.png", (1000, 800), rects)
    recipe = BuildRecipe.create(tmp_path / "room.png", metres_per_pixel=0.01, walls="survey", height_m=3.0)
    # A 2.5 m gap leaves about one wall point per 2.5 m and two heights: too few for NDT's 1 m voxels (6 points
    # each) to hold a wall, so that map cannot localize; a 0.2 m gap map localizes to centimetres (docs/paper.md).
    rec = recommend_gap(recipe, gaps=(2.5, 0.2), places=6)
    assert [r.gap_m for r in rec.rows] == [2.5, 0.2] and rec.scans == 6
    coarse, fine = rec.rows
    assert rec.gap_m == 0.2
    assert fine.error_m_median < 0.05 and fine.failures == 0
    assert coarse.error_m_median > 0.2 or coarse.failures > 0
    assert "| 0.2 (best) |" in rec.table()
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        there = recommend_gap(recipe, gaps=(2.5, 0.2), places=6, scheduler=cluster.scheduler_address)
    assert there.to_dict() == rec.to_dict()  # the same rows, a gap per Dask task


@pytest.mark.parametrize("existing", [False, True])
def test_an_interrupted_experiment_leaves_nothing_partial(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, existing: bool
) -> None:
    import numpy as np

    from plan2pcd.evaluation import experiment
    from plan2pcd.geometry.transforms import matrix_from_xyzrpy
    from plan2pcd.io.pcd import write_pcd
    from plan2pcd.simulation.run import Simulation

    rng = np.random.default_rng(0)
    room = rng.uniform([0, 0, 0], [10, 8, 3], (3000, 3))
    pose = matrix_from_xyzrpy(5, 4, 1, 0, 0, 0)
    scan = (room - pose[:3, 3]).astype(np.float32)
    sim = Simulation(np.array([0.0, 0.1]), [pose, pose], [scan, scan], [np.zeros(len(scan), np.uint16)] * 2)

    def small_maps(out: Path, *args: object, **kwargs: object) -> dict[str, np.ndarray]:
        write_pcd(out / "LiDARmap.pcd", room)  # a map of the Fig. 12 panels: plotted, and interrupted there
        return {"LiDARmap": room}

    def interrupted(*args: object, **kwargs: object) -> list[Path]:
        raise RuntimeError("interrupted while plotting")

    monkeypatch.setattr(experiment, "simulate_scans", lambda *args, **kwargs: sim)
    monkeypatch.setattr(experiment, "build_maps", small_maps)
    monkeypatch.setattr(experiment, "plot_results", interrupted)
    out = tmp_path / "exp"
    if existing:  # the results of an earlier run stay as they were
        out.mkdir()
        (out / "summary.md").write_text("earlier\n")
    with pytest.raises(RuntimeError, match="interrupted"):
        experiment.paper_experiment(out, repetitions=2, dwell_s=0.5, force=existing)
    if existing:
        assert sorted(p.name for p in out.iterdir()) == ["summary.md"]
        assert (out / "summary.md").read_text() == "earlier\n"
    else:
        assert not out.exists()


def test_paper_experiment_on_dask_gives_the_same_frames(tmp_path: Path) -> None:
    from distributed import LocalCluster

    from plan2pcd.evaluation.experiment import paper_experiment

    def frames(res: object) -> list[dict[str, object]]:
        keep = ("map", "frames", "tp_mean", "nvtl_mean", "failures", "error_m_median", "error_m_max")
        return [{k: s[k] for k in keep} for s in res.summary]  # type: ignore[attr-defined]

    here = paper_experiment(tmp_path / "here", repetitions=1, dwell_s=0.5, speed_m_s=3.0, gaps=(0.4, 0.2))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        there = paper_experiment(tmp_path / "there", repetitions=1, dwell_s=0.5, speed_m_s=3.0, gaps=(0.4, 0.2),
                                 scheduler=cluster.scheduler_address)  # fmt: skip
    assert frames(there) == frames(here)
