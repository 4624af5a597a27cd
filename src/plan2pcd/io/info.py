"""``inspect_pcd``: what a PCD map holds, and how evenly its points are spaced."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from plan2pcd.errors import InputError
from plan2pcd.io.pcd import read_pcd

SPACING_SAMPLE = 200_000


@dataclass(frozen=True)
class SpacingStats:
    """Nearest-neighbour distances (metres) over the points, or a seeded sample of them."""

    sampled: int
    min: float
    median: float
    mean: float
    p95: float
    max: float


@dataclass(frozen=True)
class MapInfo:
    """A PCD file's facts."""

    path: str
    points: int
    fields: tuple[str, ...]
    encoding: str
    bounds_min: tuple[float, float, float]
    bounds_max: tuple[float, float, float]
    spacing: SpacingStats | None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def spacing_stats(points: np.ndarray, sample: int = SPACING_SAMPLE, seed: int = 0) -> SpacingStats | None:
    """Nearest-neighbour spacing of ``(N, 3)`` points (to any other point of the whole cloud)."""
    unique = np.unique(points, axis=0) if len(points) <= 5_000_000 else points
    if len(unique) < 2:
        return None
    tree = cKDTree(unique)
    if len(unique) > sample:
        idx = np.random.default_rng(seed).choice(len(unique), sample, replace=False)
        query = unique[np.sort(idx)]
    else:
        query = unique
    d, _ = tree.query(query, k=2, workers=-1)
    nn = d[:, 1]
    return SpacingStats(
        len(query),
        float(nn.min()),
        float(np.median(nn)),
        float(nn.mean()),
        float(np.percentile(nn, 95)),
        float(nn.max()),
    )


def inspect_pcd(path: str | Path) -> MapInfo:
    """Points, bounds, fields, encoding and nearest-neighbour spacing of a PCD file."""
    cloud = read_pcd(Path(path))
    pts = cloud.points
    if len(pts) == 0:
        raise InputError(f"{path}: the PCD file has no points")
    finite = pts[np.isfinite(pts).all(axis=1)]
    if len(finite) == 0:
        raise InputError(f"{path}: no point has finite coordinates")
    lo = tuple(float(v) for v in finite.min(axis=0))
    hi = tuple(float(v) for v in finite.max(axis=0))
    return MapInfo(
        str(path),
        len(pts),
        cloud.fields,
        cloud.encoding,
        (lo[0], lo[1], lo[2]),
        (hi[0], hi[1], hi[2]),
        spacing_stats(finite),
    )
