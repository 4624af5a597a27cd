"""The named modes of a build. A light module, so the command line can show them without loading OpenCV."""

from __future__ import annotations

from enum import Enum


class Binarization(str, Enum):
    """How grey levels become ink or paper."""

    OTSU = "otsu"
    FIXED = "fixed"
    ADAPTIVE = "adaptive"


class WallMode(str, Enum):
    """Which wall pixels become map points."""

    FILL = "fill"  # every pixel of wall ink (the paper's method)
    OUTLINE = "outline"  # only the ink pixels that touch free space: the surfaces a LiDAR sees
    SURVEY = "survey"  # what a LiDAR sees: scans cast from a grid of poses in the drawing's extruded model


class PcdEncoding(str, Enum):
    """The PCD ``DATA`` line."""

    ASCII = "ascii"
    BINARY = "binary"
    BINARY_COMPRESSED = "binary_compressed"


class NeighborSearch(str, Enum):
    """Which map voxels an NDT scan point is scored against."""

    KDTREE = "kdtree"  # voxels whose centroid lies within `resolution` of the point (PCL's radius search)
    DIRECT7 = "direct7"  # the point's voxel and its 6 face neighbours (ndt_omp DIRECT7)
    DIRECT1 = "direct1"  # the point's voxel only (ndt_omp DIRECT1)
