"""Exceptions raised by plan2pcd.

Every error the library raises on bad input derives from :class:`Plan2PcdError`; its message is one line that
says what was expected and what came. The command line prints that line and exits with status 1.
"""

from __future__ import annotations


class Plan2PcdError(Exception):
    """Base class of every error plan2pcd raises on bad input or an impossible request."""


class InputError(Plan2PcdError):
    """An input file is missing, unreadable, of an unsupported format or has unusable content."""


class ParameterError(Plan2PcdError, ValueError):
    """A parameter is out of range or inconsistent with the others."""


class DrawingError(Plan2PcdError):
    """The drawing holds nothing that can be taken as walls (or nothing but walls)."""


class OccupancyGridImageError(DrawingError):
    """An image that looks like a ROS occupancy grid was given as a drawing (its map YAML reads it as a map)."""


class OutputError(Plan2PcdError):
    """An output cannot be written: it exists (and overwriting was not asked for) or its folder is unwritable."""


class PlacementError(InputError):
    """A scan's fit on the map is poor or ambiguous, and merging it anyway was not asked for."""
