"""Fuzz target: the LiDAR model loader (``plan2pcd.simulation.lidar.load_lidar``, through ``load_model``).

Valid LiDAR models (beams, azimuth step, rate, ranges, noise, mount height) are generated, then changed as
documents, as text, or replaced by hostile YAML (see ``yaml_cases``). Property: ``load_lidar`` returns a model
(the valid document unchanged always; any model holds finite numbers only and loads again from its own YAML
to an equal model) or raises a ``Plan2PcdError``; nothing else.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hypothesis import example, given
from hypothesis import strategies as st

from plan2pcd.simulation.lidar import load_lidar
from tests.fuzz.yaml_cases import YamlCase, check_yaml_load, yaml_cases

READER = "lidar"


@st.composite
def valid_lidar(draw: st.DrawFn) -> dict[str, Any]:
    low = draw(st.floats(0, 5))
    return {
        "name": draw(st.text(max_size=10)),
        "elevations_deg": draw(st.lists(st.floats(-90, 90), min_size=1, max_size=32)),
        "azimuth_step_deg": draw(st.floats(0.05, 10)),
        "rate_hz": draw(st.floats(1, 50)),
        "min_range_m": low,
        "max_range_m": low + draw(st.floats(1, 300)),
        "range_noise_m": draw(st.floats(0, 0.1)),
        "mount_height_m": draw(st.floats(-5, 5)),
    }


def cases() -> st.SearchStrategy[YamlCase]:
    return yaml_cases(valid_lidar(), "elevations_deg")


def run_case(scratch: Path, case: YamlCase) -> None:
    """Write the case's file and check what ``load_lidar`` makes of it."""
    check_yaml_load(READER, scratch / "lidar.yaml", case, load_lidar)


# Regression inputs, each a fault this target found (see docs/reliability.md).
NOT_UTF8 = b"name: \xff\xfe\n"  # was UnicodeDecodeError
DEEP = b"elevations_deg: " + b"[" * 5000 + b"]" * 5000 + b"\n"  # was RecursionError from PyYAML
DIGITS = b"rate_hz: " + b"9" * 5000 + b"\n"  # was ValueError: int() of more than 4300 digits
BAD_TAG = b"rate_hz: !!int ten\n"  # was ValueError "invalid literal for int()" from PyYAML


@given(case=cases())
@example(case=(NOT_UTF8, False))
@example(case=(DEEP, False))
@example(case=(DIGITS, False))
@example(case=(BAD_TAG, False))
def test_load_lidar(scratch: Path, case: YamlCase) -> None:
    run_case(scratch, case)
