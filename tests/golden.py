"""The points of the golden PCD files in tests/data (run this module to write them again)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

DATA = Path(__file__).parent / "data"


def golden_points() -> npt.NDArray[np.float64]:
    """32 points on a grid, float32-exact, with a negative and a large coordinate."""
    g = np.stack(np.meshgrid(np.arange(4), np.arange(4), np.arange(2), indexing="ij"), axis=-1).reshape(-1, 3)
    pts: npt.NDArray[np.float64] = g * np.array([0.25, 0.5, 1.5]) + np.array([-2.0, 1000.0, 0.0])
    return pts.astype(np.float32).astype(np.float64)


def golden_intensity() -> npt.NDArray[np.float32]:
    return np.arange(32, dtype=np.float32) * 0.5


if __name__ == "__main__":
    from plan2pcd.io.pcd import encode_pcd
    from plan2pcd.modes import PcdEncoding

    DATA.mkdir(exist_ok=True)
    for enc in PcdEncoding:
        (DATA / f"golden_{enc.value}.pcd").write_bytes(encode_pcd(golden_points(), enc))
    (DATA / "golden_xyzi_binary.pcd").write_bytes(encode_pcd(golden_points(), PcdEncoding.BINARY, golden_intensity()))
