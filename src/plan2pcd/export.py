"""Map folders that robots load as they are: Autoware's point cloud map (one file or equal tiles with
``pointcloud_map_metadata.yaml``, and ``map_projector_info.yaml``), Nav2's ``map.pgm`` + ``map.yaml``, PLY.

Autoware's ``map_loader`` reads each tile's origin as integers ``[x, y]`` and a tile spans
``origin .. origin + resolution`` on each axis; it refuses a listed tile whose file is missing. So tiles are cut
by lines parallel to the axes at whole multiples of a whole-metre tile size, every tile present is listed, and
nothing else is.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from plan2pcd.errors import InputError, OutputError, ParameterError
from plan2pcd.modes import PcdEncoding

FloatArray = npt.NDArray[np.float64]
METADATA = "pointcloud_map_metadata.yaml"
PROJECTOR = "map_projector_info.yaml"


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


def _prepare_folder(folder: Path, force: bool) -> Path:
    if folder.exists() and any(folder.iterdir()):
        if not force:
            raise OutputError(f"{folder} exists and is not empty; use --force to replace it")
    parent = folder.parent if str(folder.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"cannot write {folder}: folder {parent} does not exist")
    return Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=parent))


def _commit_folder(tmp: Path, folder: Path) -> None:
    if folder.exists():
        old = folder.with_name(f".{folder.name}.old")
        if old.exists():
            shutil.rmtree(old)
        folder.rename(old)
        tmp.rename(folder)
        shutil.rmtree(old)
    else:
        tmp.rename(folder)


def export_autoware(
    points: FloatArray,
    folder: str | Path,
    *,
    tile_size_m: float | None = 20.0,
    downsample_m: float | None = None,
    encoding: PcdEncoding = PcdEncoding.BINARY,
    force: bool = False,
) -> AutowareExport:
    """Write an Autoware map folder: ``pointcloud_map.pcd`` (``tile_size_m=None``) or ``pointcloud_map/`` tiles
    with ``pointcloud_map_metadata.yaml``; ``map_projector_info.yaml`` (``projector_type: Local``); optionally
    ``pointcloud_map_downsampled.pcd``. The folder is written whole or not at all."""
    from plan2pcd.ndt import voxel_filter
    from plan2pcd.pcd import encode_pcd

    folder = Path(folder)
    if tile_size_m is not None:
        if not tile_size_m > 0:
            raise ParameterError(f"tile size must be positive, got {tile_size_m}")
        if not float(tile_size_m).is_integer():
            why = "Autoware reads tile origins as integers"
            raise ParameterError(f"tile size must be a whole number of metres ({why}), got {tile_size_m}")
    if len(points) == 0:
        raise InputError("the map has no points")
    tmp = _prepare_folder(folder, force)
    try:
        result = AutowareExport(folder, points=len(points))
        if tile_size_m is None:
            (tmp / "pointcloud_map.pcd").write_bytes(encode_pcd(points, encoding))
        else:
            order, origins, starts = tile_points(points, tile_size_m)
            (tmp / "pointcloud_map").mkdir()
            meta: dict[str, Any] = {"x_resolution": float(tile_size_m), "y_resolution": float(tile_size_m)}
            for k, (x, y) in enumerate(origins.tolist()):
                name = f"{x}_{y}.pcd"
                chunk = points[order[starts[k] : starts[k + 1]]]
                (tmp / "pointcloud_map" / name).write_bytes(encode_pcd(chunk, encoding))
                meta[name] = [int(x), int(y)]
                result.tiles.append(Tile(name, (int(x), int(y)), len(chunk)))
            (tmp / "pointcloud_map" / METADATA).write_text(
                yaml.safe_dump(meta, sort_keys=False, default_flow_style=None)
            )
        if downsample_m:
            (tmp / "pointcloud_map_downsampled.pcd").write_bytes(
                encode_pcd(voxel_filter(points, downsample_m), encoding)
            )
            result.downsampled = folder / "pointcloud_map_downsampled.pcd"
        (tmp / PROJECTOR).write_text("projector_type: Local\n")
        _commit_folder(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return result


def read_autoware_tiles(folder: str | Path) -> tuple[dict[str, Any], dict[str, FloatArray]]:
    """The metadata and the points of every tile of an Autoware map folder, checked as the loader checks it."""
    from plan2pcd.pcd import read_pcd

    folder = Path(folder)
    meta_path = folder / "pointcloud_map" / METADATA
    if not meta_path.is_file():
        raise InputError(f"{folder}: no {METADATA}")
    meta = yaml.safe_load(meta_path.read_text())
    tiles = {}
    for name, origin in meta.items():
        if name in ("x_resolution", "y_resolution"):
            continue
        if not (isinstance(origin, list) and len(origin) == 2 and all(isinstance(v, int) for v in origin)):
            raise InputError(f"{meta_path}: {name} must map to two integers, got {origin!r}")
        path = folder / "pointcloud_map" / name
        if not path.is_file():
            raise InputError(f"{meta_path} lists {name}, which is missing")
        tiles[name] = read_pcd(path).points
    return meta, tiles


# ---------------------------------------------------------------------------------------------- Nav2


@dataclass(frozen=True)
class Nav2Map:
    image: npt.NDArray[np.uint8]  # rows from the top (highest y) down, 0 occupied, 254 free, 205 unknown
    resolution_m: float
    origin_xy: tuple[float, float]  # the lower-left corner of the image in the map frame


def occupancy_from_recipe(recipe: Any, resolution_m: float = 0.05) -> Nav2Map:
    """A Nav2 occupancy grid from the map's drawing and calibration: the drawing's wall ink is occupied, the
    free space inside the building free, the rest unknown; in the same frame as the PCD map."""
    from plan2pcd.build import resolve_scale, wall_mask
    from plan2pcd.calibration import PixelToMap
    from plan2pcd.extrude import interior_cells
    from plan2pcd.imageio import probe, read_drawing

    if not resolution_m > 0:
        raise ParameterError(f"occupancy grid resolution must be positive, got {resolution_m}")
    drawing = Path(recipe.drawing)
    info = probe(drawing)
    crop = recipe.preprocess.crop or (0, 0, info.width, info.height)
    x0, y0, x1, y1 = crop
    image = read_drawing(drawing, colour=recipe.preprocess.wall_color is not None)[y0:y1, x0:x1]
    mask = wall_mask(image, recipe, offset=(x0, y0))
    scale = resolve_scale(recipe.scale, (info.width, info.height))
    origin_px = recipe.scale.origin_px if recipe.scale.origin_px is not None else (float(x0), float(y1))
    to_map = PixelToMap(scale.metres_per_pixel, origin_px, recipe.scale.rotate_deg)
    corners = to_map.apply(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64))
    lo = np.floor(corners.min(axis=0) / resolution_m) * resolution_m
    hi = np.ceil(corners.max(axis=0) / resolution_m) * resolution_m
    w, h = round(float(hi[0] - lo[0]) / resolution_m), round(float(hi[1] - lo[1]) / resolution_m)
    occ = np.zeros((h, w), dtype=np.uint8)
    # Every ink pixel marks the cells its area covers (sub-sampled at half a cell when pixels are large).
    rows, cols = np.nonzero(mask)
    sub = max(1, math.ceil(scale.metres_per_pixel / (resolution_m / 2)))
    offs = (np.arange(sub) + 0.5) / sub
    for du in offs:
        for dv in offs:
            xy = to_map.apply(np.stack([cols + x0 + du, rows + y0 + dv], axis=1).astype(np.float64))
            ci = np.floor((xy[:, 0] - lo[0]) / resolution_m).astype(np.int64)
            ri = h - 1 - np.floor((xy[:, 1] - lo[1]) / resolution_m).astype(np.int64)
            ok = (ci >= 0) & (ci < w) & (ri >= 0) & (ri < h)
            occ[ri[ok], ci[ok]] = 1
    # Free: what the outside cannot reach once openings up to survey_close_m (6 m: gates too) are closed.
    inside = interior_cells(occ, max(1, round(recipe.sampling.survey_close_m / resolution_m)))
    img = np.full((h, w), 205, dtype=np.uint8)
    img[inside] = 254
    img[occ > 0] = 0
    return Nav2Map(img, float(resolution_m), (float(lo[0]), float(lo[1])))


def export_nav2(recipe: Any, folder: str | Path, *, resolution_m: float = 0.05, force: bool = False) -> Path:
    """Write ``map.pgm`` and ``map.yaml`` (Nav2 map_server: trinary mode) into ``folder``."""
    import cv2

    folder = Path(folder)
    nav = occupancy_from_recipe(recipe, resolution_m)
    tmp = _prepare_folder(folder, force)
    try:
        ok, buf = cv2.imencode(".pgm", nav.image)
        if not ok:  # pragma: no cover
            raise OutputError("cannot encode the PGM image")
        (tmp / "map.pgm").write_bytes(buf.tobytes())
        meta = {"image": "map.pgm", "mode": "trinary", "resolution": nav.resolution_m,
                "origin": [nav.origin_xy[0], nav.origin_xy[1], 0.0], "negate": 0, "occupied_thresh": 0.65,
                "free_thresh": 0.25}  # fmt: skip
        (tmp / "map.yaml").write_text(yaml.safe_dump(meta, sort_keys=False, default_flow_style=None))
        _commit_folder(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder / "map.yaml"


def export_ply(points: FloatArray, path: str | Path, force: bool = False) -> None:
    """A binary little-endian PLY of the points (x y z float), for CloudCompare and other viewers."""
    from plan2pcd.outputs import write_atomic

    pts = np.ascontiguousarray(points, dtype="<f4")
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(pts)}\n"
              "property float x\nproperty float y\nproperty float z\nend_header\n")  # fmt: skip
    write_atomic(Path(path), header.encode("ascii") + pts.tobytes(), force)


SITE_README = """# Map bundle

