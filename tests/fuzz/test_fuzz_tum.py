"""Fuzz target: the TUM pose reader (``plan2pcd.io.recordings.read_tum``).

Valid files (``t x y z qx qy qz qw`` lines with increasing stamps and unit quaternions, comments and blank
lines among them) are generated, then changed row by row (NaN, infinities and numbers past float range in a
cell, a zero or non-unit quaternion, a stamp repeated or going back, a cell dropped or added, words for
numbers) and as bytes (flips, insertion of non-UTF-8 bytes, truncation). Property: ``read_tum`` returns one
stamp and one pose for each data line (finite stamps that increase, rigid 4x4 poses; an unchanged file gives
back its poses) or raises a ``Plan2PcdError``; nothing else.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt
from hypothesis import example, given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from plan2pcd.errors import InputError
from plan2pcd.io.recordings import read_tum
from tests.fuzz.common import attempt, mutate_bytes, wrong

READER = "tum"
Case = tuple[bytes, npt.NDArray[np.float64], bool]  # the file, the rows it was made from, unchanged or not
ODD_CELLS = ("nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e400", "-1e400", "9" * 400, "1e-400", "", "x",
             "0x10", "1_0", "1,5", "--1", "+1", "1e", ".", "\u0661")  # fmt: skip


def _line(row: npt.NDArray[np.float64]) -> str:
    return " ".join(f"{v:.9f}" for v in row)


@st.composite
def valid_rows(draw: st.DrawFn) -> npt.NDArray[np.float64]:
    n = draw(st.integers(1, 12))
    steps = draw(st.lists(st.floats(1e-3, 10), min_size=n, max_size=n))
    stamps = draw(st.floats(0, 2e9)) + np.cumsum(steps)
    xyz = np.array(draw(st.lists(st.tuples(*[st.floats(-1e3, 1e3)] * 3), min_size=n, max_size=n)))
    q = np.array(draw(st.lists(st.tuples(*[st.floats(-1, 1)] * 4), min_size=n, max_size=n)))
    q = np.where(np.linalg.norm(q, axis=1, keepdims=True) < 0.1, [0.0, 0.0, 0.0, 1.0], q)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    return np.column_stack([stamps, xyz, q])


@st.composite
def cases(draw: st.DrawFn) -> Case:
    rows = draw(valid_rows())
    lines = [_line(r) for r in rows]
    kind = draw(st.sampled_from(("none", "rows", "rows", "bytes", "rows+bytes")))
    if kind in ("rows", "rows+bytes"):
        for _ in range(draw(st.integers(1, 3))):
            i = draw(st.integers(0, len(lines) - 1))
            cells = lines[i].split()
            change = draw(st.sampled_from(("cell", "zero q", "scaled q", "repeat stamp", "earlier stamp", "drop",
                                           "add", "comment", "blank", "swap")))  # fmt: skip
            if change == "cell" and cells:
                cells[draw(st.integers(0, len(cells) - 1))] = draw(st.sampled_from(ODD_CELLS))
            elif change == "zero q" and len(cells) == 8:
                cells[4:8] = ["0", "0", "0", "0"]
            elif change == "scaled q" and len(cells) == 8:
                scale = draw(st.sampled_from((0.5, 2.0, 1e-12, 1e12)))
                cells[4:8] = [f"{float(c) * scale:.9g}" if c.lstrip("-").replace(".", "").isdigit() else c
                              for c in cells[4:8]]  # fmt: skip
            elif change in ("repeat stamp", "earlier stamp") and i > 0 and cells:
                cells[0] = lines[i - 1].split()[0] if lines[i - 1].split() else "0"
                if change == "earlier stamp" and cells[0].replace(".", "").isdigit():
                    cells[0] = f"{float(cells[0]) - 1:.9f}"
            elif change == "drop" and cells:
                del cells[draw(st.integers(0, len(cells) - 1))]
            elif change == "add":
                cells.insert(draw(st.integers(0, len(cells))), "0.5")
            elif change == "comment":
                cells = ["#", *cells]
            elif change == "blank":
                lines.insert(i, draw(st.sampled_from(("", "   ", "\t", "# header", "#"))))
            elif change == "swap" and i > 0:
                lines[i - 1], lines[i] = lines[i], lines[i - 1]
                continue
            lines[i] = " ".join(cells)
    raw = ("# timestamp x y z qx qy qz qw\n" + "\n".join(lines) + "\n").encode()
    valid = ("# timestamp x y z qx qy qz qw\n" + "\n".join(_line(r) for r in rows) + "\n").encode()
    if kind in ("bytes", "rows+bytes"):
        raw = draw(mutate_bytes(raw))
    return raw, rows, raw == valid


def data_lines(raw: bytes) -> int:
    """The TUM lines of a file: lines with something before a ``#``."""
    text = raw.decode("utf-8")
    return sum(1 for line in text.split("\n") if line.split("#", 1)[0].split())


