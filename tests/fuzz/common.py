"""Shared parts of the fuzz targets: byte mutations, YAML document generators and the tally of outcomes.

Each target calls :func:`attempt` with the reader under test. The property of every target is the same: the
reader returns a correct result or raises a :class:`plan2pcd.errors.Plan2PcdError`; any other exception, or a
result that the target's own check finds wrong, fails the test. ``attempt`` and :func:`wrong` count every case
by reader, so that ``conftest.py`` can print the figures of a run.
"""

from __future__ import annotations

import math
import time
from collections import Counter, defaultdict
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from hypothesis import strategies as st

from plan2pcd.errors import Plan2PcdError

T = TypeVar("T")

# reader -> outcome ("read", "refused", "other exception", "wrong read") -> cases
TALLY: defaultdict[str, Counter[str]] = defaultdict(Counter)
SECONDS: defaultdict[str, float] = defaultdict(float)


def attempt(reader: str, read: Callable[[], T], one_line: bool = True) -> T | None:
    """``read()``: its result, or ``None`` when it refused the input with a :class:`Plan2PcdError`.

    With ``one_line`` the error's message must be one line; without, a message of several lines is counted
    (as "multi-line message") but passes. Any other exception is counted and raised again: the property fails."""
    start = time.perf_counter()
    try:
        result = read()
    except Plan2PcdError as exc:
        SECONDS[reader] += time.perf_counter() - start
        TALLY[reader]["refused"] += 1
        if not str(exc).strip():
            raise AssertionError(f"{reader}: expected an error message, got none") from exc
        if "\n" in str(exc):
            TALLY[reader]["multi-line message"] += 1
            if one_line:
                raise AssertionError(f"{reader}: expected a one-line error, got {str(exc)!r}") from exc
        return None
    except BaseException:
        SECONDS[reader] += time.perf_counter() - start
        TALLY[reader]["other exception"] += 1
        raise
    SECONDS[reader] += time.perf_counter() - start
    TALLY[reader]["read"] += 1
    return result


def wrong(reader: str, condition: bool, message: str) -> None:
    """Fail the property (a silent wrong read) unless ``condition``."""
    if not condition:
        TALLY[reader]["wrong read"] += 1
        raise AssertionError(f"{reader}: silent wrong read: {message}")


# ------------------------------------------------------------------------------------------- byte mutations

# Bytes that parsers treat specially: line ends, separators, comments, signs, NUL, non-UTF-8 and non-ASCII.
SPECIAL_BYTES: tuple[bytes, ...] = (
    b"\n", b"\r", b"\r\n", b" ", b"\t", b"#", b"-", b"+", b".", b"e", b"0", b"9", b"\x00", b"\xff", b"\xfe\xff",
    b"\xc3\x28", b"\xe2\x80\xa8", b"\x0c", b"nan", b"inf", b"-inf", b"1e39", b"1e400", b"9" * 40, b"9" * 5000,
)  # fmt: skip


def _position(length: int) -> st.SearchStrategy[int]:
    """A position in ``length`` bytes, drawn near the start (where headers are) as often as anywhere."""
    return st.one_of(st.integers(0, min(length, 300)), st.integers(0, length))


@st.composite
def mutate_bytes(draw: st.DrawFn, raw: bytes, tokens: Sequence[bytes] = (), most: int = 4) -> bytes:
    """``raw`` with up to ``most`` mutations: bit flips, byte sets, truncation, insertion, deletion,
    duplication of a span, or a little/big-endian 32-bit number written over four bytes."""
    vocabulary = SPECIAL_BYTES + tuple(tokens)
    data = bytearray(raw)
    for _ in range(draw(st.integers(1, most))):
        kind = draw(st.sampled_from(("flip", "set", "truncate", "insert", "delete", "duplicate", "u32")))
        pos = draw(_position(len(data)))
        if kind == "flip" and pos < len(data):
            data[pos] ^= 1 << draw(st.integers(0, 7))
        elif kind == "set" and pos < len(data):
            data[pos] = draw(st.integers(0, 255))
        elif kind == "truncate":
            del data[pos:]
        elif kind == "insert":
            data[pos:pos] = draw(st.one_of(st.sampled_from(vocabulary), st.binary(min_size=1, max_size=16)))
        elif kind == "delete":
            del data[pos : pos + draw(st.integers(1, 64))]
        elif kind == "duplicate":
            span = bytes(data[pos : pos + draw(st.integers(1, 256))])
            data[pos:pos] = span
        elif kind == "u32" and pos + 4 <= len(data):
            value = draw(st.sampled_from((0, 1, 2, 255, 65535, 65536, 2**31 - 1, 2**31, 2**32 - 1)))
            data[pos : pos + 4] = value.to_bytes(4, draw(st.sampled_from(("little", "big"))))
    return bytes(data)


# ------------------------------------------------------------------------------------------- YAML documents

