"""Fuzz target: the scene loader (``plan2pcd.simulation.scene.load_scene``, through ``simulation.base.load_model``).

Valid scenes (walls, boxes, shelving, stairways, a placed mesh, test points, floor and ceiling) are generated,
then changed as documents, as text, or replaced by hostile YAML (see ``yaml_cases``). Property: ``load_scene``
returns a scene (the valid document unchanged always; any scene holds finite numbers only and loads again
from its own YAML to an equal scene) or raises a ``Plan2PcdError``; nothing else.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hypothesis import example, given
from hypothesis import strategies as st

from plan2pcd.simulation.scene import load_scene
from tests.fuzz.yaml_cases import YamlCase, check_yaml_load, yaml_cases

READER = "scene"
COORD = st.floats(-100, 100)


@st.composite
def rect(draw: st.DrawFn) -> list[float]:
    x, y = draw(COORD), draw(COORD)
    return [x, y, x + draw(st.floats(0.01, 50)), y + draw(st.floats(0.01, 50))]


@st.composite
def valid_scene(draw: st.DrawFn) -> dict[str, Any]:
    doc: dict[str, Any] = {
        "walls": [{"rect_m": draw(rect()), "height_m": draw(st.floats(0.1, 10)), "name": draw(st.text(max_size=8))}
                  for _ in range(draw(st.integers(0, 4)))],
        "floor": draw(st.booleans()),
        "boxes": [{"rect_m": draw(rect()), "height_m": draw(st.floats(0.1, 5))}
                  for _ in range(draw(st.integers(0, 2)))],
        "test_points": {draw(st.sampled_from("ABCDEF")): [draw(COORD), draw(COORD), draw(st.floats(-180, 180))]},
    }  # fmt: skip
    if draw(st.booleans()):
        doc["ceiling_m"] = draw(st.floats(0.5, 20))
    if draw(st.booleans()):
        doc["shelving"] = [{"rect_m": draw(rect()), "height_m": 2.0, "levels": draw(st.integers(1, 6))}]
    if draw(st.booleans()):
        doc["stairways"] = [{"rect_m": draw(rect()), "steps": draw(st.integers(1, 20)), "rise_m": 2.5,
                             "direction": draw(st.sampled_from(("+x", "-x", "+y", "-y")))}]  # fmt: skip
    if draw(st.booleans()):
        doc["meshes"] = [{"path": "mesh.obj", "units": draw(st.sampled_from(("m", "cm", "mm"))),
                          "up": draw(st.sampled_from(("z", "y"))), "pose": [1.0, 2.0, 0.0, 90.0]}]  # fmt: skip
    return doc


def cases() -> st.SearchStrategy[YamlCase]:
    return yaml_cases(valid_scene(), "walls")


def run_case(scratch: Path, case: YamlCase) -> None:
    """Write the case's file (beside the mesh it may place) and check what ``load_scene`` makes of it."""
    (scratch / "mesh.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    check_yaml_load(READER, scratch / "scene.yaml", case, load_scene)


# Regression inputs, each a fault this target found (see docs/reliability.md).
NOT_UTF8 = b"walls: []\nfloor: true  # \xff\xfe\n"  # was UnicodeDecodeError
DEEP = b"walls: " + b"{a: " * 3000 + b"1" + b"}" * 3000 + b"\n"  # was RecursionError from PyYAML
DIGITS = b"ceiling_m: " + b"9" * 5000 + b"\n"  # was ValueError: int() of more than 4300 digits


@given(case=cases())
@example(case=(NOT_UTF8, False))
@example(case=(DEEP, False))
@example(case=(DIGITS, False))
def test_load_scene(scratch: Path, case: YamlCase) -> None:
    run_case(scratch, case)
