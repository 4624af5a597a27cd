"""PCD v0.7 files, as PCL, Autoware and Open3D read them (through pypcd4)."""

from __future__ import annotations

import contextlib
import io
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from pypcd4 import Encoding, PointCloud

from plan2pcd.errors import InputError, ParameterError
from plan2pcd.io.outputs import write_atomic
from plan2pcd.modes import PcdEncoding
from plan2pcd.validation import finite_numbers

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
    return _split_header(raw[:4096])[0].get("DATA", "").lower()


def _split_header(head: bytes) -> tuple[dict[str, str], int]:
    """The header's keys (upper case) and values, and the offset of the byte after its ``DATA`` line (``-1``
    without one). Comment and blank lines are skipped; a key given twice keeps its last value, as PCL does."""
    header: dict[str, str] = {}
    pos = 0
    while pos < len(head):
        end = head.find(b"\n", pos)
        end = len(head) if end < 0 else end + 1
        text = head[pos:end].decode("ascii", errors="replace").strip()
        pos = end
        if not text or text.startswith("#"):
            continue
        key, value = [*text.split(None, 1), ""][:2]
        header[key.upper()] = value.strip()
        if key.upper() == "DATA":
            return header, pos
    return header, -1


MAX_HEADER_BYTES = 1 << 20  # a PCD header is a dozen short lines; a megabyte without DATA is not a PCD


def _read_header(path: Path) -> tuple[dict[str, str], int]:
    """The header's lines and where the data starts (the byte after the ``DATA`` line), of any header size."""
    with path.open("rb") as f:
        head = f.read(65536)
        while True:
            header, offset = _split_header(head)
            if offset > 0 and head[offset - 1 : offset] == b"\n":
                return header, offset
            chunk = f.read(65536) if len(head) < MAX_HEADER_BYTES else b""
            if not chunk:  # the end of the file (or a megabyte) without a whole DATA line
                return header, offset if offset >= 0 else len(head)
            head += chunk


_SIZES = {"F": (4, 8), "U": (1, 2, 4, 8), "I": (1, 2, 4, 8)}  # the sizes in bytes of each TYPE


def _layout(path: Path, header: dict[str, str]) -> tuple[list[str], list[int], list[str], list[int]]:
    """FIELDS, SIZE, TYPE and COUNT: one value per field each, of types and sizes PCL knows."""
    fields, types = header["FIELDS"].split(), header.get("TYPE", "").split()
    try:
        sizes = [int(v) for v in header.get("SIZE", "").split()]
        counts = [int(v) for v in header["COUNT"].split()] if header.get("COUNT") else [1] * len(fields)
    except ValueError:
        raise InputError(f"{path}: expected whole numbers in SIZE and COUNT, got SIZE {header.get('SIZE', '')!r} "
                         f"and COUNT {header.get('COUNT', '')!r}") from None  # fmt: skip
    if not len(sizes) == len(types) == len(counts) == len(fields):
        raise InputError(f"{path}: expected one SIZE, TYPE and COUNT value per field ({len(fields)} fields), got "
                         f"{len(sizes)}, {len(types)} and {len(counts)}")  # fmt: skip
    for name, size, kind, count in zip(fields, sizes, types, counts, strict=True):
        if size not in _SIZES.get(kind, ()):
            raise InputError(f"{path}: field {name}: expected TYPE F of SIZE 4 or 8, or TYPE U or I of SIZE 1, 2, 4 "
                             f"or 8, got TYPE {kind} of SIZE {size}")  # fmt: skip
        coordinate = name in ("x", "y", "z")
        if count < 1 or (coordinate and count != 1):
            raise InputError(f"{path}: field {name}: expected a COUNT of {'1' if coordinate else 'at least 1'}, "
                             f"got {count}")  # fmt: skip
    odd = [f for f in fields if not re.fullmatch(r"[A-Za-z0-9_]+", f)]
    if odd:  # pypcd4's header pattern would cut such a line short
        raise InputError(f"{path}: expected field names of letters, digits and _, got {odd[0]!r}")
    named = [f for f in fields if f != "_"]  # "_" marks padding, and may repeat
    if len(set(named)) != len(named):
        raise InputError(f"{path}: expected distinct field names, got FIELDS {' '.join(fields)}")
    return fields, sizes, types, counts


def _data(path: Path, header: dict[str, str], offset: int, points: int, point_size: int, values: int) -> bytes:
    """The data, checked to hold exactly the points the header declares: no fewer, no more, no trailing bytes.
    Ascii lines come back with single spaces between their values (PCL reads any run of spaces and tabs as
    one separator; pypcd4 only a single space)."""
    encoding = header["DATA"].lower()
    data_bytes = path.stat().st_size - offset
    if encoding == "binary":
        want = points * point_size
        if data_bytes != want:
            raise InputError(
                f"{path}: the header declares {points:,} points of {point_size} bytes ({want:,} bytes of "
                f"data), the file holds {data_bytes:,} bytes of data (truncated, or trailing bytes)"
            )
    elif encoding == "binary_compressed":
        if points == 0 and data_bytes == 0:  # pypcd4 writes no sizes for an empty cloud
            return b""
        with path.open("rb") as f:
            f.seek(offset)
            sizes = f.read(8)
            if len(sizes) < 8:
                raise InputError(f"{path}: binary_compressed data without its sizes (truncated)")
            compressed, raw = np.frombuffer(sizes, dtype="<u4").tolist()
            # Zeros after the compressed data are padding, as the writer of PCL's tutorial files left it (the
            # file mapped in whole pages); PCL reads past them, and so does this. Anything else there is not.
            f.seek(offset + 8 + compressed)
            padding = f.read(1 << 16) if data_bytes > 8 + compressed else b""
        want = points * point_size
        padded = 0 < len(padding) == data_bytes - 8 - compressed and not padding.strip(b"\0")
        if raw != want or (data_bytes != 8 + compressed and not padded):
            raise InputError(
                f"{path}: the header declares {points:,} points ({want:,} bytes); the compressed data says "
                f"{raw:,} bytes in {compressed:,}, and the file holds {data_bytes - 8:,} (truncated or corrupt)"
            )
    else:  # ascii: one line of ``values`` numbers a point
        lines: list[bytes] = []
        with path.open("rb") as f:
            f.seek(offset)
            for line in f:
                words = line.split()
                if not words:
                    continue
                if len(words) != values:
                    raise InputError(f"{path}: line {len(lines) + 1:,} of the data holds {len(words):,} values, "
                                     f"the header declares {values:,} a point (FIELDS and COUNT)")  # fmt: skip
                lines.append(b" ".join(words))
        if len(lines) != points:
            raise InputError(f"{path}: the header declares {points:,} points, the data holds {len(lines):,} lines")
        return b"\n".join(lines) + b"\n"
    with path.open("rb") as f:
        f.seek(offset)
        return f.read()