# Values of the wrong kind for any field: numbers at the edges, NaN and infinities, text, containers, nesting.
ODD_VALUES: st.SearchStrategy[Any] = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.sampled_from((0, -1, 2**31, 2**63, 10**30, -(10**30))),
    st.floats(),
    st.sampled_from((math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -0.0)),
    st.text(max_size=20),
    st.sampled_from(("", "otsu", "survey", "vlp16", "+x", "m", "z", "~", "null", "1e999", "0x10", "a.png")),
    st.lists(st.integers(-5, 5), max_size=6),
    st.lists(st.floats(), max_size=6),
    st.dictionaries(st.text(max_size=8), st.integers(), max_size=3),
    st.recursive(st.integers(), lambda inner: st.lists(inner, max_size=2), max_leaves=30),
)

# Text spliced into a YAML document: tags that construct values (some of them failing), anchors, aliases,
# flow collections, document markers, and number forms.
YAML_TOKENS: tuple[bytes, ...] = (
    b": ", b"- ", b"[", b"]", b"{", b"}", b",", b"'", b'"', b"&a ", b"*a", b"!!int ", b"!!float ", b"!!str ",
    b"!!binary ", b"!!timestamp ", b"!!set ", b"!!omap ", b"!!python/object ", b"2020-13-45", b"2001-12-14t21:59:43",
    b"0x1F", b"0o17", b"1_000", b".inf", b"-.inf", b".nan", b"~", b"null", b"yes", b"---\n", b"...\n", b"%YAML 1.1\n",
    b"? ", b"|\n", b">\n", b"<<: ", b"\t", b"\\", b"\xef\xbb\xbf",
)  # fmt: skip


def paths_of(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key path into a document of dicts and lists (the document itself is the empty path)."""
    out: list[tuple[Any, ...]] = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += paths_of(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += paths_of(v, (*prefix, i))
    return out


def _parent(doc: Any, path: tuple[Any, ...]) -> Any:
    for key in path[:-1]:
        doc = doc[key]
    return doc


@st.composite
def mutate_document(draw: st.DrawFn, doc: dict[str, Any], most: int = 3) -> Any:
    """A copy of ``doc`` with up to ``most`` changes: a value replaced by one of the wrong kind, an unknown
    key added, a key removed, a value wrapped in a list or a mapping, or the whole document replaced."""
    out: Any = _copy(doc)
    for _ in range(draw(st.integers(0, most))):
        path = draw(st.sampled_from(paths_of(out)))
        kind = draw(st.sampled_from(("replace", "unknown key", "remove", "wrap", "whole")))
        if kind == "whole" or not path:
            if kind == "whole":
                out = draw(ODD_VALUES)
            continue
        parent = _parent(out, path)
        if kind == "replace":
            parent[path[-1]] = draw(ODD_VALUES)
        elif kind == "unknown key" and isinstance(parent, dict):
            parent[draw(st.one_of(st.text(max_size=12), st.integers()))] = draw(ODD_VALUES)
        elif kind == "remove":
            del parent[path[-1]]
        elif kind == "wrap":
            parent[path[-1]] = draw(st.sampled_from(([parent[path[-1]]], {"value": parent[path[-1]]})))
    return out


def _copy(doc: Any) -> Any:
    if isinstance(doc, dict):
        return {k: _copy(v) for k, v in doc.items()}
    if isinstance(doc, list):
        return [_copy(v) for v in doc]
    return doc


# Whole documents built to strain a YAML reader: deep nesting, aliases that expand exponentially (each level
# holding ``fan`` references to the level below), a recursive alias, and numbers of thousands of digits.
@st.composite
def hostile_yaml(draw: st.DrawFn, key: str) -> bytes:
    """A document whose ``key`` holds one of the hostile values above."""
    kind = draw(st.sampled_from(("deep", "aliases", "recursive", "digits")))
    if kind == "deep":
        depth = draw(st.sampled_from((50, 200, 1000, 5000, 20000)))
        open_, close = draw(st.sampled_from(((b"[", b"]"), (b"{a: ", b"}"))))
        return key.encode() + b": " + open_ * depth + b"1" + close * depth + b"\n"
    if kind == "aliases":
        depth, fan = draw(st.integers(1, 12)), draw(st.integers(2, 10))
        lines = [b"x0: &a0 [" + b", ".join([b"x"] * fan) + b"]"]
        lines += [f"x{i}: &a{i} [".encode() + b", ".join([f"*a{i - 1}".encode()] * fan) + b"]" for i in range(1, depth)]
        return b"\n".join(lines) + f"\n{key}: *a{depth - 1}\n".encode()
    if kind == "recursive":
        return f"{key}: &r [1, *r]\n".encode()
    digits = draw(st.sampled_from((100, 4300, 4301, 10000)))
    return f"{key}: ".encode() + draw(st.sampled_from((b"9", b"-9", b"0.", b"1e"))) + b"9" * digits + b"\n"
