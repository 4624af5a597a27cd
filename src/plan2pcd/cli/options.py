"""What the commands share: help panels, defaults shown from the library's models, parsers of option text
into values, and JSON output in one style."""

from __future__ import annotations

import dataclasses
import enum
import json
from pathlib import Path
from typing import Annotated, Any

import typer
from pydantic import BaseModel

from plan2pcd.errors import ParameterError
from plan2pcd.validation import finite_numbers

SCALE = "Scale and placement"
INK = "Finding the walls"
SAMPLING = "Sampling"
HEIGHT = "Height"
OUT = "Output"
NDT = "NDT"
SOURCE = "CAD, PDF, IFC and occupancy maps"

# NDT's voxel side where its default follows the judge (NdtConfig.create takes None as the judge's default).
JudgeResolution = Annotated[
    float | None, typer.Option("--resolution", help="NDT voxel side, metres [default: 1.0; 2.0 with --judge autoware].")
]


def default_of(model: type[BaseModel], name: str) -> Any:
    """The default of a field of a library model, as the command line shows and takes it."""
    value = model.model_fields[name].default
    return value.value if isinstance(value, enum.Enum) else value


def help_default(model: type[BaseModel], name: str, text: str) -> str:
    """Help text with the model's default appended."""
    return f"{text} [default: {default_of(model, name)}]"


def floats(text: str, n: int, what: str) -> list[float]:
    """``n`` finite numbers separated by commas or spaces, or a :class:`ParameterError` naming ``what``."""
    values = finite_numbers(text.replace(",", " ").split(), n)
    if values is None:
        raise ParameterError(f"expected {what}, got {text!r}")
    return values


def parse_pair(text: str) -> dict[str, Any]:
    """``"X1,Y1 X2,Y2 LENGTH"`` as a scale pair: two pixel positions and a length in metres or as written
    (:func:`plan2pcd.geometry.lengths.parse_length`: ``4.2``, ``420cm``, ``10'1"``, ``3' 6 1/2"``)."""
    from plan2pcd.geometry.lengths import LENGTH_FORMS, parse_length

    what = f'--pair as "X1,Y1 X2,Y2 LENGTH" (pixels, pixels, a length such as {LENGTH_FORMS})'
    tokens = text.replace(",", " ").split()
    v = finite_numbers(tokens[:4], 4) if len(tokens) >= 5 else None
    if v is None:
        raise ParameterError(f"expected {what}, got {text!r}")
    return {"p1_px": (v[0], v[1]), "p2_px": (v[2], v[3]), "length_m": parse_length(" ".join(tokens[4:]))}


def parse_area(text: str) -> dict[str, Any]:
    """``"X1,Y1 X2,Y2 X3,Y3 ... AREA"`` as a room's corners in pixels and its area (m², or ``263sqft``...)."""
    from plan2pcd.geometry.lengths import AREA_FORMS
    from plan2pcd.geometry.lengths import parse_area as area_of

    what = f'--area as "X1,Y1 X2,Y2 X3,Y3 ... AREA" (at least three corners in pixels, an area such as {AREA_FORMS})'
    parts = text.split()
    corners = [c for c in parts if "," in c]
    rest = parts[len(corners):]
    if len(corners) < 3 or not rest or any("," in c for c in rest):
        raise ParameterError(f"expected {what}, got {text!r}")
    xy = [finite_numbers(c.split(","), 2) for c in corners]
    if any(v is None for v in xy):
        raise ParameterError(f"expected {what}, got {text!r}")
    return {"polygon_px": [(v[0], v[1]) for v in xy if v is not None], "area_m2": area_of(" ".join(rest))}


def parse_rect(text: str, option: str) -> tuple[int, int, int, int]:
    """``"X0,Y0,X1,Y1"`` in pixels."""
    v = floats(text, 4, f"{option} as X0,Y0,X1,Y1 in pixels")
    if not all(x.is_integer() for x in v):
        raise ParameterError(f"expected {option} as whole pixels X0,Y0,X1,Y1, got {text!r}")
    return (int(v[0]), int(v[1]), int(v[2]), int(v[3]))


def _plain(value: Any) -> Any:
    if hasattr(value, "to_dict"):
        return value.to_dict()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, "tolist"):  # numpy arrays and scalars (numpy is not imported here: --help stays fast)
        return value.tolist()
    raise TypeError(f"cannot print {type(value).__name__} as JSON")


def print_json(data: Any) -> None:
    """Print a result as JSON, the same way for every command (indented, keys in their order)."""
    typer.echo(json.dumps(data, indent=2, default=_plain))


def progress_console(quiet: bool) -> Any:
    """A rich console on stderr for progress: silent with ``quiet`` and when stderr is not a terminal (a log or
    a pipe gets the result lines only, not the redrawn bars)."""
    from rich.console import Console

    console = Console(stderr=True)
    if quiet or not console.is_terminal:
        console.quiet = True
    return console


def parse_layers(texts: list[str]) -> dict[Any, list[str]]:
    """``CLASS=PATTERN`` options (repeatable; a class may take several patterns) as layer patterns by class."""
    from plan2pcd.modes import MapClass

    out: dict[Any, list[str]] = {}
    names = ", ".join(c.value for c in MapClass)
    for text in texts:
        name, sep, pattern = text.partition("=")
        try:
            cls = MapClass(name.strip().lower())
        except ValueError:
            cls = None
        if not sep or cls is None or not pattern.strip():
            raise ParameterError(f"expected --layer CLASS=PATTERN with CLASS one of {names}, got {text!r}")
        out.setdefault(cls, []).append(pattern.strip())
    return out
