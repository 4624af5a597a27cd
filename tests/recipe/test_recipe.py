"""Recipes: changes are validated again, flat options map to their sections, errors are one line."""

from __future__ import annotations

from pathlib import Path

import pytest

from plan2pcd import BuildRecipe
from plan2pcd.errors import ParameterError
from plan2pcd.modes import Binarization, MapClass, WallMode
from plan2pcd.validation import revised

SRC = Path(__file__).resolve().parents[2] / "src" / "plan2pcd"


def _recipe(tmp_path: Path) -> BuildRecipe:
    return BuildRecipe.create(tmp_path / "plan.png", metres_per_pixel=0.01, gap_m=0.2)


def test_a_revised_recipe_is_validated_again(tmp_path: Path) -> None:
    r = revised(_recipe(tmp_path), sampling={"walls": "survey"})
    assert r.sampling.walls is WallMode.SURVEY  # a str would be kept by pydantic's model_copy(update=...)
    assert r.sampling.gap_m == 0.2 and r.scale.metres_per_pixel == 0.01  # the rest stays
    with pytest.raises(ParameterError, match="gap_m"):
        revised(_recipe(tmp_path), sampling={"gap_m": -1.0})
    with pytest.raises(ParameterError, match="height"):  # a rule across fields of a section runs again too
        revised(_recipe(tmp_path), extrusion={"z_min_m": 5.0})
    with pytest.raises(ParameterError, match="unknown field 'gapm'"):
        revised(_recipe(tmp_path), sampling={"gapm": 0.3})


def test_with_options_takes_flat_options(tmp_path: Path) -> None:
    r = _recipe(tmp_path).with_options(walls="outline", threshold=120, height_m=2.5)
    assert r.sampling.walls is WallMode.OUTLINE and r.extrusion.height_m == 2.5
    assert r.preprocess.binarization is Binarization.FIXED and r.preprocess.threshold == 120
    with pytest.raises(ParameterError, match="unknown build option"):
        _recipe(tmp_path).with_options(gapp=1)


def test_colours_come_as_text_too(tmp_path: Path) -> None:
    """As on the command line: "#RRGGBB" or "R,G,B" for the wall colour and the class colours."""
    r = _recipe(tmp_path).with_options(wall_color="#6D6C5F")
    assert r.preprocess.wall_color == (109, 108, 95)
    r = _recipe(tmp_path).with_options(classes={"walls": "128,128,128", "furniture": "#000000"})
    assert r.preprocess.classes == {MapClass.WALLS: (128, 128, 128), MapClass.FURNITURE: (0, 0, 0)}
    with pytest.raises(ParameterError, match=r"^preprocess.wall_color: expected a colour as #RRGGBB or R,G,B "
                                             r".*got '#12'$"):  # fmt: skip
        _recipe(tmp_path).with_options(wall_color="#12")


def test_no_change_of_a_model_skips_its_validation() -> None:
    # pydantic's model_copy(update=...) skips every validator; plan2pcd changes models with validation.revised.
    offenders = [str(p.relative_to(SRC)) for p in SRC.rglob("*.py") if "model_copy(" in p.read_text()]
    assert offenders == []
