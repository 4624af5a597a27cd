"""Fuzz target: the PCD reader (``plan2pcd.io.pcd.read_pcd``) on all three encodings.

Valid files are written by ``encode_pcd`` (ascii, binary, binary_compressed; with or without intensity), then
mutated: bytes flipped, set, inserted, deleted, duplicated, the file truncated, header lines edited (POINTS,
WIDTH, HEIGHT, SIZE, TYPE, COUNT, FIELDS, DATA, VIEWPOINT values replaced by numbers of any size, lists,
words; lines dropped, doubled, moved, lower-cased, added) and data values replaced (NaN, infinities, numbers
beyond float32). Property: ``read_pcd`` returns the points the header declares (POINTS of them, all finite;
an unmutated file gives back exactly the points written) or raises a ``Plan2PcdError``; nothing else.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import numpy.typing as npt
from hypothesis import example, given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from plan2pcd.errors import InputError
from plan2pcd.io.pcd import data_encoding, encode_pcd, read_pcd
from plan2pcd.modes import PcdEncoding
from tests.fuzz.common import attempt, mutate_bytes, wrong

READER = "pcd"
KEYS = (b"VERSION", b"FIELDS", b"SIZE", b"TYPE", b"COUNT", b"WIDTH", b"HEIGHT", b"VIEWPOINT", b"POINTS", b"DATA")
PCD_TOKENS = (
    *(k + b" " for k in KEYS), b"DATA ascii\n", b"DATA binary\n", b"DATA binary_compressed\n", b"POINTS 0\n",
    b"# comment\n", b"x y z",
)

# Compressible coordinates (so that binary_compressed stays compressed) or any float32 value.
GRID = st.sampled_from((0.0, 0.25, 0.5, 1.0, -2.0, 100.0))
WIDE = st.floats(-1e5, 1e5, width=32)


@st.composite
def valid_pcd(draw: st.DrawFn) -> tuple[bytes, npt.NDArray[np.float64]]:
    """The bytes of a valid PCD file and its points."""
    n = draw(st.integers(0, 40))
    points = draw(arrays(np.float64, (n, 3), elements=draw(st.sampled_from((GRID, WIDE)))))
    intensity = draw(st.one_of(st.none(), arrays(np.float32, (n,), elements=st.floats(0, 255, width=32))))
    raw = encode_pcd(points, draw(st.sampled_from(list(PcdEncoding))), intensity)
    return raw, points.astype(np.float32).astype(np.float64)


HEADER_VALUES = st.one_of(
    st.integers(-(2**70), 2**70).map(str),
    st.sampled_from(("0", "-1", "1", "2", "3", "4", "8", "16", "2147483648", "4294967297", "9" * 30, "1e3", "0x10",
                     "+20", "2_0", "", "F F F", "x y z", "4 4 4", "1 1 1", "nan", "ascii", "binary",
                     "binary_compressed", "binaryscompressed", "BINARY", "x y z intensity", "U I F", "8 8 8",
                     "1000000000 1 1", "100000 1 1", "0 0 0", "-4 4 4", "2 4 4")),
    st.lists(st.integers(-3, 2**40).map(str), min_size=1, max_size=5).map(" ".join),
    # one value per field (three or four fields), small or huge: SIZE, TYPE and COUNT lines that still line up
    st.lists(st.one_of(st.integers(-2, 9), st.sampled_from((2**31, 10**9, 10**12))).map(str), min_size=3,
             max_size=4).map(" ".join),
    st.lists(st.sampled_from("FUIX"), min_size=3, max_size=4).map(" ".join),
    st.text(st.characters(codec="utf-8"), max_size=12),
)


@st.composite
def edit_header(draw: st.DrawFn, raw: bytes) -> bytes:
    """``raw`` with one or more of its header lines edited."""
    cut = raw.find(b"\nDATA")
    end = raw.find(b"\n", cut + 1) + 1 if cut >= 0 else 0
    if end <= 0:
        return raw
    lines, data = raw[:end].split(b"\n")[:-1], raw[end:]
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(lines) - 1))
        key = lines[i].split(b" ", 1)[0]
        kind = draw(st.sampled_from(("value", "value", "value", "drop", "double", "move", "lower", "add")))
        if kind == "value":
            lines[i] = key + b" " + draw(HEADER_VALUES).encode("utf-8", "surrogatepass")
        elif kind == "drop" and len(lines) > 1:
            del lines[i]
        elif kind == "double":
            lines.insert(draw(st.integers(0, len(lines))), lines[i])
        elif kind == "move":
            lines.insert(draw(st.integers(0, len(lines))), lines.pop(i))
        elif kind == "lower":
            lines[i] = lines[i].lower()
        elif kind == "add":
            new_key = draw(st.sampled_from((*KEYS, b"RGB", b"#", b"")))
            lines.insert(draw(st.integers(0, len(lines))), new_key + b" " + draw(HEADER_VALUES).encode())
    return b"\n".join(lines) + b"\n" + data


@st.composite
def edit_data(draw: st.DrawFn, raw: bytes) -> bytes:
    """``raw`` with data values replaced: a number of an ascii line, or four bytes of binary data."""
    cut = raw.find(b"\nDATA")
    end = raw.find(b"\n", cut + 1) + 1
    head, data = raw[:end], bytearray(raw[end:])
    if data_encoding(raw) == "ascii":
        numbers = list(re.finditer(rb"[^ \n]+", bytes(data)))
        if not numbers:
            return raw
        for _ in range(draw(st.integers(1, 3))):
            m = draw(st.sampled_from(numbers))
            token = draw(st.sampled_from((b"nan", b"-nan", b"inf", b"-inf", b"1e39", b"-1e39", b"1e400", b"1e-50",
                                          b"9" * 50, b"", b"x", b"1 2", b"0x1p3", b"1_0", b"+5", b"--1")))  # fmt: skip
            data[m.start() : m.end()] = token + b" " * (m.end() - m.start() - len(token))
        return head + bytes(data)
    if len(data) >= 4:
        for _ in range(draw(st.integers(1, 3))):
            pos = draw(st.integers(0, len(data) - 4))
            value = draw(st.sampled_from((np.nan, np.inf, -np.inf, float(np.finfo(np.float32).max), 1e-45, 0.0)))
            data[pos : pos + 4] = np.float32(value).tobytes()
    return head + bytes(data)


@st.composite
def cases(draw: st.DrawFn) -> tuple[bytes, npt.NDArray[np.float64], bool]:
    """A PCD file (valid or mutated), the points it was made from, and whether it is unmutated."""
    raw, points = draw(valid_pcd())
    kind = draw(st.sampled_from(("none", "bytes", "header", "data", "header+data", "all")))
    out = raw
    if kind in ("header", "header+data", "all"):
        out = draw(edit_header(out))
    if kind in ("data", "header+data", "all"):
        out = draw(edit_data(out))
    if kind in ("bytes", "all"):
        out = draw(mutate_bytes(out, PCD_TOKENS))
    return out, points, out == raw


def declared_points(raw: bytes) -> int | None:
    """The POINTS value of a header as PCL reads it (the last POINTS line before DATA), if it is a number."""
    points: int | None = None
    for line in raw.split(b"\n"):
        words = line.strip().split()
        if not words or words[0].startswith(b"#"):
            continue
        key = words[0].upper()
        if key == b"POINTS":
            points = int(words[1]) if len(words) > 1 and words[1].isdigit() else None
        if key == b"DATA":
            break
    return points


def run_case(scratch: Path, case: tuple[bytes, npt.NDArray[np.float64], bool]) -> None:
    """Write the case's file and check what ``read_pcd`` makes of it."""
    raw, points, unmutated = case
    path = scratch / "case.pcd"
    path.write_bytes(raw)
    cloud = attempt(READER, lambda: read_pcd(path))
    if cloud is None:
        wrong(READER, not unmutated, "a file written by encode_pcd was refused")
        return
    n = declared_points(raw)
    wrong(READER, cloud.points.ndim == 2 and cloud.points.shape[1] == 3, f"points of shape {cloud.points.shape}")
    wrong(READER, n is not None and len(cloud.points) == n, f"{len(cloud.points)} points read, POINTS says {n}")
    wrong(READER, bool(np.isfinite(cloud.points).all()), "non-finite points read")
    wrong(READER, cloud.intensity is None or len(cloud.intensity) == len(cloud.points), "intensity count differs")
    wrong(READER, {"x", "y", "z"} <= set(cloud.fields), f"fields {cloud.fields}")
    if unmutated:
        # ascii data is written with ten decimals (pypcd4's "%.10f"): float32 values below 1e-4 lose digits
        tol = 0.0 if cloud.encoding != "ascii" else 1e-10 + np.abs(points) * 2.0**-23
        wrong(READER, bool((np.abs(cloud.points - points) <= tol).all()), "an unmutated file read back other points")
        wrong(READER, cloud.encoding == data_encoding(raw), f"encoding {cloud.encoding}, file {data_encoding(raw)}")


