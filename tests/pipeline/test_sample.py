"""The bundled sample factory: the shipped files are what the generator makes, and the map matches the truth."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from plan2pcd import build_map, load_recipe
from plan2pcd.modes import WallMode
from plan2pcd.sample import generate, sample_path, sample_truth, write_sample
from plan2pcd.validation import revised
from tests.helpers import distance_to_rects


def test_shipped_drawing_is_the_generated_one() -> None:
    shipped = cv2.imread(str(sample_path("factory.png")), cv2.IMREAD_GRAYSCALE)
    np.testing.assert_array_equal(shipped, generate.render())
    truth = sample_truth()
    assert truth == generate.truth()


def test_truth_walls_are_the_wall_ink() -> None:
    truth = sample_truth()
    img = cv2.imread(str(sample_path("factory.png")), cv2.IMREAD_GRAYSCALE)
    assert img is not None
    for wall in truth["walls"]:
        x0, y0, x1, y1 = wall["rect_m"]
        u0, v1 = generate.m_to_px(x0, y0)
        u1, v0 = generate.m_to_px(x1, y1)
        assert (img[round(v0) : round(v1), round(u0) : round(u1)] == 0).all(), wall["name"]


@pytest.mark.parametrize("walls", ["fill", "outline"])
def test_sample_map_matches_the_truth(tmp_path: Path, walls: str) -> None:
    write_sample(tmp_path)
    recipe = load_recipe(tmp_path / "factory_recipe.yaml")
    recipe = revised(recipe, sampling={"walls": WallMode(walls)})
    res = build_map(recipe, tmp_path / "factory.pcd")
    truth = sample_truth()
    rects = [tuple(w["rect_m"]) for w in truth["walls"]]
    gap = recipe.sampling.gap_m
    assert res.scale.metres_per_pixel == pytest.approx(truth["metres_per_pixel"])
    assert all(abs(p["residual_m"]) < 1e-9 for p in res.report.to_dict()["scale"]["pairs"])
    d = distance_to_rects(res.wall_points_xy, rects)
    assert d.max() <= gap / 2 + truth["metres_per_pixel"]  # no text, machines, dimension lines or title block
    for door in truth["doors"]:  # openings stay open
        a, b = np.array(door["from_m"]), np.array(door["to_m"])
        mid = (a + b) / 2
        half = np.linalg.norm(b - a) / 2 - gap / 2 - truth["metres_per_pixel"]
        near = np.linalg.norm(res.wall_points_xy - mid, axis=1) < half
        assert not near.any(), door["name"]
    x, y = res.wall_points_xy.T
    assert x.min() >= 0 and y.min() >= 0 and x.max() <= 40 and y.max() <= 25


@pytest.mark.parametrize("where", ["file", "inside a file", "under /proc"])
def test_the_sample_refuses_a_folder_it_cannot_make(tmp_path: Path, where: str) -> None:
    from plan2pcd.errors import OutputError

    (tmp_path / "f.txt").write_text("a file\n")
    folder = {"file": tmp_path / "f.txt", "inside a file": tmp_path / "f.txt" / "s",
              "under /proc": Path("/proc/plan2pcd-sample")}[where]  # fmt: skip
    with pytest.raises(OutputError, match=r"expected an output folder, got a file|cannot create folder"):
        write_sample(folder)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.txt"]


def test_a_failed_sample_leaves_no_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import plan2pcd.sample as sample

    def full_disk(*args: object, **kwargs: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(sample, "write_files_atomic", full_disk)
    with pytest.raises(OSError):
        write_sample(tmp_path / "a" / "b")
    assert not (tmp_path / "a").exists()
