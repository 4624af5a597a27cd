"""Validated models: pydantic's report as one line, and changes of a model that pass its checks again.

Every configuration plan2pcd reads (recipes, NDT settings, scenes, LiDAR models, trajectories) is a pydantic
model; this module is the one place that turns a failed validation into the one-line error the command line
prints, and the one way to change a model (``revised``): pydantic's copy with an update skips every
validator, so a changed value would keep its raw type (a string where an enum belongs) and no rule would see it.
Colours given as text (``"#RRGGBB"``, ``"R,G,B"``) are parsed here too, for the command line and the models alike.
"""

from __future__ import annotations

import math
import re
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from plan2pcd.errors import ParameterError, Plan2PcdError

M = TypeVar("M", bound=BaseModel)


def one_line(exc: ValidationError, prefix: str = "", skip: int = 0) -> str:
    """A pydantic report as one line: ``field.path: what was expected, got what came`` for each error
    (``skip``: leave out the first parts of each path, the sections of a flat set of options)."""
    parts = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"][skip:])
        msg = str(err["msg"]).removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = "unknown key (misspelled?)"
        if err["type"] not in ("extra_forbidden", "missing", "value_error") and "input" in err:
            msg = f"{msg}, got {_short(err['input'])}"
        parts.append(f"{loc}: {msg}" if loc else msg)
    # Keys and values of the input may hold line breaks (a YAML key in quotes): shown escaped, on one line.
    return prefix + "; ".join(parts).replace("\r", "\\r").replace("\n", "\\n")


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def validated(
    model: type[M], data: Any, prefix: str = "", error: type[Plan2PcdError] = ParameterError, skip: int = 0
) -> M:
    """``model`` validated from ``data``; a failure is one ``error`` (a :class:`ParameterError` by default)."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise error(one_line(exc, prefix, skip)) from None


def revised(model: M, prefix: str = "", **changes: Any) -> M:
    """A copy of ``model`` with ``changes``, validated again as a whole.

    A change whose value is a dict and whose field holds a model changes only the keys given
    (``revised(recipe, sampling={"gap_m": 0.4})`` keeps the other sampling fields); a field that holds a plain
    dict is replaced whole."""
    data = model.model_dump()
    _merge(model, data, changes, prefix, type(model).__name__)
    return validated(type(model), data, prefix)


def _merge(model: BaseModel, data: dict[str, Any], changes: dict[str, Any], prefix: str, owner: str) -> None:
    for key, value in changes.items():
        if key not in data:
            raise ParameterError(f"{prefix}unknown field {key!r} of {owner}")
        field = getattr(model, key, None)
        if isinstance(value, dict) and isinstance(field, BaseModel):  # a section: only the keys given change
            _merge(field, data[key], value, f"{prefix}{key}.", key)
        else:
            data[key] = _plain(value)


def _plain(value: Any) -> Any:
    if isinstance(value, BaseModel):
        return value.model_dump()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


_TOPIC = re.compile(r"/?[A-Za-z_~{][A-Za-z0-9_{}~]*(/[A-Za-z_{][A-Za-z0-9_{}]*)*")  # ROS 2 topic names


def ros_topic(name: str) -> str:
    """A ROS topic name (``/points_raw``: words of letters, digits and ``_`` between single slashes, none
    starting with a digit), or a :class:`ParameterError`: a bag written with another name could not be played."""
    if not _TOPIC.fullmatch(name):
        raise ParameterError(f"expected a ROS topic name such as /points_raw, got {name!r}")
    return name


def finite_numbers(words: list[str], n: int) -> list[float] | None:
    """``n`` words read as finite numbers, or None when there are not ``n`` of them or one is not a finite number
    (the caller says what it expected, in its own terms)."""
    try:
        values = [float(w) for w in words]
    except ValueError:
        return None
    return values if len(values) == n and all(math.isfinite(v) for v in values) else None


def parse_colour(text: str) -> tuple[int, int, int]:
    """``"#RRGGBB"``, ``"RRGGBB"`` or ``"R,G,B"`` as an (R, G, B) tuple."""
    t = text.strip()
    try:
        if "," in t:
            parts = [int(p) for p in t.split(",")]
        else:
            h = t.lstrip("#")
            if len(h) != 6:
                raise ValueError
            parts = [int(h[i : i + 2], 16) for i in (0, 2, 4)]
    except ValueError:
        parts = []
    if len(parts) != 3 or not all(0 <= p <= 255 for p in parts):
        raise ParameterError(f"expected a colour as #RRGGBB or R,G,B with values 0-255, got {text!r}")
    return (parts[0], parts[1], parts[2])
