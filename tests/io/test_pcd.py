from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from plan2pcd.errors import InputError, OutputError, ParameterError
from plan2pcd.io.pcd import encode_pcd, read_pcd, write_pcd
from plan2pcd.modes import PcdEncoding
from tests.golden import DATA, golden_intensity, golden_points


@pytest.mark.parametrize("encoding", list(PcdEncoding))
def test_writer_matches_golden_file(encoding: PcdEncoding) -> None:
    assert encode_pcd(golden_points(), encoding) == (DATA / f"golden_{encoding.value}.pcd").read_bytes()


def test_writer_with_intensity_matches_golden_file() -> None:
    data = encode_pcd(golden_points(), PcdEncoding.BINARY, golden_intensity())
    assert data == (DATA / "golden_xyzi_binary.pcd").read_bytes()
    cloud = read_pcd(DATA / "golden_xyzi_binary.pcd")
    assert cloud.fields == ("x", "y", "z", "intensity")
    np.testing.assert_array_equal(cloud.intensity, golden_intensity())


@pytest.mark.parametrize("encoding", list(PcdEncoding))
def test_round_trip(tmp_path: Path, encoding: PcdEncoding) -> None:
    rng = np.random.default_rng(0)
    pts = np.round(rng.uniform(-50, 50, (1000, 3)), 2)
    path = tmp_path / "m.pcd"
    write_pcd(path, pts, encoding)
    cloud = read_pcd(path)
    assert cloud.encoding == encoding.value
    np.testing.assert_array_equal(cloud.points, pts.astype(np.float32).astype(np.float64))


@pytest.mark.parametrize("encoding", list(PcdEncoding))
def test_open3d_reads_the_same_points(encoding: PcdEncoding) -> None:
    o3d = pytest.importorskip("open3d")
    pcd = o3d.io.read_point_cloud(str(DATA / f"golden_{encoding.value}.pcd"), format="pcd")
    np.testing.assert_array_equal(np.asarray(pcd.points), golden_points())


def test_open3d_reads_a_built_map(tmp_path: Path) -> None:
    o3d = pytest.importorskip("open3d")
    from plan2pcd import build_map
    from plan2pcd.sample import sample_path

    res = build_map(
        sample_path(), tmp_path / "m.pcd", metres_per_pixel=0.02, format="binary_compressed", min_thickness_px=4
    )
    pcd = o3d.io.read_point_cloud(str(tmp_path / "m.pcd"), format="pcd")
    np.testing.assert_array_equal(np.asarray(pcd.points), res.points)


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found"):
        read_pcd(tmp_path / "none.pcd")
    text = tmp_path / "x.pcd"
    text.write_text("hello\n")
    with pytest.raises(InputError, match="not a PCD file"):
        read_pcd(text)
    with pytest.raises(InputError, match="truncated"):
        read_pcd(DATA / "broken_truncated.pcd")


def _pcd(points: int, data: bytes, encoding: str = "binary", comment_lines: int = 0) -> bytes:
    comments = "".join(f"# a comment line that pads the header {i:06d}\n" for i in range(comment_lines))
    head = (f"# .PCD v0.7\n{comments}VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
            f"WIDTH {points}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {points}\nDATA {encoding}\n")  # fmt: skip
    return head.encode() + data


def test_header_and_data_must_agree(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    body = rng.uniform(0, 10, (50, 3)).astype("<f4")
    cases = {
        "fewer points than declared": (_pcd(50, body[:25].tobytes()), "truncated"),
        "2e9 points declared": (_pcd(2_000_000_000, body.tobytes()), "declares 2,000,000,000 points"),
        "trailing bytes": (_pcd(50, body.tobytes() + b"\x00" * 7), "trailing bytes"),
        "ascii lines missing": (_pcd(50, "\n".join(" ".join(map(str, r)) for r in body[:30]).encode(), "ascii"),
                                "the data holds 30 lines"),
        "NaN": (_pcd(50, np.where(np.arange(150).reshape(50, 3) == 4, np.nan, body).astype("<f4").tobytes()),
                "1 of 50 points have NaN"),
    }  # fmt: skip
    for name, (raw, message) in cases.items():
        path = tmp_path / f"{name}.pcd"
        path.write_bytes(raw)
        with pytest.raises(InputError, match=message):
            read_pcd(path)
    # A header of any length (here over 4096 bytes of comments) is a header.
    long = tmp_path / "long.pcd"
    long.write_bytes(_pcd(50, body.tobytes(), comment_lines=120))
    np.testing.assert_array_equal(read_pcd(long).points, body.astype(np.float64))


def test_writer_refuses_bad_points_and_keeps_existing_files(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="finite"):
        encode_pcd(np.array([[0.0, np.nan, 0.0]]))
    with pytest.raises(ParameterError, match=r"\(N, 3\)"):
        encode_pcd(np.zeros((3, 2)))
    path = tmp_path / "m.pcd"
    path.write_bytes(b"old")
    with pytest.raises(OutputError, match="exists"):
        write_pcd(path, golden_points())
    assert path.read_bytes() == b"old"
    write_pcd(path, golden_points(), force=True)
    assert read_pcd(path).points.shape == (32, 3)
    assert [p.name for p in tmp_path.iterdir()] == ["m.pcd"]  # no temporary file left behind


def test_outputs_are_regular_files_only(tmp_path: Path) -> None:
    # A device node, a FIFO or an empty name is refused, with or without force (as root, /dev/full was
    # replaced by a regular file).
    import os

    from plan2pcd.io.outputs import write_atomic

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    for target in (Path("/dev/null"), fifo):
        with pytest.raises(OutputError, match="not a regular file"):
            write_pcd(target, golden_points(), force=True)
    assert Path("/dev/null").is_char_device() and fifo.is_fifo()
    with pytest.raises(OutputError, match="empty"):
        write_atomic(Path(""), b"x", force=True)


def test_a_folder_or_a_device_is_not_a_pcd_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="expected a PCD file, got a folder"):
        read_pcd(tmp_path)
    with pytest.raises(InputError, match="not a regular file"):
        read_pcd(Path("/dev/null"))



def test_compressed_data_padded_with_zeros_reads_as_pcl_reads_it(tmp_path: Path) -> None:
    # PCL's tutorial scans end in zeros after the compressed data (the writer mapped whole pages); PCL reads
    # them, so must this. Other bytes there are still an error.
    raw = encode_pcd(golden_points(), PcdEncoding.BINARY_COMPRESSED)
    padded = tmp_path / "padded.pcd"
    padded.write_bytes(raw + b"\x00" * 3911)
    np.testing.assert_array_equal(read_pcd(padded).points, read_pcd(DATA / "golden_binary_compressed.pcd").points)
    junk = tmp_path / "junk.pcd"
    junk.write_bytes(raw + b"\x00\x00x")
    with pytest.raises(InputError, match="truncated or corrupt"):
        read_pcd(junk)
