"""ROS occupancy maps: a map_server YAML (``image``, ``resolution``, ``origin``, ``negate``, ``occupied_thresh``,
``free_thresh``, ``mode``) and its image, read as map_server reads them.

A cell is occupied, free or unknown. Occupied cells are the walls of the map; free cells are the floor; unknown
cells (a SLAM map's grey outside the rooms) are neither, so no points go there and a Nav2 export keeps them
unknown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from plan2pcd.errors import InputError
from plan2pcd.io.yamlfile import read_yaml

Mask = npt.NDArray[np.uint8]
MODES = ("trinary", "scale", "raw")


@dataclass(frozen=True)
class OccupancyMeta:
    """What a map_server YAML says of its image."""

    yaml_path: Path
    image: Path  # resolved against the YAML's folder
    resolution_m: float  # metres per cell
    origin: tuple[float, float, float]  # x, y (m) of the lower-left corner of the image, and yaw (rad)
    negate: bool
    occupied_thresh: float
    free_thresh: float
    mode: str

    def to_dict(self) -> dict[str, Any]:
        return {"image": str(self.image.name), "resolution_m": self.resolution_m, "origin": list(self.origin),
                "negate": self.negate, "occupied_thresh": self.occupied_thresh, "free_thresh": self.free_thresh,
                "mode": self.mode}  # fmt: skip


def _number(data: dict[str, Any], key: str, path: Path, default: float | None = None) -> float:
    value = data.get(key, default)
    if value is None:
        raise InputError(f"{path}: expected the map_server key {key!r}, it is missing")
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(f"{path}: expected {key} to be a finite number, got {value!r}")
    return float(value)


def read_occupancy_yaml(path: Path) -> OccupancyMeta:
    """The map_server YAML at ``path``, checked: an image that exists, a positive resolution, an origin of three
    numbers with yaw 0 (as Nav2's costmaps take it), thresholds in 0..1 with free below occupied."""
    if not path.is_file():
        raise InputError(f"map YAML not found: {path}")
    data = read_yaml(path)
    if not isinstance(data, dict) or "image" not in data or "resolution" not in data:
        raise InputError(f"{path}: expected a map_server YAML (image, resolution, origin, ...), got "
                         f"{'keys ' + ', '.join(map(str, data)) if isinstance(data, dict) else type(data).__name__}")
    image = data["image"]
    if not isinstance(image, str) or not image:
        raise InputError(f"{path}: expected image to be a file name, got {image!r}")
    image_path = Path(image) if Path(image).is_absolute() else path.parent / image
    if not image_path.is_file():
        raise InputError(f"{path}: the map image {image_path} is missing")
    resolution = _number(data, "resolution", path)
    if not 0 < resolution <= 10:
        raise InputError(f"{path}: expected a resolution of metres per cell in (0, 10], got {resolution:g}")
    origin = data.get("origin", [0.0, 0.0, 0.0])
    if not isinstance(origin, list) or len(origin) != 3:
        raise InputError(f"{path}: expected origin as [x, y, yaw], got {origin!r}")
    xyz = [_number({"origin": o}, "origin", path) for o in origin]
    if xyz[2] != 0.0:
        raise InputError(f"{path}: expected an origin yaw of 0 (Nav2's costmaps ignore it too), got {xyz[2]:g} rad: "
                         "rotate the map image instead")  # fmt: skip
    negate = data.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise InputError(f"{path}: expected negate to be 0 or 1, got {negate!r}")
    occ, free = _number(data, "occupied_thresh", path, 0.65), _number(data, "free_thresh", path, 0.25)
    if not 0 <= free < occ <= 1:
        raise InputError(f"{path}: expected 0 <= free_thresh < occupied_thresh <= 1, got free_thresh {free:g}, "
                         f"occupied_thresh {occ:g}")  # fmt: skip
    mode = data.get("mode", "trinary")
    if mode not in MODES:
        raise InputError(f"{path}: expected mode to be one of {', '.join(MODES)}, got {mode!r}")
    return OccupancyMeta(path, image_path, resolution, (xyz[0], xyz[1], 0.0), bool(negate), occ, free, str(mode))


def map_yaml_naming(image: Path) -> Path | None:
    """A map_server YAML beside ``image`` whose ``image`` is that file (the first by name), or None."""
    image = Path(image).resolve()
    for candidate in sorted(image.parent.glob("*.y*ml")):
        try:
            data = read_yaml(candidate)
        except InputError:
            continue
        name = data.get("image") if isinstance(data, dict) else None
        if isinstance(name, str) and name and (candidate.parent / name).resolve() == image:
            return candidate
    return None


def occupancy_cells(grey: npt.NDArray[np.uint8], meta: OccupancyMeta) -> tuple[Mask, Mask]:
    """(occupied, free) masks of a map image's grey levels, as map_server classes them: the occupancy of a
    pixel is (255 - v) / 255 (v / 255 with ``negate``); above ``occupied_thresh`` occupied, below ``free_thresh``
    free, between unknown. In ``raw`` mode the value is the occupancy in percent (0-100) and 255 is unknown."""
    v = grey.astype(np.float32)
    if meta.mode == "raw":
        occupied = (grey <= 100) & (v / 100.0 >= meta.occupied_thresh)
        free = (grey <= 100) & (v / 100.0 <= meta.free_thresh)
    else:
        p = v / 255.0 if meta.negate else (255.0 - v) / 255.0
        occupied, free = p > meta.occupied_thresh, p < meta.free_thresh
    return occupied.astype(np.uint8), free.astype(np.uint8)
