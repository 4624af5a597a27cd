"""Fuzz target: the recipe loader (``plan2pcd.recipe.model.load_recipe``).

Valid recipes (bare, or under ``recipe:`` as in the ``map.yaml`` beside a map) are generated with every way of
giving the scale, the three binarizations, ignore and crop regions, merges and updates, then changed as
documents, as text, or replaced by hostile YAML (see ``yaml_cases``). Property: ``load_recipe`` returns a
recipe (the valid document unchanged always; any recipe holds finite numbers only and loads again from its
own YAML to an equal recipe) or raises a ``Plan2PcdError``; nothing else.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hypothesis import example, given
from hypothesis import strategies as st

from plan2pcd.recipe.model import BuildRecipe, load_recipe
from tests.fuzz.yaml_cases import YamlCase, check_yaml_load, yaml_cases

READER = "recipe"
POSITIVE = st.floats(0.01, 10)
PX = st.integers(0, 4000)


@st.composite
def valid_recipe(draw: st.DrawFn) -> dict[str, Any]:
    scale = draw(st.sampled_from(("mpp", "dpi", "pairs")))
    doc: dict[str, Any] = {"version": 1, "drawing": draw(st.sampled_from(("plan.png", "sub/plan.tif", "/abs/a.png")))}
    if scale == "mpp":
        doc["scale"] = {"metres_per_pixel": draw(st.floats(1e-4, 1))}
    elif scale == "dpi":
        doc["scale"] = {"dpi": draw(st.floats(72, 2400)), "drawing_scale": draw(st.floats(1, 1000))}
    else:
        pair = {"p1_px": [draw(PX), draw(PX)], "p2_px": [draw(PX) + 5000, draw(PX)], "length_m": draw(POSITIVE)}
        doc["scale"] = {"pairs": [pair], "origin_px": [draw(PX), draw(PX)], "rotate_deg": draw(st.floats(-360, 360))}
    binarization = draw(st.sampled_from(("otsu", "fixed", "adaptive")))
    pre: dict[str, Any] = {"binarization": binarization, "min_area_px": draw(st.integers(0, 500))}
    if binarization == "fixed":
        pre["threshold"] = draw(st.integers(0, 255))
    if draw(st.booleans()):
        x, y = draw(PX), draw(PX)
        pre["ignore"] = [[x, y, x + draw(st.integers(1, 99)), y + draw(st.integers(1, 99))]]
    doc["preprocess"] = pre
    doc["sampling"] = {"walls": draw(st.sampled_from(("fill", "outline", "survey"))), "gap_m": draw(POSITIVE),
                       "jitter_m": draw(st.floats(0, 1)), "seed": draw(st.integers(0, 2**32))}  # fmt: skip
    z_min = draw(st.floats(-10, 10))
    doc["extrusion"] = {"z_min_m": z_min, "height_m": max(z_min, 0.0) + draw(POSITIVE), "floor": draw(st.booleans())}
    doc["output"] = {"format": draw(st.sampled_from(("binary", "ascii", "binary_compressed")))}
    if draw(st.booleans()):
        pose = [[1.0, 0, 0, 1], [0, 1, 0, 2], [0, 0, 1, 0], [0, 0, 0, 1]]
        doc["merges"] = [{"scan": "chair.obj", "T_map_scan": pose}]
    if draw(st.booleans()):
        doc["updates"] = [{"action": "remove", "region_m": [[0, 0], [1, 0], [1, 1]]}]
    return {"recipe": doc, "report": {"points": 10}} if draw(st.booleans()) else doc


def cases() -> st.SearchStrategy[YamlCase]:
    return yaml_cases(valid_recipe(), "scale")


def run_case(scratch: Path, case: YamlCase) -> None:
    """Write the case's file and check what ``load_recipe`` makes of it."""
    check_yaml_load(READER, scratch / "recipe.yaml", case, load_recipe)


def _doc(extra: str) -> bytes:
    return ("drawing: plan.png\nscale: {metres_per_pixel: 0.02}\n" + extra).encode()


# Regression inputs, each a fault this target found (see docs/reliability.md).
DEEP = b"scale: " + b"[" * 5000 + b"]" * 5000 + b"\n"  # was RecursionError from PyYAML
DIGITS = _doc("sampling: {seed: " + "9" * 5000 + "}\n")  # was ValueError: int() of more than 4300 digits
BAD_DATE = _doc("drawing_sha256: 2020-13-45\n")  # was ValueError "month must be in 1..12" from PyYAML
ALIASES = b"x0: &a0 [x, x, x, x, x, x, x, x, x, x]\n" + b"".join(
    f"x{i}: &a{i} [".encode() + b", ".join([f"*a{i - 1}".encode()] * 10) + b"]\n" for i in range(1, 9)
) + b"scale: *a8\n"  # was minutes of validation and an error message of a billion values


@given(case=cases())
@example(case=(DEEP, False))
@example(case=(DIGITS, False))
@example(case=(BAD_DATE, False))
@example(case=(ALIASES, False))
def test_load_recipe(scratch: Path, case: YamlCase) -> None:
    run_case(scratch, case)


def test_a_valid_recipe_loads_with_its_paths_resolved(tmp_path: Path) -> None:
    path = tmp_path / "recipe.yaml"
    path.write_bytes(_doc("sampling: {gap_m: 0.4}\n"))
    recipe = load_recipe(path)
    assert isinstance(recipe, BuildRecipe)
    assert recipe.drawing == tmp_path / "plan.png" and recipe.sampling.gap_m == 0.4