Made by plan2pcd from {drawing} ({points:,} points, gap {gap:g} m, walls {walls}).

- `autoware/`: copy into Autoware's map folder. {autoware_what}, and `map_projector_info.yaml`
  (`projector_type: Local`: the map frame is local, in metres).
- `nav2/`: `map.pgm` and `map.yaml` for Nav2's map_server (resolution {res:g} m), made from the same drawing and
  calibration: a 2D AMCL pose and the 3D NDT pose share one frame.
- `plan2pcd/`: the map as one PCD file, its recipe (`map.yaml`: `plan2pcd build --recipe plan2pcd/map.yaml`
  rebuilds it exactly) and a preview of what was taken as wall.
"""


def build_bundle(recipe: Any, folder: str | Path, *, tile_size_m: float | None = 20.0,
                 nav2_resolution_m: float = 0.05, force: bool = False, progress: Any = None) -> Path:  # fmt: skip
    """Build a map and lay out a site folder in one step: Autoware map (tiles), Nav2 map, recipe, preview."""
    from plan2pcd.build import build_map

    folder = Path(folder)
    tmp = _prepare_folder(folder, force)
    try:
        (tmp / "plan2pcd").mkdir()
        res = build_map(recipe, tmp / "plan2pcd" / "map.pcd", preview=tmp / "plan2pcd" / "preview.png",
                        progress=progress)  # fmt: skip
        enc = recipe.output.format
        auto = export_autoware(res.points, tmp / "autoware", tile_size_m=tile_size_m, encoding=enc)
        export_nav2(res.recipe, tmp / "nav2", resolution_m=nav2_resolution_m)
        what = (f"`pointcloud_map/`: {len(auto.tiles)} tiles of {tile_size_m:g} m with `{METADATA}`" if auto.tiles
                else "`pointcloud_map.pcd`")  # fmt: skip
        (tmp / "README.md").write_text(SITE_README.format(
            drawing=Path(recipe.drawing).name, points=len(res.points), gap=recipe.sampling.gap_m,
            walls=recipe.sampling.walls.value, autoware_what=what, res=nav2_resolution_m))  # fmt: skip
        _commit_folder(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder
