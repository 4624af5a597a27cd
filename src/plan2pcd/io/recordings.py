"""Scans on disk: ROS 1 and ROS 2 bags (sqlite3, mcap) with PointCloud2, PCD folders, and TUM pose files.

Bags are read and written with rosbags; no ROS installation is needed.
"""

from __future__ import annotations

import math
import re
import shutil
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, cast

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from plan2pcd.errors import InputError, OutputError
from plan2pcd.io.outputs import write_atomic
from plan2pcd.io.pcd import encode_pcd, read_pcd

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

FloatArray = npt.NDArray[np.float64]
T0_S = 1_700_000_000.0  # simulated stamps start here (2023-11-14), as a recorded bag's would
_PF = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}  # PointField datatypes


class _Time(Protocol):
    @property
    def sec(self) -> int: ...
    @property
    def nanosec(self) -> int: ...


class _Header(Protocol):
    @property
    def stamp(self) -> _Time: ...


class _PointField(Protocol):
    @property
    def name(self) -> str: ...
    @property
    def offset(self) -> int: ...
    @property
    def datatype(self) -> int: ...


class PointCloud2Like(Protocol):
    """The parts of a ``sensor_msgs/msg/PointCloud2`` message that are read here; rosbags' message classes of
    ROS 1 and ROS 2 both match it."""

    @property
    def header(self) -> _Header: ...
    @property
    def height(self) -> int: ...
    @property
    def width(self) -> int: ...
    @property
    def fields(self) -> Sequence[_PointField]: ...
    @property
    def is_bigendian(self) -> bool: ...
    @property
    def point_step(self) -> int: ...
    @property
    def data(self) -> npt.NDArray[np.uint8]: ...


def write_tum(path: Path, stamps: npt.ArrayLike, poses: Sequence[FloatArray]) -> None:
    """TUM format: ``t x y z qx qy qz qw`` per line."""


    lines = ["# timestamp x y z qx qy qz qw (T_map_sensor)"]
    for t, m in zip(np.asarray(stamps, dtype=np.float64).tolist(), poses, strict=True):
        q = Rotation.from_matrix(m[:3, :3]).as_quat()
        lines.append(f"{t:.6f} {m[0, 3]:.6f} {m[1, 3]:.6f} {m[2, 3]:.6f} {q[0]:.9f} {q[1]:.9f} {q[2]:.9f} {q[3]:.9f}")
    write_atomic(Path(path), ("\n".join(lines) + "\n").encode(), force=True)


_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")  # a decimal number, as TUM files write them
UNIT_TOLERANCE = 0.01  # a quaternion's norm may differ from 1 by this (rounded digits); more is not a rotation