def _viewpoint(path: Path, header: dict[str, str]) -> str:
    """The VIEWPOINT line's seven numbers (tx ty tz qw qx qy qz), as text; the identity without the line."""
    text = header.get("VIEWPOINT", "")
    if not text:
        return "0 0 0 1 0 0 0"
    values = finite_numbers(text.split(), 7)
    if values is None:
        raise InputError(f"{path}: expected VIEWPOINT of seven numbers (tx ty tz qw qx qy qz), got {text[:60]!r}")
    return " ".join(repr(v) for v in values)


def _canonical_header(path: Path, header: dict[str, str], layout: tuple[list[str], list[int], list[str], list[int]],
                      width: int, height: int, points: int) -> bytes:  # fmt: skip
    """The header as read here, in the ten lines pypcd4 reads (it stops after ten), so that both agree."""
    fields, sizes, types, counts = layout
    lines = [
        "VERSION 0.7",
        f"FIELDS {' '.join(fields)}",
        f"SIZE {' '.join(map(str, sizes))}",
        f"TYPE {' '.join(types)}",
        f"COUNT {' '.join(map(str, counts))}",
        f"WIDTH {width}",
        f"HEIGHT {height}",
        f"VIEWPOINT {_viewpoint(path, header)}",
        f"POINTS {points}",
        f"DATA {header['DATA'].lower()}",
    ]
    return ("\n".join(lines) + "\n").encode()


def read_pcd(path: Path) -> PcdCloud:
    """Read a PCD file: points as ``(N, 3)`` float64, with its fields and encoding.

    The header and the data must agree exactly (points, bytes, lines), and every coordinate must be finite:
    anything else is a broken file, refused with an :class:`InputError` rather than read in part."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"expected a PCD file, got a folder: {path}")
    if path.exists() and not path.is_file():
        raise InputError(f"expected a PCD file, got {path}, which is not a regular file (a device or a pipe)")
    if not path.is_file():
        raise InputError(f"PCD file not found: {path}")
    header, offset = _read_header(path)
    if "FIELDS" not in header or "DATA" not in header:
        raise InputError(f"{path}: not a PCD file (expected a header with FIELDS and DATA lines)")
    fields = tuple(header["FIELDS"].split())
    if not {"x", "y", "z"} <= set(fields):
        raise InputError(f"{path}: expected fields x y z, got {' '.join(fields)}")
    if header["DATA"].lower() not in ("ascii", "binary", "binary_compressed"):
        raise InputError(f"{path}: expected DATA ascii, binary or binary_compressed, got {header['DATA']!r}")
    layout = _layout(path, header)
    try:
        points, width, height = int(header["POINTS"]), int(header["WIDTH"]), int(header["HEIGHT"])
        declared = width * height
    except (KeyError, ValueError):
        raise InputError(f"{path}: the header's POINTS, WIDTH or HEIGHT is missing or not a number") from None
    if points < 0 or points != declared:
        raise InputError(f"{path}: the header declares POINTS {points} but WIDTH x HEIGHT {declared}")
    _, sizes, _, counts = layout
    point_size = sum(s * c for s, c in zip(sizes, counts, strict=True))
    body = _data(path, header, offset, points, point_size, sum(counts))
    canonical = _canonical_header(path, header, layout, width, height, points)
    try:
        # pypcd4 reports some problems on the console too; a signalling NaN warns when cast (refused below)
        with contextlib.redirect_stderr(io.StringIO()), np.errstate(invalid="ignore"):
            cloud = PointCloud.from_fileobj(io.BufferedReader(io.BytesIO(canonical + body)))
            xyz = np.ascontiguousarray(cloud.numpy(("x", "y", "z")), dtype=np.float64)
            inten = cloud.numpy(("intensity",)).astype(np.float32).ravel() if "intensity" in fields else None
    except Exception as exc:  # pypcd4 raises plain exceptions of several kinds on broken files
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        if header["DATA"].lower() == "binary_compressed":  # the sizes agree (checked above): the LZF data is bad
            first = f"the LZF data does not decompress to the {points * point_size:,} bytes declared (corrupt)"
        raise InputError(f"{path}: cannot read the PCD data: {first}") from None
    if len(xyz) != points:
        raise InputError(f"{path}: the header declares {points:,} points, the data gave {len(xyz):,}")
    bad = ~np.isfinite(xyz).all(axis=1)
    if bad.any():
        raise InputError(f"{path}: {int(bad.sum()):,} of {points:,} points have NaN or infinite coordinates")
    return PcdCloud(xyz, fields, header["DATA"].lower(), inten, header.get("VIEWPOINT", ""))
