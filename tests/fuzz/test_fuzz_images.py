"""Fuzz target: the drawing reader (``plan2pcd.io.images.probe`` and ``read_drawing``).

Valid images are encoded with ``cv2.imencode`` (PNG, JPEG, TIFF, BMP; grey, colour, colour with alpha, 16-bit)
or, for the modes OpenCV does not write, with Pillow (a palette with a transparent entry, grey with alpha);
PNG and JPEG files may carry an EXIF orientation (an eXIf chunk or an APP1 segment). The bytes are then
mutated: flips, sets, truncation, insertion (chunk and marker names among others), deletion, duplication, and
32-bit numbers written over any four bytes (widths and heights of every size). Property: ``read_drawing``
returns a uint8 array of the size ``probe`` reports (grey or BGR as asked; an unmutated lossless file gives
back its pixels, turned by its orientation) or raises a ``Plan2PcdError``; nothing else.
"""

from __future__ import annotations

import io
import zlib
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from PIL import Image

from plan2pcd.io.images import probe, read_drawing
from tests.fuzz.common import attempt, mutate_bytes, wrong

READER = "images"
# Pillow warns of the broken TIFF and EXIF blocks that mutation makes; the reader's answer is what is checked.
pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")
EXTENSIONS = {"png": ".png", "jpg": ".jpg", "tiff": ".tiff", "bmp": ".bmp"}
IMAGE_TOKENS = (b"IHDR", b"IDAT", b"IEND", b"eXIf", b"PLTE", b"tRNS", b"\xff\xd8", b"\xff\xd9", b"\xff\xc0",
                b"\xff\xe1", b"\xff\xda", b"II*\x00", b"MM\x00*", b"BM", b"Exif\x00\x00")  # fmt: skip
# Pillow's transpose of each EXIF orientation: the oracle the reader's own turning is checked against.
TRANSPOSE = {2: Image.Transpose.FLIP_LEFT_RIGHT, 3: Image.Transpose.ROTATE_180, 4: Image.Transpose.FLIP_TOP_BOTTOM,
             5: Image.Transpose.TRANSPOSE, 6: Image.Transpose.ROTATE_270, 7: Image.Transpose.TRANSVERSE,
             8: Image.Transpose.ROTATE_90}  # fmt: skip

Case = tuple[bytes, str, npt.NDArray[np.uint8] | None, bool, bool]  # bytes, format, grey pixels, colour, unmutated


def _exif(orientation: int) -> bytes:
    exif = Image.Exif()
    exif[0x0112] = orientation
    return exif.tobytes()  # b"Exif\0\0" and a TIFF block


def with_orientation(raw: bytes, fmt: str, orientation: int) -> bytes:
    """A PNG with an eXIf chunk after IHDR, or a JPEG with an APP1 Exif segment after SOI."""
    exif = _exif(orientation)
    if fmt == "png":
        body = exif[6:]
        chunk = len(body).to_bytes(4, "big") + b"eXIf" + body + zlib.crc32(b"eXIf" + body).to_bytes(4, "big")
        return raw[:33] + chunk + raw[33:]  # signature (8) and IHDR (25) first
    return raw[:2] + b"\xff\xe1" + (len(exif) + 2).to_bytes(2, "big") + exif + raw[2:]


def _turned(grey: npt.NDArray[np.uint8], orientation: int) -> npt.NDArray[np.uint8]:
    im = Image.fromarray(grey)
    return np.asarray(im.transpose(TRANSPOSE[orientation]) if orientation in TRANSPOSE else im)