def read_tum(path: Path) -> tuple[FloatArray, list[FloatArray]]:
    """Stamps (s) and 4x4 poses of a TUM file: a line ``t x y z qx qy qz qw`` a pose, finite decimal numbers,
    stamps that increase, unit quaternions; blank lines and text after ``#`` are skipped. Anything else is one
    :class:`InputError` naming the line."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"ground-truth file not found: {path}")
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: expected TUM text (UTF-8), got byte 0x{raw[exc.start]:02x} at offset "
                         f"{exc.start:,}, which is not UTF-8") from None  # fmt: skip
    rows: list[list[float]] = []
    previous = ""
    for number, line in enumerate(text.split("\n"), start=1):
        words = line.split("#", 1)[0].split()
        if not words:
            continue
        where = f"{path}: line {number}"
        if len(words) != 8:
            raise InputError(f"{where}: expected 8 numbers 't x y z qx qy qz qw', got {len(words)}")
        for word in words:
            if not _NUMBER.fullmatch(word):
                non_finite = word.lower().lstrip("+-") in ("nan", "inf", "infinity")
                raise InputError(f"{where}: expected {'finite numbers' if non_finite else 'a number'}, "
                                 f"got {word[:20]!r}")  # fmt: skip
        row = [float(w) for w in words]
        big = next((w for w, v in zip(words, row, strict=True) if not np.isfinite(v)), None)
        if big is not None:
            raise InputError(f"{where}: expected finite numbers, got {big[:20]!r}")
        if rows and not row[0] > rows[-1][0]:
            raise InputError(f"{where}: expected stamps that increase, got {words[0]} after {previous}")
        norm = float(np.linalg.norm(row[4:8]))
        if abs(norm - 1.0) > UNIT_TOLERANCE:
            raise InputError(f"{where}: expected a unit quaternion (qx qy qz qw), got one of norm {norm:.3g}")
        rows.append(row)
        previous = words[0]
    if not rows:
        raise InputError(f"{path}: expected TUM lines 't x y z qx qy qz qw', got none")
    data = np.array(rows, dtype=np.float64)
    poses = np.tile(np.eye(4), (len(data), 1, 1))
    poses[:, :3, :3] = Rotation.from_quat(data[:, 4:8]).as_matrix()
    poses[:, :3, 3] = data[:, 1:4]
    return data[:, 0], list(poses)


def _typestore() -> Typestore:
    # rosbags is imported in the functions that read or write bags: plan2pcd --help and builds do not load it.
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def write_bag(path: Path, stamps: npt.ArrayLike,
              clouds: Iterable[tuple[npt.NDArray[np.floating[Any]], npt.NDArray[np.uint16]]],
              topic: str = "/points_raw", frame_id: str = "velodyne", force: bool = False) -> None:  # fmt: skip
    """A ROS 2 bag (mcap) with one ``sensor_msgs/msg/PointCloud2`` (x y z intensity ring) per scan; ``clouds``
    gives each scan's points and rings, and may be a generator: each message is written as it comes. A
    stamp without a scan, or a scan without a stamp, is a :class:`ValueError`."""

    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys.stores.ros2_humble import builtin_interfaces__msg__Time as Time
    from rosbags.typesys.stores.ros2_humble import sensor_msgs__msg__PointCloud2 as PointCloud2
    from rosbags.typesys.stores.ros2_humble import sensor_msgs__msg__PointField as PointField
    from rosbags.typesys.stores.ros2_humble import std_msgs__msg__Header as Header

    path = Path(path)
    if path.exists():
        if not force:
            raise OutputError(f"{path} exists; use --force to overwrite it")
        shutil.rmtree(path)
    ts = _typestore()
    layout = (("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("intensity", 12, 7), ("ring", 16, 4))
    fields = [PointField(name=n, offset=o, datatype=d, count=1) for n, o, d in layout]
    dtype = np.dtype({"names": ["x", "y", "z", "intensity", "ring"], "formats": ["<f4", "<f4", "<f4", "<f4", "<u2"],
                      "offsets": [0, 4, 8, 12, 16], "itemsize": 18})  # fmt: skip
    # Written under a temporary folder, then moved into place whole; the bag keeps its own name inside.
    staging = path.with_name(f".{path.name}.part")
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir()
    tmp = staging / path.name
    with Writer(tmp, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection(topic, PointCloud2.__msgtype__, typestore=ts)
        for t, (pts, ring) in zip(np.asarray(stamps, dtype=np.float64).tolist(), clouds, strict=True):
            ns = round(t * 1e9)
            arr = np.zeros(len(pts), dtype=dtype)
            arr["x"], arr["y"], arr["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
            arr["ring"] = ring
            msg = PointCloud2(
                header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=frame_id),
                height=1, width=len(pts), fields=fields, is_bigendian=False, point_step=18, row_step=18 * len(pts),
                data=np.frombuffer(arr.tobytes(), dtype=np.uint8), is_dense=True,
            )  # fmt: skip
            writer.write(conn, ns, ts.serialize_cdr(msg, PointCloud2.__msgtype__))
    tmp.rename(path)
    staging.rmdir()


def cloud_points(msg: PointCloud2Like) -> FloatArray:
    """x, y, z of a PointCloud2 message as ``(N, 3)`` float64, non-finite points dropped."""
    fields = {f.name: f for f in msg.fields}
    if not {"x", "y", "z"} <= set(fields):
        raise InputError(f"PointCloud2 without x, y, z fields (it has {', '.join(fields)})")
    endian = ">" if msg.is_bigendian else "<"
    spec: Any = {
        "names": ["x", "y", "z"],
        "formats": [endian + _PF[fields[k].datatype] for k in "xyz"],
        "offsets": [fields[k].offset for k in "xyz"],
        "itemsize": msg.point_step,
    }
    dtype = np.dtype(spec)
    n = msg.width * msg.height
    arr: Any = np.frombuffer(bytes(msg.data), dtype=dtype, count=n)
    pts = np.stack([arr["x"], arr["y"], arr["z"]], axis=1).astype(np.float64)
    return pts[np.isfinite(pts).all(axis=1)]


def read_scans(path: Path, topic: str | None = None) -> Iterator[tuple[float, FloatArray]]:
    """(stamp in s, points) of every scan of a bag (ROS 1 ``.bag``, ROS 2 folder, ``.mcap`` or ``.db3``) or of
    a folder of PCD files (stamps from ``stamps.txt`` or ``ground_truth.tum`` in it, else 0.1 s apart)."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"scans not found: {path}")
    if path.is_dir() and not (path / "metadata.yaml").is_file() and list(path.glob("*.pcd")):
        yield from _read_pcd_folder(path)
        return
    from rosbags.highlevel import AnyReader

    bag = path.parent if path.suffix in (".mcap", ".db3") and (path.parent / "metadata.yaml").is_file() else path
    try:
        reader = AnyReader([bag], default_typestore=_typestore())
        reader.open()
    except Exception as exc:  # rosbags raises its own kinds for unreadable bags
        raise InputError(f"{path}: not a readable bag or PCD folder: {exc}") from None
    try:
        clouds = [c for c in reader.connections if c.msgtype == "sensor_msgs/msg/PointCloud2"]
        if topic is not None:
            clouds = [c for c in clouds if c.topic == topic]
        if not clouds:
            topics = ", ".join(f"{c.topic} ({c.msgtype})" for c in reader.connections) or "none"
            want = f"on {topic}" if topic else "on any topic"
            raise InputError(f"{path}: no sensor_msgs/PointCloud2 messages {want}; the bag has {topics}")
        if len({c.topic for c in clouds}) > 1:
            raise InputError(f"{path}: PointCloud2 on several topics ({', '.join(sorted({c.topic for c in clouds}))}): "
                             "choose one with --topic")  # fmt: skip
        for conn, _, raw in reader.messages(connections=clouds):
            # Only connections of msgtype sensor_msgs/msg/PointCloud2 are read; deserialize is typed as object.
            msg = cast(PointCloud2Like, reader.deserialize(raw, conn.msgtype))
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            yield stamp, cloud_points(msg)
    finally:
        reader.close()