def _points(n: int) -> npt.NDArray[np.float64]:
    return np.arange(3.0 * n).reshape(n, 3) * 0.25


# Regression inputs, each a fault this target found (see docs/reliability.md).
EMPTY_COMPRESSED = encode_pcd(np.zeros((0, 3)), PcdEncoding.BINARY_COMPRESSED)  # no data, no sizes: valid
HUGE_COUNT_ASCII = encode_pcd(_points(4), PcdEncoding.ASCII).replace(b"COUNT 1 1 1", b"COUNT 1000000000 1 1")
_XYZI = encode_pcd(_points(4), PcdEncoding.ASCII, np.ones(4, dtype=np.float32))
HUGE_INTENSITY_COUNT_ASCII = _XYZI.replace(b"COUNT 1 1 1 1", b"COUNT 1 1 1 1000000000")
ELEVEN_HEADER_LINES = encode_pcd(_points(4)).replace(b"HEIGHT 1\n", b"HEIGHT 1\nRGB none\n")


@given(case=cases())
@example(case=(EMPTY_COMPRESSED, np.zeros((0, 3)), True))
@example(case=(HUGE_COUNT_ASCII, _points(4), False))
@example(case=(HUGE_INTENSITY_COUNT_ASCII, _points(4), False))
@example(case=(ELEVEN_HEADER_LINES, _points(4), False))
def test_read_pcd(scratch: Path, case: tuple[bytes, npt.NDArray[np.float64], bool]) -> None:
    run_case(scratch, case)


