"""YAML fuzz cases shared by the recipe, scene and LiDAR targets: a valid document, changed as a document
(wrong types, unknown keys, removed keys, NaN and infinities, huge numbers), as text (bytes flipped, YAML
syntax and tags spliced in, non-UTF-8 bytes) or replaced by a hostile one (deep nesting, exponential aliases,
a recursive alias, numbers of thousands of digits)."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml
from hypothesis import strategies as st
from pydantic import BaseModel

from tests.fuzz.common import YAML_TOKENS, attempt, hostile_yaml, mutate_bytes, mutate_document, wrong

YamlCase = tuple[bytes, bool]  # the file's bytes, and whether it is the valid document unchanged


def dump(doc: Any) -> bytes:
    return yaml.safe_dump(doc, sort_keys=False, allow_unicode=True).encode("utf-8")


@st.composite
def yaml_cases(draw: st.DrawFn, valid: st.SearchStrategy[dict[str, Any]], key: str) -> YamlCase:
    """A valid document from ``valid``, as is or changed; ``key`` is a key of the document's top level."""
    doc = draw(valid)
    raw = dump(doc)
    kind = draw(st.sampled_from(("none", "document", "document", "text", "document+text", "hostile")))
    if kind == "hostile":
        return draw(hostile_yaml(key)), False
    out = raw
    if kind in ("document", "document+text"):
        out = dump(draw(mutate_document(doc)))
    if kind in ("text", "document+text"):
        out = draw(mutate_bytes(out, YAML_TOKENS))
    return out, out == raw


def _finite(value: Any) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return all(_finite(v) for v in value)
    return True


def check_yaml_load(reader: str, path: Path, case: YamlCase, load: Callable[[Path], BaseModel]) -> BaseModel | None:
    """Write the case, load it. A loaded model must hold finite numbers only, and survive a round trip: its
    own YAML loads to an equal model. The valid document unchanged must load."""
    raw, unmutated = case
    path.write_bytes(raw)
    model = attempt(reader, lambda: load(path))
    if model is None:
        wrong(reader, not unmutated, "a valid document was refused")
        return None
    data = model.model_dump(mode="json")
    wrong(reader, _finite(data), f"non-finite numbers loaded: {str(data)[:200]}")
    again = path.with_name(f"again-{path.name}")
    again.write_bytes(dump(data))
    wrong(reader, load(again) == model, "the loaded model's own YAML loads to another model")
    return model
