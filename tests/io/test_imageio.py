from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from plan2pcd import build_map
from plan2pcd.errors import InputError
from plan2pcd.io.images import probe, read_drawing
from tests.helpers import draw_walls

WALLS = [(20, 20, 180, 30), (20, 30, 30, 130)]


@pytest.fixture
def grey(tmp_path: Path) -> np.ndarray:
    return draw_walls(tmp_path / "plan.png", (200, 150), WALLS)


@pytest.mark.parametrize("ext", [".png", ".tif", ".bmp", ".pgm", ".jpg"])
def test_formats_give_the_same_map(tmp_path: Path, grey: np.ndarray, ext: str) -> None:
    path = tmp_path / f"p{ext}"
    assert cv2.imwrite(str(path), grey)
    ref = build_map(tmp_path / "plan.png", metres_per_pixel=0.01, gap_m=0.1)
    res = build_map(path, metres_per_pixel=0.01, gap_m=0.1)
    if ext == ".jpg":  # lossy: the same walls within a pixel
        assert len(res.wall_points_xy) == pytest.approx(len(ref.wall_points_xy), rel=0.05)
        assert np.abs(np.sort(res.wall_points_xy, axis=0) - np.sort(ref.wall_points_xy, axis=0)).max() < 0.02
    else:
        np.testing.assert_array_equal(res.points, ref.points)


def test_colour_16_bit_and_alpha(tmp_path: Path, grey: np.ndarray) -> None:
    colour = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)
    cv2.imwrite(str(tmp_path / "c.png"), colour)
    cv2.imwrite(str(tmp_path / "16.png"), grey.astype(np.uint16) * 257)
    rgba = np.dstack([colour, np.full(grey.shape, 255, np.uint8)])
    rgba[:, 100:, 3] = 0  # the right half transparent: paper
    cv2.imwrite(str(tmp_path / "a.png"), rgba)
    np.testing.assert_array_equal(read_drawing(tmp_path / "c.png"), grey)
    np.testing.assert_array_equal(read_drawing(tmp_path / "16.png"), grey)
    alpha = read_drawing(tmp_path / "a.png")
    assert (alpha[:, 100:] == 255).all() and (alpha[:, :100] == grey[:, :100]).all()


def test_jpeg_exif_orientation_is_applied(tmp_path: Path, grey: np.ndarray) -> None:
    path = tmp_path / "rot.jpg"
    # Stored turned a quarter anticlockwise, with EXIF orientation 6 ("rotate 90 clockwise to show").
    stored = np.ascontiguousarray(np.rot90(grey, 1))
    exif = Image.Exif()
    exif[0x0112] = 6
    Image.fromarray(stored).save(path, quality=98, exif=exif.tobytes())
    info = probe(path)
    assert (info.width, info.height) == (200, 150)
    shown = read_drawing(path)
    assert shown.shape == grey.shape
    assert np.mean(np.abs(shown.astype(int) - grey.astype(int))) < 3


