"""PCD v0.7 files, as PCL, Autoware and Open3D read them (through pypcd4)."""

from __future__ import annotations

import contextlib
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


MAX_HEADER_BYTES = 1 << 20  # a PCD header is a dozen short lines; a megabyte without DATA is not a PCD


def _read_header(path: Path) -> tuple[dict[str, str], int]:
    """The header's lines and where the data starts (the byte after the ``DATA`` line), of any header size."""
    with path.open("rb") as f:
        head = b""
        while b"\nDATA" not in head and not head.startswith(b"DATA") and len(head) < MAX_HEADER_BYTES:
            chunk = f.read(65536)
            if not chunk:
                break
            head += chunk
        start = head.find(b"\nDATA") + 1 if not head.startswith(b"DATA") else 0
        end = head.find(b"\n", start)
        if end < 0:  # the DATA line is the last line of the file: no data
            end = len(head) - 1 if head.endswith(b"\n") else len(head)
    return _header(head[: end + 1]), end + 1


def _point_size(header: dict[str, str]) -> int:
    sizes = [int(v) for v in header.get("SIZE", "").split()]
    counts = [int(v) for v in header.get("COUNT", "").split()] or [1] * len(sizes)
    return sum(s * c for s, c in zip(sizes, counts, strict=True))


def _check_data_size(path: Path, header: dict[str, str], offset: int, points: int) -> None:
    """The data holds exactly the points the header declares: no fewer, no more, no trailing bytes."""
    encoding = header["DATA"].lower()
    data_bytes = path.stat().st_size - offset
    if encoding == "binary":
        want = points * _point_size(header)
        if data_bytes != want:
            raise InputError(
                f"{path}: the header declares {points:,} points of {_point_size(header)} bytes ({want:,} bytes of "
                f"data), the file holds {data_bytes:,} bytes of data (truncated, or trailing bytes)"
            )
    elif encoding == "binary_compressed":
        with path.open("rb") as f:
            f.seek(offset)
            sizes = f.read(8)
        if len(sizes) < 8:
            raise InputError(f"{path}: binary_compressed data without its sizes (truncated)")
        compressed, raw = np.frombuffer(sizes, dtype="<u4").tolist()
        want = points * _point_size(header)
        if raw != want or data_bytes != 8 + compressed:
            raise InputError(
                f"{path}: the header declares {points:,} points ({want:,} bytes); the compressed data says "
                f"{raw:,} bytes in {compressed:,}, and the file holds {data_bytes - 8:,} (truncated or corrupt)"
            )
    elif encoding == "ascii":
        with path.open("rb") as f:
            f.seek(offset)
            lines = sum(1 for line in f if line.strip())
        if lines != points:
            raise InputError(f"{path}: the header declares {points:,} points, the data holds {lines:,} lines")


def read_pcd(path: Path) -> PcdCloud:
    """Read a PCD file: points as ``(N, 3)`` float64, with its fields and encoding.

    The header and the data must agree exactly (points, bytes, lines), and every coordinate must be finite:
    anything else is a broken file, refused with an :class:`InputError` rather than read in part."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"PCD file not found: {path}")
    header, offset = _read_header(path)
    if "FIELDS" not in header or "DATA" not in header:
        raise InputError(f"{path}: not a PCD file (expected a header with FIELDS and DATA lines)")
    fields = tuple(header["FIELDS"].split())
    if not {"x", "y", "z"} <= set(fields):
        raise InputError(f"{path}: expected fields x y z, got {' '.join(fields)}")
    try:
        points = int(header.get("POINTS", "-1"))
        declared = int(header["WIDTH"]) * int(header["HEIGHT"])
        _point_size(header)
    except (KeyError, ValueError):
        what = "POINTS, WIDTH, HEIGHT, SIZE or COUNT"
        raise InputError(f"{path}: the header's {what} is missing or not a number") from None
    if points < 0 or points != declared:
        raise InputError(f"{path}: the header declares POINTS {points} but WIDTH x HEIGHT {declared}")
    _check_data_size(path, header, offset, points)
    try:
        with contextlib.redirect_stderr(io.StringIO()):  # pypcd4 reports some problems on the console too
            cloud = PointCloud.from_path(path)
            xyz = np.ascontiguousarray(cloud.numpy(("x", "y", "z")), dtype=np.float64)
            inten = cloud.numpy(("intensity",)).astype(np.float32).ravel() if "intensity" in fields else None
    except Exception as exc:  # pypcd4 raises plain exceptions of several kinds on broken files
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"{path}: cannot read the PCD data: {first}") from None
    if len(xyz) != points:
        raise InputError(f"{path}: the header declares {points:,} points, the data gave {len(xyz):,}")
    bad = ~np.isfinite(xyz).all(axis=1)
    if bad.any():
        raise InputError(f"{path}: {int(bad.sum()):,} of {points:,} points have NaN or infinite coordinates")
    return PcdCloud(xyz, fields, header["DATA"].lower(), inten, header.get("VIEWPOINT", ""))
