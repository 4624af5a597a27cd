from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from plan2pcd.errors import InputError
from plan2pcd.io.recordings import read_scans, write_pcd_folder


@pytest.mark.parametrize(
    ("stamps", "expected"),
    [
        ("0.0\nnan\n0.2\n", "stamp 2: expected a finite number of seconds, got 'nan'"),
        ("0.0\n0.1\n0.1\n", "stamp 3: expected stamps that increase, got 0.1 after 0.1"),
        ("0.0\n0.1\n", "3 PCD files but 2 stamps"),
    ],
)
def test_pcd_folder_stamps_are_checked(tmp_path: Path, stamps: str, expected: str) -> None:
    scans = (np.full((4, 3), k, dtype=np.float32) for k in range(3))  # a generator: written as it comes
    write_pcd_folder(tmp_path / "scans", [0.0, 0.1, 0.2], scans)
    assert [t for t, _ in read_scans(tmp_path / "scans")] == pytest.approx([0.0, 0.1, 0.2])
    (tmp_path / "scans" / "stamps.txt").write_text(stamps)
    with pytest.raises(InputError, match=expected):
        list(read_scans(tmp_path / "scans"))
