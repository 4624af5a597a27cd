"""Ink classes chosen by colour (``--class furniture=#000000``): the ink of a class colour gets that class,
whatever its shape.

Pure functions over numpy arrays: a ``(H, W, 3)`` uint8 BGR image in, an ``(H, W)`` uint8 label image of
:class:`~plan2pcd.modes.InkClass` codes out (0 where no class colour matches).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import cv2
import numpy as np
import numpy.typing as npt

from plan2pcd.drawing.classify import InkClasses
from plan2pcd.errors import InputError, ParameterError
from plan2pcd.modes import InkClass, MapClass
from plan2pcd.recipe.model import hex_colour
from plan2pcd.validation import parse_colour

Labels = npt.NDArray[np.uint8]
Mask = npt.NDArray[np.uint8]
RGB = tuple[int, int, int]


def parse_classes(texts: Sequence[str]) -> dict[MapClass, RGB]:
    """``NAME=#RRGGBB`` (or ``NAME=R,G,B``) options as classes by colour; a :class:`ParameterError` for an unknown
    name, and for a class given twice (naming both colours). Colours given to two classes are refused by the
    recipe (:class:`~plan2pcd.recipe.model.Preprocess`), with the colour tolerance."""
    out: dict[MapClass, RGB] = {}
    names = ", ".join(c.value for c in MapClass)
    for text in texts:
        name, sep, colour = text.partition("=")
        try:
            cls = MapClass(name.strip().lower())
        except ValueError:
            cls = None
        if not sep or cls is None:
            raise ParameterError(f"expected --class NAME=#RRGGBB with NAME one of {names}, got {text!r}")
        rgb = parse_colour(colour)
        if cls in out:
            raise ParameterError(f"class {cls.value} is given twice, as {hex_colour(out[cls])} and {hex_colour(rgb)}: "
                                 "expected one colour per class")  # fmt: skip
        out[cls] = rgb
    return out


def colour_labels(image_bgr: npt.NDArray[np.uint8], classes: Mapping[MapClass, RGB], tolerance: float) -> Labels:
    """The class of every pixel whose colour lies within ``tolerance`` (Euclidean distance in RGB) of a class
    colour; where two class colours are near enough, the nearer one. An :class:`InputError` naming the nearest
    colours of the drawing when a class colour matches no pixel."""
    if image_bgr.ndim != 3 or image_bgr.shape[2] != 3:
        raise ParameterError(f"classes by colour need a colour image, got shape {image_bgr.shape}")
    if tolerance < 0:
        raise ParameterError(f"colour tolerance must be >= 0, got {tolerance}")
    names = list(classes)
    labels = np.zeros(image_bgr.shape[:2], dtype=np.uint8)
    if not names:
        return labels
    targets = np.array([[rgb[2], rgb[1], rgb[0]] for rgb in classes.values()], dtype=np.float32)  # BGR
    codes = np.array([0] + [n.ink_class.code for n in names], dtype=np.uint8)
    limit = np.float32(tolerance) ** 2
    step = max(1, (1 << 22) // max(1, image_bgr.shape[1] * len(names)))  # row blocks: small float copies
    for r0 in range(0, image_bgr.shape[0], step):
        block = image_bgr[r0 : r0 + step].astype(np.float32)
        d2 = np.stack([np.einsum("ijk,ijk->ij", block - t, block - t) for t in targets])
        best = np.argmin(d2, axis=0)
        hit = np.take_along_axis(d2, best[None], axis=0)[0] <= limit
        labels[r0 : r0 + step] = codes[np.where(hit, best + 1, 0)]
    found = np.bincount(labels.ravel(), minlength=256)
    for name, rgb in classes.items():
        if not found[name.ink_class.code]:
            raise InputError(
                f"no pixel of the drawing has the colour of class {name.value} ({hex_colour(rgb)}, within "
                f"tolerance {tolerance:g}); the drawing's colours nearest to it: {nearest_colours(image_bgr, rgb)}"
            )
    return labels


def nearest_colours(image_bgr: npt.NDArray[np.uint8], rgb: RGB, n: int = 3, among: int = 12) -> str:
    """The ``n`` colours nearest to ``rgb`` among the ``among`` most frequent colours of an image besides its
    paper (the most frequent one), with their pixel counts and distances, as text for an error message."""
    packed = (image_bgr[..., 2].astype(np.int32) << 16) | (image_bgr[..., 1].astype(np.int32) << 8) | image_bgr[..., 0]
    counts = np.bincount(packed.ravel(), minlength=1 << 24)
    order = np.argsort(counts)[::-1]
    frequent = [int(c) for c in order[1 : among + 1] if counts[c]]  # the first is the paper
    if not frequent:
        return "none besides the paper"
    colours = [((c >> 16) & 255, (c >> 8) & 255, c & 255) for c in frequent]
    dist = [float(np.linalg.norm(np.subtract(col, rgb))) for col in colours]
    ranked = sorted(zip(dist, colours, frequent, strict=True))[:n]
    return ", ".join(f"{hex_colour(col)} ({int(counts[c]):,} px, {d:.0f} away)" for d, col, c in ranked)


def with_colour_classes(shape: InkClasses, colours: Labels) -> InkClasses:
    """Shape classes with the pixels of a class colour set to that class, and the counts made again."""
    labels = shape.labels.copy()
    of_colour = colours > 0
    labels[of_colour] = colours[of_colour]
    return InkClasses(labels, class_counts(labels), shape.paired_fill_px, shape.work_px)


def all_ink_classes(ink: Mask, colours: Labels) -> InkClasses:
    """``--ink all`` with classes by colour: the ink of a class colour is of that class, every other pixel of
    ink is wall."""
    labels = np.where(ink > 0, np.uint8(InkClass.WALL.code), np.uint8(0)).astype(np.uint8)
    of_colour = colours > 0
    labels[of_colour] = colours[of_colour]
    return InkClasses(labels, class_counts(labels), 0, 1)


def class_counts(labels: Labels) -> dict[InkClass, int]:
    """Pixels of each class present in a label image."""
    hist = cv2.calcHist([labels], [0], None, [256], [0, 256]).ravel()
    return {c: int(hist[c.code]) for c in InkClass if hist[c.code]}
