"""Autoware's point cloud map folder, as autoware_launch's map launch and ``autoware_map_loader`` read it.

``MAP_DIR/pointcloud_map.pcd`` is one file, or a folder of equal tiles ``X_Y.pcd``; beside it,
``MAP_DIR/pointcloud_map_metadata.yaml`` (for tiles) and ``MAP_DIR/map_projector_info.yaml``: the paths
autoware_launch gives the map launch under ``map_path``. The loader takes every ``.pcd`` file directly in the
tile folder (not in sub-folders), reads the metadata's ``x_resolution``, ``y_resolution`` and, for every other
key, a tile's file name mapped to its integer origin ``[x, y]`` (the tile spans ``origin .. origin + resolution``
on each axis), matches those names to the files' names (the name alone, no folder), and refuses a listed tile
with no such file. A ``.pcd`` file that is not listed still goes into the whole map it publishes but never into
the parts it serves by area. So tiles are cut by lines parallel to the axes at whole multiples of a whole-metre
tile size, listed by bare file name, every tile present is listed, and nothing else is in the tile folder.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from plan2pcd.errors import InputError, ParameterError
from plan2pcd.geometry.extent import check_extent
from plan2pcd.io.outputs import staged_folder
from plan2pcd.io.pcd import encode_pcd, read_pcd
from plan2pcd.io.yamlfile import read_yaml
from plan2pcd.localization.ndt import voxel_filter
from plan2pcd.modes import PcdEncoding

FloatArray = npt.NDArray[np.float64]
POINTCLOUD = "pointcloud_map.pcd"  # a file, or a folder of tiles
METADATA = "pointcloud_map_metadata.yaml"
PROJECTOR = "map_projector_info.yaml"
DOWNSAMPLED = "pointcloud_map_downsampled.pcd"
OWNS = (POINTCLOUD, f"{POINTCLOUD}/*.pcd", METADATA, PROJECTOR, DOWNSAMPLED)  # what an export writes
RESOLUTIONS = ("x_resolution", "y_resolution")
PCD_SUFFIXES = (".pcd", ".PCD")  # the extensions the loader takes from the tile folder


@dataclass(frozen=True)
class Tile:
    name: str
    origin: tuple[int, int]
    points: int


@dataclass
class AutowareExport:
    folder: Path
    tiles: list[Tile] = field(default_factory=list)  # empty for a single map
    points: int = 0
    downsampled: Path | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"folder": str(self.folder), "points": self.points,
                "tiles": [{"name": t.name, "origin": list(t.origin), "points": t.points} for t in self.tiles],
                "downsampled": str(self.downsampled) if self.downsampled is not None else None}  # fmt: skip


def tile_points(
    points: FloatArray, tile_size_m: float
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Order of the points by tile, the tiles' integer origins (x, y), and where each tile starts in that order."""
    size = tile_size_m
    ij = np.floor(points[:, :2] / size).astype(np.int64)
    lo = ij.min(axis=0)
    rel = ij - lo
    ny = int(rel[:, 1].max()) + 1
    key = rel[:, 0] * ny + rel[:, 1]
    if int(key.max()) < 2**16:  # numpy sorts 16-bit keys by radix: linear time
        key = key.astype(np.uint16)
    order = np.argsort(key, kind="stable")
    sk = key[order]
    start = np.concatenate([[0], np.flatnonzero(sk[1:] != sk[:-1]) + 1])
    uniq = sk[start].astype(np.int64)
    origins = (np.stack([uniq // ny, uniq % ny], axis=1) + lo) * int(size)
    return order, origins, np.append(start, len(points))


def export_autoware(
    points: FloatArray,
    folder: str | Path,
    *,
    tile_size_m: float | None = 20.0,
    downsample_m: float | None = None,
    encoding: PcdEncoding = PcdEncoding.BINARY,
    force: bool = False,
) -> AutowareExport:
    """Write an Autoware map folder: ``pointcloud_map.pcd`` (``tile_size_m=None``), or a ``pointcloud_map.pcd/``
    folder of tiles ``X_Y.pcd`` with ``pointcloud_map_metadata.yaml`` beside it; ``map_projector_info.yaml``
    (``projector_type: Local``); optionally ``pointcloud_map_downsampled.pcd`` (beside the tile folder, not in it).
    The folder is written whole or not at all."""
    folder = Path(folder)
    if tile_size_m is not None:
        if not tile_size_m > 0:
            raise ParameterError(f"tile size must be positive, got {tile_size_m}")
        if not float(tile_size_m).is_integer():
            why = "Autoware reads tile origins as integers"
            raise ParameterError(f"tile size must be a whole number of metres ({why}), got {tile_size_m}")
    if len(points) == 0:
        raise InputError("the map has no points")
    check_extent(points, "the map")  # tile names are whole metres: int64 of coordinate / tile size
    with staged_folder(folder, force, OWNS) as tmp:
        result = AutowareExport(folder, points=len(points))
        if tile_size_m is None:
            (tmp / POINTCLOUD).write_bytes(encode_pcd(points, encoding))
        else:
            order, origins, starts = tile_points(points, tile_size_m)
            (tmp / POINTCLOUD).mkdir()
            meta: dict[str, Any] = dict.fromkeys(RESOLUTIONS, float(tile_size_m))
            for k, (x, y) in enumerate(origins.tolist()):
                name = f"{x}_{y}.pcd"
                chunk = points[order[starts[k] : starts[k + 1]]]
                (tmp / POINTCLOUD / name).write_bytes(encode_pcd(chunk, encoding))
                meta[name] = [int(x), int(y)]
                result.tiles.append(Tile(name, (int(x), int(y)), len(chunk)))
            (tmp / METADATA).write_text(yaml.safe_dump(meta, sort_keys=False, default_flow_style=None))
        if downsample_m:
            (tmp / DOWNSAMPLED).write_bytes(encode_pcd(voxel_filter(points, downsample_m), encoding))
            result.downsampled = folder / DOWNSAMPLED
        (tmp / PROJECTOR).write_text("projector_type: Local\n")
    return result


def read_autoware_tiles(folder: str | Path) -> tuple[dict[str, Any], dict[str, FloatArray]]:
    """The metadata and the points of every tile of an Autoware map folder, checked as the loader checks it: the
    metadata beside the tile folder, both resolutions given, every other key a ``.pcd`` file name (no folder)
    mapped to two integers, every listed file present in the tile folder. Also refused: a ``.pcd`` file in the
    tile folder that the metadata does not list."""
    folder = Path(folder)
    meta_path = folder / METADATA
    tile_dir = folder / POINTCLOUD
    if not meta_path.is_file():
        raise InputError(f"{folder}: no {METADATA}")
    if not tile_dir.is_dir():
        raise InputError(f"{folder}: no tile folder {POINTCLOUD}/")
    meta = read_yaml(meta_path)
    if not isinstance(meta, dict):
        raise InputError(f"{meta_path}: expected a mapping, got {type(meta).__name__}")
    for key in RESOLUTIONS:
        value = meta.get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
            raise InputError(f"{meta_path}: {key} must be a positive number, got {value!r}")
    tiles = {}
    for name, origin in meta.items():
        if name in RESOLUTIONS:
            continue
        bare = isinstance(name, str) and "/" not in name and "\\" not in name
        if not (bare and Path(name).suffix in PCD_SUFFIXES):
            raise InputError(f"{meta_path}: {name!r} is not the name of a .pcd file in {POINTCLOUD}/")
        if not (
            isinstance(origin, list)
            and len(origin) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) for v in origin)
        ):
            raise InputError(f"{meta_path}: {name} must map to two integers, got {origin!r}")
        path = tile_dir / name
        if not path.is_file():
            raise InputError(f"{meta_path} lists {name}, which is missing from {POINTCLOUD}/")
        tiles[name] = read_pcd(path).points
    unlisted = sorted(
        p.name for p in tile_dir.iterdir() if p.suffix in PCD_SUFFIXES and p.is_file() and p.name not in tiles
    )
    if unlisted:
        raise InputError(f"{tile_dir}: {', '.join(unlisted)} not listed in {METADATA}")
    return meta, tiles