def run_case(scratch: Path, case: Case) -> None:
    """Write the case's file and check what ``read_tum`` makes of it."""
    raw, rows, unchanged = case
    path = scratch / "poses.tum"
    path.write_bytes(raw)
    result = attempt(READER, lambda: read_tum(path))
    if result is None:
        wrong(READER, not unchanged, "a valid TUM file was refused")
        return
    stamps, poses = result
    wrong(READER, len(stamps) == len(poses) == data_lines(raw), f"{len(poses)} poses of {data_lines(raw)} lines")
    wrong(READER, bool(np.isfinite(stamps).all() and (np.diff(stamps) > 0).all()), f"stamps {stamps[:5]}")
    for m in poses:
        r = m[:3, :3]
        rigid = np.isfinite(m).all() and np.allclose(r @ r.T, np.eye(3), atol=1e-6) and np.isclose(np.linalg.det(r), 1)
        wrong(READER, bool(rigid) and np.array_equal(m[3], [0.0, 0.0, 0.0, 1.0]), f"a pose that is not rigid: {m}")
    if unchanged:
        want = [Rotation.from_quat(r[4:8]).as_matrix() for r in rows]
        same = all(np.allclose(m[:3, :3], w, atol=1e-6) and np.allclose(m[:3, 3], r[1:4], atol=1e-6)
                   for m, w, r in zip(poses, want, rows, strict=True))  # fmt: skip
        wrong(READER, np.allclose(stamps, rows[:, 0], rtol=0, atol=1e-6) and same, "an unchanged file read otherwise")


# Regression inputs, each a fault this target found (see docs/reliability.md).
ZERO_QUATERNION = b"0 0 0 0 0 0 0 0\n"  # was ValueError "Found zero norm quaternions" from scipy
NAN_POSITION = b"0 nan 0 0 0 0 0 1\n"  # was read: a pose of NaN
INF_STAMP = b"1e400 0 0 0 0 0 0 1\n"  # was read: a stamp of inf
REPEATED_STAMP = b"1 0 0 0 0 0 0 1\n1 5 0 0 0 0 0 1\n"  # was read: two poses at one time (Slerp refuses later)
SCALED_QUATERNION = b"0 0 0 0 0 0 0 2\n"  # was read, normalized without a word


@given(case=cases())
@example(case=(ZERO_QUATERNION, np.zeros((0, 8)), False))
@example(case=(NAN_POSITION, np.zeros((0, 8)), False))
@example(case=(INF_STAMP, np.zeros((0, 8)), False))
@example(case=(REPEATED_STAMP, np.zeros((0, 8)), False))
@example(case=(SCALED_QUATERNION, np.zeros((0, 8)), False))
def test_read_tum(scratch: Path, case: Case) -> None:
    run_case(scratch, case)


def test_regressions(tmp_path: Path) -> None:
    """The faults found, with the line each now gets."""
    path = tmp_path / "poses.tum"
    unit = "line 1: expected a unit quaternion (qx qy qz qw), got one of norm"
    for raw, message in [(ZERO_QUATERNION, f"{unit} 0"),
                         (NAN_POSITION, "line 1: expected finite numbers, got 'nan'"),
                         (INF_STAMP, "line 1: expected finite numbers, got '1e400'"),
                         (REPEATED_STAMP, "line 2: expected stamps that increase, got 1 after 1"),
                         (SCALED_QUATERNION, f"{unit} 2")]:  # fmt: skip
        path.write_bytes(raw)
        try:
            read_tum(path)
        except InputError as exc:
            assert message in str(exc), str(exc)
        else:
            raise AssertionError(f"read {raw!r}")