def test_unsupported_and_corrupt(tmp_path: Path, grey: np.ndarray) -> None:
    Image.fromarray(grey).save(tmp_path / "p.gif")
    with pytest.raises(InputError, match="GIF images are not supported"):
        probe(tmp_path / "p.gif")
    with pytest.raises(InputError, match="directory"):
        probe(tmp_path)
    data = (tmp_path / "plan.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="corrupt or truncated"):
        read_drawing(tmp_path / "cut.png")


def test_truncated_jpeg_is_refused_and_quiet(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    # libjpeg decodes a cut JPEG (the missing rows grey) and only says so on the console: it must be refused.
    noisy = (np.random.default_rng(3).random((300, 300)) * 255).astype(np.uint8)
    assert cv2.imwrite(str(tmp_path / "whole.jpg"), noisy)
    data = (tmp_path / "whole.jpg").read_bytes()
    (tmp_path / "cut.jpg").write_bytes(data[: len(data) // 2])
    assert read_drawing(tmp_path / "whole.jpg").shape == (300, 300)
    with pytest.raises(InputError, match=r"truncated or corrupt.*Premature end of JPEG"):
        read_drawing(tmp_path / "cut.jpg")
    out, err = capfd.readouterr()
    assert "JPEG" not in out + err  # the decoder's own line is in the error, not on the terminal


def test_a_20000_px_square_drawing_builds(tmp_path: Path) -> None:
    side = 20_000
    img = np.full((side, side), 255, dtype=np.uint8)
    img[1000:1020, 1000:19000] = 0  # a 18,000 px wall, 20 px thick
    img[1020:19000, 18980:19000] = 0
    path = tmp_path / "huge.png"
    assert cv2.imwrite(str(path), img, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    del img
    res = build_map(path, metres_per_pixel=0.005, gap_m=0.5, height_m=1.0)
    xy = res.wall_points_xy
    north = xy[(xy[:, 1] > 90) & (xy[:, 0] < 94)]
    assert np.abs(north[:, 1] - (side - 1010) * 0.005).max() < 0.06  # the north wall at y = 94.95 m
    assert xy[:, 0].min() == pytest.approx(1000 * 0.005 + 0.25, abs=0.3)
    assert len(xy) == pytest.approx((18000 + 17980) * 0.005 / 0.5, rel=0.1)


def test_beyond_opencvs_pixel_limit_is_one_line(tmp_path: Path) -> None:
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    # A PNG header of 40,000 x 30,000 px (1.2e9 pixels) and no pixels: refused from the header, before decoding.
    header = struct.pack(">IIBBBBB", 40_000, 30_000, 8, 0, 0, 0, 0)
    (tmp_path / "huge.png").write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IEND", b""))
    with pytest.raises(InputError, match=r"at most 1,073,741,824 pixels \(OpenCV's limit\), got 40000 x 30000"):
        read_drawing(tmp_path / "huge.png")


def test_png_orientation_is_read_without_decoding_the_pixels(tmp_path: Path, grey: np.ndarray,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    from PIL import PngImagePlugin

    exif = Image.Exif()
    exif[0x0112] = 6  # shown turned a quarter clockwise
    Image.fromarray(np.ascontiguousarray(np.rot90(grey, 1))).save(tmp_path / "rot.png", exif=exif.tobytes())
    shown = read_drawing(tmp_path / "rot.png")
    np.testing.assert_array_equal(shown, grey)

    def no_decoding(self: object) -> None:
        raise AssertionError("probe decoded the pixels")

    monkeypatch.setattr(PngImagePlugin.PngImageFile, "load", no_decoding)
    info = probe(tmp_path / "rot.png")  # an A0 PNG took 0.8 s to probe when Pillow decoded it for its EXIF
    assert (info.width, info.height, info.orientation) == (200, 150, 6)


def test_partial_alpha_is_composited_over_white_paper(tmp_path: Path) -> None:
    # Every grey level at every alpha: round(c a / 255 + 255 - a), for RGBA and for grey + alpha PNGs.
    c = np.repeat(np.arange(256, dtype=np.uint8), 256).reshape(256, 256)
    a = np.tile(np.arange(256, dtype=np.uint8), 256).reshape(256, 256)
    want = np.round(c * (a / 255.0) + 255.0 - a).astype(np.uint8)
    cv2.imwrite(str(tmp_path / "rgba.png"), np.dstack([c, c, c, a]))
    Image.fromarray(np.dstack([c, a]), mode="LA").save(tmp_path / "la.png")
    np.testing.assert_array_equal(read_drawing(tmp_path / "rgba.png"), want)
    np.testing.assert_array_equal(read_drawing(tmp_path / "la.png"), want)
    colour = read_drawing(tmp_path / "rgba.png", colour=True)
    np.testing.assert_array_equal(colour, np.dstack([want, want, want]))