@st.composite
def valid_image(draw: st.DrawFn) -> tuple[bytes, str, npt.NDArray[np.uint8] | None, bool]:
    """An image file, its format, the grey pixels it must read as (``None`` where lossy or not computed
    here), and whether it is read as colour."""
    fmt = draw(st.sampled_from(sorted(EXTENSIONS)))
    kinds = ["grey", "bgr"] + (["bgra", "grey16"] if fmt in ("png", "tiff") else []) + (["P", "LA"] * (fmt == "png"))
    kind = draw(st.sampled_from(kinds))
    h, w = draw(st.integers(1, 24)), draw(st.integers(1, 24))
    grey = draw(arrays(np.uint8, (h, w), elements=st.sampled_from((0, 255, 128, 7))))
    expected: npt.NDArray[np.uint8] | None = grey
    if kind == "grey":
        ok, buf = cv2.imencode(EXTENSIONS[fmt], grey)
    elif kind == "grey16":
        ok, buf = cv2.imencode(EXTENSIONS[fmt], grey.astype(np.uint16) * 257)
    elif kind == "bgr":
        bgr = np.dstack([grey, grey, grey])  # grey in colour: its grey conversion is itself
        ok, buf = cv2.imencode(EXTENSIONS[fmt], bgr)
    elif kind == "bgra":
        alpha = draw(arrays(np.uint8, (h, w), elements=st.sampled_from((0, 255))))
        ok, buf = cv2.imencode(EXTENSIONS[fmt], np.dstack([grey, grey, grey, alpha]))
        expected = np.where(alpha == 0, 255, grey).astype(np.uint8)  # transparent is paper
    else:  # palette with a transparent entry, or grey with alpha: Pillow writes them
        alpha = np.full_like(grey, 255)
        im = Image.fromarray(grey).convert("P") if kind == "P" else Image.fromarray(np.dstack([grey, alpha]))
        out = io.BytesIO()
        im.save(out, format="PNG", **({"transparency": 0} if kind == "P" else {}))
        ok, buf, expected = True, np.frombuffer(out.getvalue(), dtype=np.uint8), None
    assert ok
    raw = bytes(buf.tobytes())
    if fmt == "jpg":
        expected = None
    if fmt in ("png", "jpg") and draw(st.booleans()):
        orientation = draw(st.integers(1, 8))
        raw = with_orientation(raw, fmt, orientation)
        expected = None if expected is None else _turned(expected, orientation)
    return raw, fmt, expected, draw(st.booleans())


@st.composite
def cases(draw: st.DrawFn) -> Case:
    raw, fmt, expected, colour = draw(valid_image())
    out = draw(mutate_bytes(raw, IMAGE_TOKENS)) if draw(st.integers(0, 3)) else raw
    return out, fmt, expected, colour, out == raw


def run_case(scratch: Path, case: Case) -> None:
    """Write the case's file and check what ``read_drawing`` makes of it."""
    raw, fmt, expected, colour, unmutated = case
    path = scratch / f"case{EXTENSIONS[fmt]}"
    path.write_bytes(raw)
    img = attempt(READER, lambda: read_drawing(path, colour=colour))
    if img is None:
        wrong(READER, not unmutated, f"a valid {fmt} file was refused")
        return
    info = probe(path)
    wrong(READER, img.dtype == np.uint8 and img.flags.c_contiguous, f"an array of {img.dtype}")
    wrong(READER, img.ndim == (3 if colour else 2) and (not colour or img.shape[2] == 3), f"shape {img.shape}")
    wrong(READER, img.shape[:2] == (info.height, info.width), f"{img.shape[:2]} read, probe {info.width}x{info.height}")
    if unmutated and expected is not None:
        grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if colour else img
        wrong(READER, np.array_equal(grey, expected), f"an unmutated {fmt} file read back other pixels")


def _image(fmt: str, array: npt.NDArray[np.uint8]) -> bytes:
    ok, buf = cv2.imencode(EXTENSIONS[fmt], array)
    assert ok
    return bytes(buf.tobytes())


# Regression inputs, each a fault this target found (see docs/reliability.md).
_GREY = (np.arange(6 * 4).reshape(4, 6) % 2 * 255).astype(np.uint8)
_BGRA = np.dstack([_GREY, _GREY, _GREY, np.full_like(_GREY, 255)])
TRUNCATED_RGBA_PNG = _image("png", _BGRA)[:60]  # was OSError "image file is truncated" from Pillow
TURNED_PNG = with_orientation(_image("png", _GREY), "png", 6)  # was refused: "decoded 4 x 6 px, the header says 6 x 4"
TURNED_RGBA_PNG = with_orientation(_image("png", _BGRA), "png", 3)  # was read unturned


@given(case=cases())
@example(case=(TRUNCATED_RGBA_PNG, "png", None, False, False))
@example(case=(TURNED_PNG, "png", _turned(_GREY, 6), False, True))
@example(case=(TURNED_RGBA_PNG, "png", _turned(_GREY, 3), True, True))
def test_read_drawing(scratch: Path, case: Case) -> None:
    run_case(scratch, case)
