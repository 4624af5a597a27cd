"""PLY for CloudCompare and other viewers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

from plan2pcd.io.outputs import write_atomic

FloatArray = npt.NDArray[np.float64]


def export_ply(points: FloatArray, path: str | Path, force: bool = False) -> None:
    """A binary little-endian PLY of the points (x y z float), for CloudCompare and other viewers."""
    pts = np.ascontiguousarray(points, dtype="<f4")
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(pts)}\n"
              "property float x\nproperty float y\nproperty float z\nend_header\n")  # fmt: skip
    write_atomic(Path(path), header.encode("ascii") + pts.tobytes(), force)
