"""PCD v0.7 files, as PCL, Autoware and Open3D read them (through pypcd4)."""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from pypcd4 import Encoding, PointCloud

from plan2pcd.errors import InputError, ParameterError
from plan2pcd.io.outputs import write_atomic
from plan2pcd.modes import PcdEncoding

FloatArray = npt.NDArray[np.float64]


_ENCODINGS = {
    PcdEncoding.ASCII: Encoding.ASCII,
    PcdEncoding.BINARY: Encoding.BINARY,
    PcdEncoding.BINARY_COMPRESSED: Encoding.BINARY_COMPRESSED,
}


@dataclass(frozen=True)
class PcdCloud:
    """A PCD file's points and header facts."""

    points: FloatArray  # (N, 3) x, y, z
    fields: tuple[str, ...]
    encoding: str
    intensity: npt.NDArray[np.float32] | None = None
    viewpoint: str = ""


def encode_pcd(
    points: FloatArray,
    encoding: PcdEncoding = PcdEncoding.BINARY,
    intensity: npt.NDArray[np.float32] | None = None,
) -> bytes:
    """The bytes of a PCD v0.7 file with fields x y z (and intensity) as float32."""
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ParameterError(f"expected (N, 3) points, got shape {pts.shape}")
    if not np.isfinite(pts).all():
        raise ParameterError("points must be finite; got NaN or infinite coordinates")
    xyz = pts.astype(np.float32)
    if intensity is None:
        cloud = PointCloud.from_xyz_points(xyz)
    else:
        inten = np.asarray(intensity, dtype=np.float32).reshape(-1, 1)
        if len(inten) != len(xyz):
            raise ParameterError(f"expected one intensity per point ({len(xyz)}), got {len(inten)}")
        cloud = PointCloud.from_xyzi_points(np.hstack([xyz, inten]))
    buf = io.BytesIO()
    cloud.save(buf, encoding=_ENCODINGS[PcdEncoding(encoding)])
    return buf.getvalue()


def write_pcd(
    path: Path,
    points: FloatArray,
    encoding: PcdEncoding = PcdEncoding.BINARY,
    intensity: npt.NDArray[np.float32] | None = None,
    force: bool = False,
) -> None:
    """Write a PCD file atomically; an existing file is kept unless ``force``."""
    write_atomic(Path(path), encode_pcd(points, encoding, intensity), force)


def data_encoding(raw: bytes) -> str:
    """The ``DATA`` line of PCD bytes. pypcd4 writes ``binary`` where LZF cannot make the data smaller."""
    return _header(raw[:4096]).get("DATA", "").lower()


def _header(raw: bytes) -> dict[str, str]:
    header: dict[str, str] = {}
    for line in raw.split(b"\n"):
        text = line.decode("ascii", errors="replace").strip()
        if not text or text.startswith("#"):
            continue
        key, _, value = text.partition(" ")
        header[key.upper()] = value.strip()
        if key.upper() == "DATA":
            break
    return header


def read_pcd(path: Path) -> PcdCloud:
    """Read a PCD file: points as ``(N, 3)`` float64, with its fields and encoding."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"PCD file not found: {path}")
    with path.open("rb") as f:
        head = f.read(4096)
    header = _header(head)
    if "FIELDS" not in header or "DATA" not in header:
        raise InputError(f"{path}: not a PCD file (expected a header with FIELDS and DATA lines)")
    fields = tuple(header["FIELDS"].split())
    if not {"x", "y", "z"} <= set(fields):
        raise InputError(f"{path}: expected fields x y z, got {' '.join(fields)}")
    try:
        cloud = PointCloud.from_path(path)
        xyz = np.ascontiguousarray(cloud.numpy(("x", "y", "z")), dtype=np.float64)
        inten = cloud.numpy(("intensity",)).astype(np.float32).ravel() if "intensity" in fields else None
    except Exception as exc:  # pypcd4 raises plain exceptions of several kinds on broken files
        raise InputError(f"{path}: cannot read the PCD data: {exc}") from None
    return PcdCloud(xyz, fields, header["DATA"].lower(), inten, header.get("VIEWPOINT", ""))
