"""Reading drawings: PNG, JPEG (EXIF orientation applied), TIFF, BMP, PGM/PPM; colour or grey; 8 or 16 bit."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt
import psutil
from PIL import Image, UnidentifiedImageError

from plan2pcd.errors import InputError
from plan2pcd.io.console import native_output

SUPPORTED_FORMATS = {"PNG": "PNG", "JPEG": "JPEG", "MPO": "JPEG", "TIFF": "TIFF", "BMP": "BMP", "PPM": "PGM/PPM"}
EXIF_ORIENTATION = 0x0112
# Bytes of working memory a build needs per pixel of the drawing: the decoded image (up to 3 bytes), the mask
# and one temporary of the same size, with headroom for the decoder.
BYTES_PER_PIXEL_GREY = 4
BYTES_PER_PIXEL_COLOUR = 12


@dataclass(frozen=True)
class DrawingInfo:
    """What the file's header says: format, size in pixels (width, height, as shown: EXIF orientation
    applied), mode."""

    path: Path
    format: str
    width: int
    height: int
    mode: str
    orientation: int = 1  # EXIF orientation (1-8), applied by read_drawing


def probe(path: Path) -> DrawingInfo:
    """Check that ``path`` is a readable drawing of a supported format, without decoding its pixels."""
    if not path.exists():
        raise InputError(f"drawing not found: {path}")
    if not path.is_file():
        raise InputError(f"expected a drawing file, got a directory: {path}")
    Image.MAX_IMAGE_PIXELS = None  # the memory check below replaces Pillow's fixed decompression-bomb limit
    try:
        with Image.open(path) as im:
            fmt, (w, h), mode = im.format or "?", im.size, im.mode
            orientation = _orientation(im) if fmt in SUPPORTED_FORMATS else 1
    except UnidentifiedImageError:
        raise InputError(f"{path}: not an image of a supported format (expected PNG, JPEG, TIFF, BMP or PGM)") from None
    except Exception as exc:  # Pillow's plugins raise several kinds (OSError, SyntaxError, struct.error ...)
        raise InputError(f"{path}: cannot read the image: {_first_line(exc)}") from None
    if fmt not in SUPPORTED_FORMATS:
        raise InputError(f"{path}: {fmt} images are not supported (expected PNG, JPEG, TIFF, BMP or PGM)")
    if orientation in (5, 6, 7, 8):  # the image is shown turned by a quarter: width and height swap
        w, h = h, w
    return DrawingInfo(path, SUPPORTED_FORMATS[fmt], int(w), int(h), mode, orientation)


def _orientation(im: Image.Image) -> int:
    """The EXIF orientation (1-8); 1 when there is none, or when the EXIF block is unreadable or holds a value
    outside the eight, as image viewers take it."""
    try:
        if im.format == "PNG":
            # Pillow's PNG getexif() decodes every pixel first (an eXIf chunk may follow the image data): 0.8 s
            # on an A0 sheet. The chunk is read here only where writers put it, before the image data.
            exif = Image.Exif()
            raw = im.info.get("exif")
            if raw:
                exif.load(raw)
        else:
            exif = im.getexif()
        value = exif.get(EXIF_ORIENTATION, 1)
    except Exception:  # a corrupt EXIF block (Pillow raises several kinds) does not make the pixels unreadable
        return 1
    return value if isinstance(value, int) and 1 <= value <= 8 else 1


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


MAX_PIXELS = 1 << 30  # OpenCV's decoders refuse larger images (CV_IO_MAX_IMAGE_PIXELS)


def check_memory(info: DrawingInfo, colour: bool) -> None:
    """Refuse a drawing OpenCV cannot decode (more than ``MAX_PIXELS``), or whose build would need more memory
    than the machine has available."""
    if info.width * info.height > MAX_PIXELS:
        raise InputError(
            f"{info.path}: expected a drawing of at most {MAX_PIXELS:,} pixels (OpenCV's limit), got "
            f"{info.width} x {info.height} = {info.width * info.height:,} (crop it, or scan it at a lower dpi)"
        )
    per_px = BYTES_PER_PIXEL_COLOUR if colour else BYTES_PER_PIXEL_GREY
    need = info.width * info.height * per_px
    available = psutil.virtual_memory().available
    if need > available:
        raise InputError(
            f"{info.path}: a {info.width} x {info.height} px drawing needs about {need / 2**30:.1f} GiB to build, "
            f"but only {available / 2**30:.1f} GiB of memory is available (crop it, or scan it at a lower dpi)"
        )


def read_drawing(path: Path, colour: bool = False) -> npt.NDArray[np.uint8]:
    """The drawing as an ``(H, W)`` grey or ``(H, W, 3)`` BGR uint8 array, EXIF orientation applied.

    Transparent pixels count as white paper. 16-bit images are reduced to 8 bits.
    """
    info = probe(path)
    check_memory(info, colour)
    has_alpha = info.mode in ("RGBA", "LA", "PA") or (info.mode == "P" and _palette_has_alpha(path))
    img: npt.NDArray[np.uint8] | None
    # Decoded as stored (OpenCV turns some formats by their EXIF orientation, but not with IMREAD_UNCHANGED),
    # then turned here by the orientation probe read: one orientation for every format and mode.
    if has_alpha:
        img = _read_with_alpha(path, colour)
    else:
        flags = (cv2.IMREAD_COLOR if colour else cv2.IMREAD_GRAYSCALE) | cv2.IMREAD_IGNORE_ORIENTATION
        img = _imread(path, flags)
    if img is None or img.size == 0:
        raise InputError(f"{path}: the {info.format} file is corrupt or truncated: its pixels could not be decoded")
    img = _oriented(img, info.orientation)
    if (info.width, info.height) != (img.shape[1], img.shape[0]):
        raise InputError(
            f"{path}: decoded {img.shape[1]} x {img.shape[0]} px, the header says {info.width} x {info.height}"
        )
    return np.ascontiguousarray(img, dtype=np.uint8)


# What libjpeg and libpng print when they decode a damaged file and go on (returning made-up pixels).
_DAMAGED = ("Premature end of JPEG", "Corrupt JPEG data", "JPEG datastream contains no image", "IDAT: CRC error",
            "Read Error", "Not enough image data")  # fmt: skip


def _imread(path: Path, flags: int) -> npt.NDArray[np.uint8] | None:
    """OpenCV's decoding, or ``None`` where it fails: it returns ``None`` for most broken files, and raises
    ``cv2.error`` for some (a header whose size is past its limits)."""
    with native_output() as printed:  # libjpeg, libpng and OpenCV print their warnings on the console
        try:
            img = cv2.imread(str(path), flags)
        except cv2.error:
            img = None
    damage = [line for line in printed.lines() if any(m in line for m in _DAMAGED)]
    if damage and img is not None:  # libjpeg fills what is missing with grey and only says so on the console
        raise InputError(f"{path}: the image is truncated or corrupt: the decoder says {damage[0]!r}")
    return None if img is None else np.asarray(img)


def _oriented(img: npt.NDArray[np.uint8], orientation: int) -> npt.NDArray[np.uint8]:
    """The pixels as shown under an EXIF orientation (2-8 mirror or turn; 1 keeps them)."""
    if orientation in (5, 6, 7, 8):
        img = img.swapaxes(0, 1)  # 5: the transpose; 6, 7, 8 are it mirrored
    if orientation in (2, 3, 6, 7):
        img = img[:, ::-1]
    if orientation in (3, 4, 7, 8):
        img = img[::-1]
    return img


def _palette_has_alpha(path: Path) -> bool:
    with Image.open(path) as im:
        return "transparency" in im.info


def _read_with_alpha(path: Path, colour: bool) -> npt.NDArray[np.uint8] | None:
    img = _imread(path, cv2.IMREAD_UNCHANGED)
    if img is None:
        try:
            with Image.open(path) as im:
                img = cv2.cvtColor(np.asarray(im.convert("RGBA")), cv2.COLOR_RGBA2BGRA)
        except Exception:  # truncated or corrupt pixels (Pillow raises OSError, ValueError ...): said by the caller
            return None
    if img.dtype != np.uint8:
        img = (img / 257).astype(np.uint8)
    if img.ndim == 2:
        return np.asarray(img if not colour else cv2.cvtColor(img, cv2.COLOR_GRAY2BGR), dtype=np.uint8)
    if img.shape[2] == 2:  # grey + alpha
        out = _over_white(np.ascontiguousarray(img[..., 0]), np.ascontiguousarray(img[..., 1]))
        return np.asarray(out if not colour else cv2.cvtColor(out, cv2.COLOR_GRAY2BGR), dtype=np.uint8)
    if img.shape[2] == 4:
        alpha = np.ascontiguousarray(img[..., 3])
        out = cv2.merge([_over_white(np.ascontiguousarray(img[..., k]), alpha) for k in range(3)])
    else:
        out = img[..., :3]
    return np.asarray(out if colour else cv2.cvtColor(out, cv2.COLOR_BGR2GRAY), dtype=np.uint8)


def _over_white(channel: npt.NDArray[np.uint8], alpha: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    """A channel composited over white paper: ``round(c a / 255) + 255 - a``, in OpenCV's 8-bit arithmetic (the
    same values as in floating point: ``c a / 255`` is never halfway between two integers), several times faster
    than numpy's float on a large sheet."""
    blended = cv2.multiply(channel, alpha, scale=1.0 / 255.0)
    return np.asarray(cv2.add(blended, cv2.subtract(np.full_like(alpha, 255), alpha)), dtype=np.uint8)


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes, as hex."""
    h = hashlib.sha256()
    try:
        with Path(path).open("rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    except OSError as exc:  # missing, a folder, unreadable: one line, not a crash
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    return h.hexdigest()