def _refusal(path: Path) -> str:
    try:
        read_pcd(path)
    except InputError as exc:
        return str(exc)
    raise AssertionError(f"{path.name}: read, expected an InputError")


def test_regressions(tmp_path: Path) -> None:
    """The faults found, with the line each now gets."""
    path = tmp_path / "case.pcd"
    path.write_bytes(EMPTY_COMPRESSED)  # was refused: "binary_compressed data without its sizes"
    assert read_pcd(path).points.shape == (0, 3)
    path.write_bytes(HUGE_COUNT_ASCII)  # was a MemoryError after a minute, or the process killed
    assert "field x: expected a COUNT of 1, got 1000000000" in _refusal(path)
    path.write_bytes(HUGE_INTENSITY_COUNT_ASCII)  # the same, through the count of another field
    assert "line 1 of the data holds 4 values, the header declares 1,000,000,003 a point" in _refusal(path)
    path.write_bytes(ELEVEN_HEADER_LINES)  # was "error in compressed data": pypcd4 reads ten header lines only
    np.testing.assert_array_equal(read_pcd(path).points, _points(4))
    path.write_bytes(encode_pcd(_points(4)).replace(b"FIELDS x y z", b"FIELDS x y z w"))  # was "tuple index ..."
    assert "expected one SIZE, TYPE and COUNT value per field (4 fields), got 3, 3 and 3" in _refusal(path)
