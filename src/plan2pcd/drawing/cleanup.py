"""Drawing cleanup: from an image array to a mask of wall ink.

Pure functions over numpy arrays: ``(H, W)`` uint8 grey images or ``(H, W, 3)`` uint8 BGR images in,
``(H, W)`` uint8 masks (1 = wall ink, 0 = free) out. Nothing here opens a file.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import partial

import cv2
import numba
import numpy as np
import numpy.typing as npt

from plan2pcd.drawing.scanned import flatten_light
from plan2pcd.errors import DrawingError, OccupancyGridImageError, ParameterError
from plan2pcd.modes import Binarization, WallMode
from plan2pcd.recipe.model import Preprocess

Mask = npt.NDArray[np.uint8]
Rect = tuple[int, int, int, int]
__all__ = [
    "Binarization",
    "WallMode",
    "binarize",
    "check_wall_fraction",
    "clear_regions",
    "colour_edges",
    "flat_tint_share",
    "outline",
    "remove_small_components",
    "remove_thin_strokes",
    "select_colour",
    "to_grey",
    "wall_mask",
]


def to_grey(image: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    """A BGR or grey uint8 image as a grey ``(H, W)`` uint8 image."""
    if image.ndim == 2:
        return image
    return np.asarray(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), dtype=np.uint8)


def page_backed(like: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    """An uninitialized array shaped as ``like``, for an OpenCV function to write into (``dst=``).

    numpy asks the kernel for huge pages for large arrays (OpenCV's own allocations are mapped 4 kB at a time):
    on an A0 sheet's 140 million pixels a new OpenCV array took longer to map into memory than to fill. While
    ``build_map`` runs, both come from the heap instead (:mod:`plan2pcd.pipeline.heap`), where this matters less."""
    return np.empty_like(like, dtype=np.uint8)


def binarize(
    grey: npt.NDArray[np.uint8],
    method: Binarization = Binarization.OTSU,
    *,
    threshold: int | None = None,
    block_size_px: int = 51,
    adaptive_offset: float = 10.0,
    invert: bool = False,
) -> Mask:
    """Ink mask of a grey image: dark pixels are ink (light ones with ``invert``).

    ``FIXED`` takes pixels darker than ``threshold`` (0-255); ``OTSU`` picks that threshold from the histogram;
    ``ADAPTIVE`` compares each pixel with the Gaussian-weighted mean of its ``block_size_px`` neighbourhood
    minus ``adaptive_offset``, for photos with uneven light.
    """
    if grey.ndim != 2 or grey.dtype != np.uint8:
        raise ParameterError(f"binarize expects a (H, W) uint8 image, got shape {grey.shape} {grey.dtype}")
    polarity = cv2.THRESH_BINARY if invert else cv2.THRESH_BINARY_INV
    if method is Binarization.FIXED:
        if threshold is None or not 0 <= threshold <= 255:
            raise ParameterError(f"fixed binarization needs a threshold from 0 to 255, got {threshold}")
        # THRESH_BINARY_INV marks grey <= threshold; "darker than threshold" means grey < threshold.
        level = threshold - 1 if not invert else threshold
        _, mask = cv2.threshold(grey, level, 1, polarity, dst=page_backed(grey))
    elif method is Binarization.OTSU:
        if int(grey.min()) == int(grey.max()):
            _raise_uniform(grey)
        if not invert:
            _refuse_occupancy_grid(grey)
        _, mask = cv2.threshold(grey, 0, 1, polarity | cv2.THRESH_OTSU, dst=page_backed(grey))
    elif method is Binarization.ADAPTIVE:
        if block_size_px < 3 or block_size_px % 2 == 0:
            raise ParameterError(f"adaptive block size must be an odd number of pixels >= 3, got {block_size_px}")
        adaptive_polarity = cv2.THRESH_BINARY if invert else cv2.THRESH_BINARY_INV
        mask = cv2.adaptiveThreshold(
            grey, 1, cv2.ADAPTIVE_THRESH_GAUSSIAN_C, adaptive_polarity, block_size_px, adaptive_offset
        )
    else:  # pragma: no cover - exhaustive over the enum
        raise ParameterError(f"unknown binarization {method!r}")
    return np.asarray(mask, dtype=np.uint8)


def colour_edges(image: npt.NDArray[np.uint8], step: int) -> Mask:
    """Ink where the colour changes: of two neighbouring pixels (side by side, or one above the other) whose
    colours differ by more than ``step`` (0-255) on any channel, the darker (by grey level; the left or upper one
    when equally dark) is ink. So a line one pixel wide is its own pixels, a wider one its two edges, and the
    border between two zones of a colour-coded plan (drawn as a change of fill colour, or as a light line that no
    grey threshold takes) the edge of the darker zone. ``image``: ``(H, W, 3)`` BGR or ``(H, W)`` grey uint8."""
    if image.dtype != np.uint8 or image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] != 3):
        raise ParameterError(f"colour edges expect a (H, W) or (H, W, 3) uint8 image, got {image.shape} {image.dtype}")
    if not 1 <= step <= 255:
        raise ParameterError(f"the edge step must be 1 to 255 grey levels, got {step}")
    grey = to_grey(image)
    mask = np.zeros(grey.shape, dtype=np.uint8)
    _mark_edges(image if image.ndim == 3 else image[:, :, None], grey, step, mask)
    return mask


@numba.njit(cache=True, nogil=True)
def _mark_edges(image: npt.NDArray[np.uint8], grey: npt.NDArray[np.uint8], step: int, out: Mask) -> None:
    """:func:`colour_edges` in one pass over the sheet: OpenCV's absdiff, channel maximum and comparisons, one
    array each, took 6.9 s and 2 GB on an A0 sheet's 140 million colour pixels."""
    h, w, channels = image.shape
    for y in range(h):
        for x in range(w):
            for dy, dx in ((0, 1), (1, 0)):  # the right neighbour, the lower one
                y2, x2 = y + dy, x + dx
                if y2 >= h or x2 >= w:
                    continue
                largest = 0
                for k in range(channels):  # signed: numba's int() of a uint8 stays unsigned
                    d = int(abs(np.int32(image[y, x, k]) - np.int32(image[y2, x2, k])))
                    if d > largest:
                        largest = d
                if largest > step:
                    if grey[y, x] <= grey[y2, x2]:
                        out[y, x] = 1
                    else:
                        out[y2, x2] = 1


def _refuse_occupancy_grid(grey: npt.NDArray[np.uint8]) -> None:
    """An :class:`OccupancyGridImageError` for an image that looks like a ROS occupancy grid (map_saver's PGM:
    occupied 0, unknown 205, free 254): Otsu's threshold falls between the unknown grey and the free white, so the
    unknown space would become wall. Judged on every fourth row and column. Measured: the real drawings of
    docs/drawings.md have at most 5.5 % of their pixels at 200-210, the occupancy grids of ../shared/data 17 to
    60 %."""
    sample = np.ascontiguousarray(grey[::4, ::4])
    hist = cv2.calcHist([sample], [0], None, [256], [0, 256]).ravel() / sample.size
    unknown, free = float(hist[200:211].sum()), float(hist[250:].sum())
    if unknown >= 0.10 and free >= 0.20:
        raise OccupancyGridImageError(
            f"the drawing looks like a ROS occupancy grid ({unknown:.0%} of its pixels are the unknown grey of 200 "
            f"to 210, {free:.0%} free white): Otsu's threshold would take the unknown space for walls; expected "
            "dark ink on light paper. Build it from its map.yaml, or give --threshold 100 (pixels darker than 100 "
            "are walls)"
        )


def _raise_uniform(grey: npt.NDArray[np.uint8]) -> None:
    level = int(grey.flat[0])
    what = "all black" if level < 128 else "all white" if level > 127 else "uniform"
    raise DrawingError(
        f"the drawing is {what} (every pixel has grey level {level}): expected dark wall ink on light paper"
    )


def select_colour(image_bgr: npt.NDArray[np.uint8], rgb: tuple[int, int, int], tolerance: float) -> Mask:
    """Pixels whose colour lies within ``tolerance`` (Euclidean distance in RGB, 0-442) of ``rgb``."""
    if image_bgr.ndim != 3 or image_bgr.shape[2] != 3:
        raise ParameterError(f"wall colour selection needs a colour image, got shape {image_bgr.shape}")
    if tolerance < 0:
        raise ParameterError(f"colour tolerance must be >= 0, got {tolerance}")
    target = np.array([rgb[2], rgb[1], rgb[0]], dtype=np.float32)
    mask = np.zeros(image_bgr.shape[:2], dtype=np.uint8)
    limit = np.float32(tolerance) ** 2
    # Row blocks keep the float copy small on very large drawings.
    step = max(1, (1 << 24) // max(1, image_bgr.shape[1] * 3))
    for r0 in range(0, image_bgr.shape[0], step):
        block = image_bgr[r0 : r0 + step].astype(np.float32) - target
        mask[r0 : r0 + step] = np.einsum("ijk,ijk->ij", block, block) <= limit
    return mask


def remove_small_components(mask: Mask, min_area_px: int) -> Mask:
    """Drop 8-connected ink components of fewer than ``min_area_px`` pixels (text, symbols)."""
    if min_area_px <= 1:
        return mask
    _, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8, ltype=cv2.CV_32S)
    keep = stats[:, cv2.CC_STAT_AREA] >= min_area_px
    keep[0] = False
    if keep[1:].all():
        return mask
    return np.asarray(keep[labels], dtype=np.uint8)


def remove_thin_strokes(mask: Mask, min_thickness_px: int, *, in_place: bool = False) -> Mask:
    """Morphological opening: ink thinner than ``min_thickness_px`` (dimension lines, hatching) goes.

    ``in_place`` writes the opened ink over ``mask`` (for a caller that no longer needs it)."""
    if min_thickness_px <= 1:
        return mask
    k = min_thickness_px
    kernel = np.ones((k, k), dtype=np.uint8)
    # An opening by a k x k square. The dilation uses the mirrored anchor of the erosion, so that even k do not
    # shift the ink by a pixel (as cv2.morphologyEx does with an even kernel).
    a = (k - 1) // 2
    eroded = cv2.erode(mask, kernel, dst=page_backed(mask), anchor=(a, a), borderType=cv2.BORDER_REPLICATE)
    b = k - 1 - a
    # Into another array where the caller allows it: a filter of OpenCV's run on several threads copies its input
    # first when it writes over it (on an A0 sheet the dilation took 0.11 to 0.15 s so, 0.04 s into another array).
    cv2.dilate(eroded, kernel, dst=mask if in_place else eroded, anchor=(b, b), borderType=cv2.BORDER_CONSTANT,
               borderValue=0)  # fmt: skip
    return mask if in_place else np.asarray(eroded, dtype=np.uint8)


def clear_regions(mask: Mask, regions: Sequence[Rect], offset: tuple[int, int] = (0, 0)) -> Mask:
    """Set to free space every rectangle ``(x0, y0, x1, y1)`` (pixels, end exclusive, in the frame of the
    full drawing; ``offset`` is where ``mask`` starts in that frame)."""
    if not regions:
        return mask
    out = mask.copy()
    ox, oy = offset
    h, w = mask.shape
    for x0, y0, x1, y1 in regions:
        c0, c1 = max(0, x0 - ox), min(w, x1 - ox)
        r0, r1 = max(0, y0 - oy), min(h, y1 - oy)
        if c1 > c0 and r1 > r0:
            out[r0:r1, c0:c1] = 0
    return out


def outline(mask: Mask) -> Mask:
    """Ink pixels with a 4-connected neighbour in free space: the boundary between wall and free space.

    Pixels at the edge of the image count as boundary only where free space touches them, so a wall cut by
    the image edge keeps no false face there.
    """
    kernel = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    eroded = cv2.erode(mask, kernel, dst=page_backed(mask), borderType=cv2.BORDER_REPLICATE)
    # the eroded ink lies inside the ink: what the erosion took off is the boundary (OpenCV's arithmetic, one
    # pass over an A0 sheet's 140 million pixels, into the erosion's array, where numpy's mask & (1 - eroded)
    # made two temporaries)
    cv2.subtract(mask, eroded, dst=eroded)
    return np.asarray(eroded, dtype=np.uint8)


def flat_tint_share(grey: npt.NDArray[np.uint8]) -> float:
    """The share of a sheet in flat tints: pixels lighter than ink and darker than paper (grey 150 to 245) whose
    3 x 3 neighbourhood holds one grey (within 2), judged on every fourth row and column. A plan of coloured zones
    is mostly tint (the airport terminal of ../shared/data: 0.45); of its 19 other real plans, drawn in ink, one
    whose rooms are tinted cream has 0.09, the others 0.04 or less."""
    sample = np.ascontiguousarray(grey[::4, ::4])
    kernel = np.ones((3, 3), np.uint8)
    spread = cv2.subtract(cv2.dilate(sample, kernel), cv2.erode(sample, kernel))
    tint = (sample >= 150) & (sample <= 245) & (spread <= 2)
    return float(tint.mean())


def check_wall_fraction(mask: Mask, max_fraction: float = 0.9) -> int:
    """Number of ink pixels; a :class:`DrawingError` when there are none or nearly every pixel is ink."""
    count = int(cv2.countNonZero(mask))
    if count == 0:
        raise DrawingError(
            "no wall pixels found in the drawing: expected dark wall ink on light paper "
            "(check the threshold, --invert, --wall-color, --ignore and --crop)"
        )
    fraction = count / mask.size
    if fraction > max_fraction:
        raise DrawingError(
            f"{fraction:.0%} of the drawing was taken as wall: expected dark walls on light paper "
            "(is the image inverted? try --invert or a fixed --threshold)"
        )
    return count


def wall_mask(image: npt.NDArray[np.uint8], pre: Preprocess, offset: tuple[int, int] = (0, 0),
              extra_ink: npt.NDArray[np.bool_] | None = None) -> Mask:  # fmt: skip
    """The wall-ink mask of a (cropped) drawing by a recipe's preprocessing section; ``extra_ink`` (the pixels
    of a class colour) is ink too, however light, before the filters.

    A :class:`DrawingError` when no ink is left; when a filter removed the last of it, the message names that
    filter and what it had left to remove.
    """
    if pre.wall_color is not None:
        mask = select_colour(image, pre.wall_color, pre.color_tolerance)
        found = "ink of the wall colour"
    elif pre.binarization is Binarization.EDGES:
        mask = colour_edges(image, pre.edge_step)
        found = "colour edges"
        if not cv2.countNonZero(mask):
            raise DrawingError(f"the drawing has no colour edges (no neighbouring pixels differ by more than "
                               f"--edge-step {pre.edge_step}): expected lines or zones of another colour than the "
                               "paper; lower the step")  # fmt: skip
    else:
        grey = to_grey(image)
        if pre.scanned:  # the paper's light evened out first: a window wider than any filled wall (2 % of the sheet)
            grey = flatten_light(grey, max(51, round(0.02 * max(grey.shape))) | 1)
        mask = binarize(
            grey,
            Binarization(pre.binarization),
            threshold=pre.threshold,
            block_size_px=pre.block_size_px,
            adaptive_offset=pre.adaptive_offset,
            invert=pre.invert,
        )
        found = "ink"
    if extra_ink is not None:
        mask = np.asarray(mask | extra_ink, dtype=np.uint8)
    # the filters the recipe asks for (each a pass over the sheet), the ink counted once between two of them; the
    # mask is this function's own, so the opening writes over it
    steps: list[tuple[str, Callable[[Mask], Mask]]] = []
    if pre.ignore:
        steps.append(("--ignore", lambda m: clear_regions(m, pre.ignore, offset)))
    if pre.min_thickness_px > 1:
        opening = partial(remove_thin_strokes, min_thickness_px=pre.min_thickness_px, in_place=True)
        steps.append((f"--min-thickness {pre.min_thickness_px}", opening))
    if pre.min_area_px > 1:
        steps.append((f"--min-area {pre.min_area_px}", lambda m: remove_small_components(m, pre.min_area_px)))
    before = int(cv2.countNonZero(mask)) if steps else 0
    for name, step in steps:
        mask = step(mask)
        after = int(cv2.countNonZero(mask))
        if before and not after:
            raise DrawingError(
                f"{name} removed every wall pixel ({before:,} px of {found} before it): "
                "expected some ink to remain; lower the value or drop the option"
            )
        before = after
    return mask