def _read_pcd_folder(path: Path) -> Iterator[tuple[float, FloatArray]]:

    files = sorted(path.glob("*.pcd"))
    stamps: FloatArray | None = None
    if (path / "stamps.txt").is_file():
        stamps = _read_stamps(path / "stamps.txt")
    elif (path / "ground_truth.tum").is_file():
        stamps = read_tum(path / "ground_truth.tum")[0]
    if stamps is not None and len(stamps) != len(files):
        raise InputError(f"{path}: {len(files)} PCD files but {len(stamps)} stamps")
    for k, f in enumerate(files):
        yield (float(stamps[k]) if stamps is not None else 0.1 * k), read_pcd(f).points


def _read_stamps(path: Path) -> FloatArray:
    """``stamps.txt`` of a PCD folder: one finite number (s) a line, increasing."""
    try:
        words = path.read_text(encoding="utf-8").split()
    except UnicodeDecodeError:
        raise InputError(f"{path}: expected one stamp (s) a line as UTF-8 text, got bytes that are not") from None
    stamps: list[float] = []
    for k, word in enumerate(words, start=1):
        value = float(word) if _NUMBER.fullmatch(word) else math.nan
        if not math.isfinite(value):
            raise InputError(f"{path}: stamp {k}: expected a finite number of seconds, got {word[:20]!r}")
        if stamps and not value > stamps[-1]:
            raise InputError(f"{path}: stamp {k}: expected stamps that increase, got {word} after {stamps[-1]!r}")
        stamps.append(value)
    return np.array(stamps, dtype=np.float64)


def write_pcd_folder(
    path: Path, stamps: npt.ArrayLike, scans: Iterable[npt.NDArray[np.floating[Any]]], force: bool = False
) -> None:
    """One PCD file a scan (``000000.pcd`` ...) and ``stamps.txt``; ``scans`` may be a generator."""

    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    for k, pts in enumerate(scans):
        write_atomic(path / f"{k:06d}.pcd", encode_pcd(np.asarray(pts, dtype=np.float64)), force)
    text = "\n".join(f"{t:.6f}" for t in np.asarray(stamps, dtype=np.float64).tolist()) + "\n"
    write_atomic(path / "stamps.txt", text.encode(), force)
