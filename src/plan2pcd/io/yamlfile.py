"""YAML documents read safely: recipes, map records, scenes, LiDAR models and Autoware metadata."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import yaml

from plan2pcd.errors import InputError

MAX_YAML_DEPTH = 100  # recipes, scenes and LiDAR models nest a few levels; PyYAML recurses, failing near 300
MAX_YAML_VALUES = 1_000_000  # counted with aliases expanded: an alias repeats all the values it names


def read_yaml(path: Path) -> Any:
    """The document of a YAML file (recipes, and the simulation's scenes and LiDAR models). Bytes that are not
    UTF-8, nesting deeper than ``MAX_YAML_DEPTH``, more than ``MAX_YAML_VALUES`` values once aliases are
    expanded, and values PyYAML cannot construct (an integer of more than 4,300 digits, month 13 in a date,
    ``!!int`` on a word) are each one :class:`InputError`."""
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: expected UTF-8 text, got byte 0x{raw[exc.start]:02x} at offset {exc.start:,}, "
                         "which is not UTF-8") from None  # fmt: skip
    try:
        _check_yaml_shape(path, text)
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise InputError(f"{path}: not valid YAML: {str(exc).splitlines()[0]}") from None
    except (ValueError, OverflowError) as exc:  # raised by PyYAML's constructors of ints, floats and dates
        what = str(exc).splitlines()[0] if str(exc).strip() else type(exc).__name__
        if "integer string conversion" in what:  # Python's limit on the digits of an int read from text
            what = f"an integer of more than {sys.get_int_max_str_digits():,} digits"
        raise InputError(f"{path}: a YAML value that cannot be read: {what}") from None


def _check_yaml_shape(path: Path, text: str) -> None:
    """Depth and size of a YAML stream from its parser's events, before the composer (which recurses, and
    expands aliases) sees it."""
    sizes: dict[str, int] = {}  # the values under each anchor
    stack: list[list[Any]] = []  # [anchor, values so far] of each open sequence or mapping
    top = 0
    for event in yaml.parse(text, Loader=yaml.SafeLoader):
        line = event.start_mark.line + 1 if event.start_mark is not None else 0
        if isinstance(event, yaml.CollectionStartEvent):
            stack.append([event.anchor, 1])
            if len(stack) > MAX_YAML_DEPTH:
                raise InputError(f"{path}: expected YAML nested at most {MAX_YAML_DEPTH} levels deep, got deeper "
                                 f"nesting at line {line}")  # fmt: skip
            continue
        if isinstance(event, yaml.CollectionEndEvent):
            anchor, values = stack.pop()
        elif isinstance(event, yaml.ScalarEvent):
            anchor, values = event.anchor, 1
        elif isinstance(event, yaml.AliasEvent):
            anchor, values = None, sizes.get(event.anchor or "", 1)  # an alias inside its own anchor counts once
        else:
            continue
        if anchor is not None:
            sizes[anchor] = values
        if stack:
            stack[-1][1] += values
        else:
            top += values
        if (stack[-1][1] if stack else top) > MAX_YAML_VALUES:
            raise InputError(f"{path}: expected at most {MAX_YAML_VALUES:,} YAML values (aliases expanded), got more "
                             f"by line {line}")  # fmt: skip
