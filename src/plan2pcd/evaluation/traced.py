"""Wall finding judged against walls people traced on a drawing.

A map's wall points are compared with traced wall segments, both in plan2pcd's map frame (x right, y up,
metres; a pixel ``(u, v)`` goes to ``((u - u0) s, (v0 - v) s)`` with the origin pixel ``(u0, v0) = (0, height)``,
the bottom-left corner of the drawing, as ``build_map`` places a drawing by default):

- **precision**: the share of map wall points within ``tolerance_m`` of a traced segment (exact point-to-segment
  distances);
- **recall**: the share of traced wall length within ``tolerance_m`` of a map point. Each segment is cut into
  ``ceil(length / sample_m)`` equal pieces; a piece counts as found when a map point lies within the tolerance
  of its centre, and it weighs its length.

:func:`wall_scores` is pure (numpy arrays in, numbers out). Two readers give the traced walls of real data sets
in that frame:

- :func:`read_rmf_level`: an Open-RMF ``*.building.yaml`` (traffic editor). ``levels.<L>.vertices`` are
  ``[x, y, z, name, ...]`` in the pixels of the level's drawing (``levels.<L>.drawing.filename``, beside the YAML),
  with x to the right and y down: the pixel frame of plan2pcd, taken as is (``u = x``, ``v = y``). ``walls`` are
  ``[i, j, params]`` vertex pairs, centre lines of the walls. ``measurements`` are ``[i, j, {distance: [3, d]}]``
  vertex pairs whose true distance is ``d`` metres; the scale is their least-squares fit, as ``--pair`` fits it.
  Levels in other coordinate systems (``web_mercator``, ``cartesian_meters``) are refused.
- :func:`read_mlstruct_floor`: an MLSTRUCT-FP ``fp.json``. ``rect`` holds wall rectangles in metres (four corners
  in ``x``/``y``, a ``floorID``), ``floor`` maps each floor's id to its ``image`` (beside the JSON) and ``scale``
  in pixels per metre. A point ``(x, y)`` in metres lies at the pixel ``(u, v) = (x * scale, -y * scale)``: the
  origin of the metres is the top-left corner of the image, y up (so the walls have negative y). In the map frame
  this is ``(x, y + height / scale)``. A rectangle's traced wall is its centre line, joining the midpoints of its
  two shorter sides.

Traced walls that leave the drawing are clipped to it by default (``clip=True``): nothing outside the drawing can
be found; the length cut off is kept in ``TracedWalls.clipped_length_m``.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import yaml
from scipy.spatial import cKDTree

from plan2pcd.errors import InputError, ParameterError
from plan2pcd.geometry.calibration import PairMeasurement, PixelToMap, scale_from_pairs
from plan2pcd.io.images import probe

if TYPE_CHECKING:
    from plan2pcd.simulation.scene import Scene

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

DEFAULT_TOLERANCE_M = 0.25
DEFAULT_SAMPLE_M = 0.05
_CHUNK = 200_000  # points checked at a time for exact distances (bounds the candidate pairs held in memory)


@dataclass(frozen=True, eq=False)
class TracedWalls:
    """Traced wall segments of one drawing, in the map frame ``build_map`` gives that drawing by default.

    ``segments`` are ``(K, 2, 2)``: K segments of two ``(x, y)`` ends in metres; ``segments_px`` the same in the
    drawing's pixels. The frame: ``metres_per_pixel`` and ``origin_px`` (the bottom-left corner of the drawing,
    ``(0, height_px)``); ``pairs`` are the known lengths the scale was fitted to (``--pair``), empty when the
    data set gives the scale directly.
    """

    source: str  # the file and the level or floor read
    drawing: Path
    width_px: int
    height_px: int
    metres_per_pixel: float
    segments: FloatArray
    segments_px: FloatArray
    origin_px: tuple[float, float]
    pairs: tuple[PairMeasurement, ...] = ()
    clipped_length_m: float = 0.0  # traced length outside the drawing, cut off

    @property
    def lengths_m(self) -> FloatArray:
        """Length of each segment, metres."""
        return segment_lengths(self.segments)

    @property
    def total_length_m(self) -> float:
        return float(self.lengths_m.sum())

    def pixel_to_map(self) -> PixelToMap:
        """The drawing's pixels to the map frame of these segments."""
        return PixelToMap(self.metres_per_pixel, self.origin_px)

    def build_options(self) -> dict[str, Any]:
        """Keyword options of ``build_map`` that give a map in the frame of these segments."""
        return {"metres_per_pixel": self.metres_per_pixel}

    def cli_scale_args(self) -> list[str]:
        """The same scale as ``plan2pcd build`` options: the pairs (``--pair``) or ``--metres-per-pixel``."""
        if self.pairs:
            out: list[str] = []
            for p in self.pairs:
                out += ["--pair", f"{p.p1_px[0]:g},{p.p1_px[1]:g} {p.p2_px[0]:g},{p.p2_px[1]:g} {p.length_m:g}"]
            return out
        return ["--metres-per-pixel", f"{self.metres_per_pixel:.10g}"]


@dataclass(frozen=True)
class WallScores:
    """How map wall points agree with traced walls (see the module docstring)."""

    precision: float  # share of map points within the tolerance of a traced segment (0 without points)
    recall: float  # share of traced length within the tolerance of a map point (0 without points)
    points: int
    points_near: int
    traced_length_m: float
    found_length_m: float
    segments: int
    tolerance_m: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def segment_lengths(segments: FloatArray) -> FloatArray:
    """``(K,)`` lengths of ``(K, 2, 2)`` segments."""
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2)
    return np.asarray(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1), dtype=np.float64)


def point_segment_distances(points: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Exact distance of each point ``points[i]`` to the segment ``a[i]``-``b[i]`` (all ``(N, 2)``)."""
    ab = b - a
    ap = points - a
    den = np.einsum("ij,ij->i", ab, ab)
    t = np.divide(np.einsum("ij,ij->i", ap, ab), den, out=np.zeros(len(points)), where=den > 0)
    closest = a + np.clip(t, 0.0, 1.0)[:, None] * ab
    return np.asarray(np.linalg.norm(points - closest, axis=1), dtype=np.float64)


def _pieces(segments: FloatArray, sample_m: float) -> tuple[FloatArray, FloatArray, IntArray]:
    """Centres, weights (lengths) and segment index of the equal pieces every segment is cut into."""
    lengths = segment_lengths(segments)
    n = np.maximum(1, np.ceil(lengths / sample_m - 1e-9)).astype(np.int64)
    owner = np.repeat(np.arange(len(segments), dtype=np.int64), n)
    start = np.cumsum(n) - n
    k = np.arange(int(n.sum()), dtype=np.int64) - np.repeat(start, n)
    t = (k + 0.5) / n[owner]
    a, b = segments[owner, 0], segments[owner, 1]
    centres = a + t[:, None] * (b - a)
    weights = lengths[owner] / n[owner]
    return centres, weights, owner


def _within(points: FloatArray, segments: FloatArray, tolerance_m: float, sample_m: float) -> npt.NDArray[np.bool_]:
    """For each point: is it within ``tolerance_m`` of a segment (exact distances)?"""
    centres, weights, owner = _pieces(segments, sample_m)
    # Every place on a segment is within half a piece of a piece centre, so a point within the tolerance of a
    # segment has a centre of that segment within `reach`; the candidate segments are the owners of those.
    reach = (tolerance_m + float(weights.max()) / 2.0) * (1 + 1e-9) + 1e-12
    tree = cKDTree(centres)
    near = np.zeros(len(points), dtype=bool)
    d1, _ = tree.query(points, k=1)
    near |= d1 <= tolerance_m  # a piece centre lies on its segment
    unsure = np.flatnonzero(~near & (d1 <= reach))
    for lo in range(0, len(unsure), _CHUNK):
        idx = unsure[lo : lo + _CHUNK]
        lists = tree.query_ball_point(points[idx], reach)
        counts = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(lists))
        if counts.sum() == 0:
            continue
        flat = np.fromiter((j for x in lists for j in x), dtype=np.int64, count=int(counts.sum()))
        pairs = np.unique(np.repeat(np.arange(len(idx), dtype=np.int64), counts) * len(segments) + owner[flat])
        pi, si = pairs // len(segments), pairs % len(segments)
        dist = point_segment_distances(points[idx[pi]], segments[si, 0], segments[si, 1])
        hit = np.zeros(len(idx), dtype=bool)
        hit[pi[dist <= tolerance_m]] = True
        near[idx] = hit
    return near


def wall_scores(
    points_xy: FloatArray,
    segments: FloatArray,
    tolerance_m: float = DEFAULT_TOLERANCE_M,
    sample_m: float = DEFAULT_SAMPLE_M,
) -> WallScores:
    """Precision and recall of map wall points ``(N, 2)`` against traced wall segments ``(K, 2, 2)``, metres."""
    if not tolerance_m >= 0 or not math.isfinite(tolerance_m):
        raise ParameterError(f"tolerance must be a finite distance >= 0 m, got {tolerance_m}")
    if not sample_m > 0 or not math.isfinite(sample_m):
        raise ParameterError(f"sample spacing must be positive metres, got {sample_m}")
    pts = np.asarray(points_xy, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] < 2:
        raise ParameterError(f"expected (N, 2) map points, got an array of shape {pts.shape}")
    pts = np.ascontiguousarray(pts[:, :2])
    seg = np.asarray(segments, dtype=np.float64)
    if seg.ndim != 3 or seg.shape[1:] != (2, 2):
        raise ParameterError(f"expected (K, 2, 2) segments, got an array of shape {seg.shape}")
    if len(seg) == 0:
        raise ParameterError("no traced segments to compare with")
    if not (np.isfinite(pts).all() and np.isfinite(seg).all()):
        raise ParameterError("map points and segments must be finite")
    centres, weights, _ = _pieces(seg, sample_m)
    traced = float(weights.sum())
    if len(pts) == 0:
        return WallScores(0.0, 0.0, 0, 0, traced, 0.0, len(seg), tolerance_m)
    near = _within(pts, seg, tolerance_m, sample_m)
    d, _ = cKDTree(pts).query(centres, k=1)
    found_w = float(weights[d <= tolerance_m].sum())
    recall = found_w / traced if traced > 0 else 0.0
    n_near = int(near.sum())
    return WallScores(n_near / len(pts), min(1.0, recall), len(pts), n_near, traced, found_w, len(seg), tolerance_m)


# ---------------------------------------------------------------------------------------------- readers


def clip_segments(segments_px: FloatArray, width: float, height: float) -> tuple[FloatArray, float]:
    """Segments ``(K, 2, 2)`` in pixels clipped to the drawing ``[0, width] x [0, height]`` (Liang-Barsky);
    segments wholly outside are dropped. Also returns the length cut off, in pixels."""
    seg = np.asarray(segments_px, dtype=np.float64).reshape(-1, 2, 2)
    a, d = seg[:, 0], seg[:, 1] - seg[:, 0]
    t0, t1 = np.zeros(len(seg)), np.ones(len(seg))
    keep = np.ones(len(seg), dtype=bool)
    for p, q in ((-d[:, 0], a[:, 0]), (d[:, 0], width - a[:, 0]), (-d[:, 1], a[:, 1]), (d[:, 1], height - a[:, 1])):
        parallel = p == 0
        keep &= ~(parallel & (q < 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(parallel, 0.0, q / np.where(parallel, 1.0, p))
        t0 = np.where(~parallel & (p < 0), np.maximum(t0, r), t0)
        t1 = np.where(~parallel & (p > 0), np.minimum(t1, r), t1)
    keep &= t0 <= t1
    out = np.stack([a + t0[:, None] * d, a + t1[:, None] * d], axis=1)[keep]
    cut = float(segment_lengths(seg).sum() - segment_lengths(out).sum())
    return out, max(0.0, cut)


def _traced(source: str, drawing: Path, segments_px: FloatArray, mpp: float, pairs: tuple[PairMeasurement, ...],
            clip: bool) -> TracedWalls:  # fmt: skip
    info = probe(drawing)
    w, h = info.width, info.height
    seg = segments_px[segment_lengths(segments_px) > 0]
    cut_px = 0.0
    if clip:
        seg, cut_px = clip_segments(seg, w, h)
        seg = seg[segment_lengths(seg) > 0]
    if len(seg) == 0:
        raise InputError(f"{source}: no traced wall lies on the {w} x {h} px drawing {drawing.name}")
    to_map = PixelToMap(mpp, (0.0, float(h)))
    seg_m = to_map.apply(seg.reshape(-1, 2)).reshape(-1, 2, 2)
    return TracedWalls(source, drawing, w, h, mpp, seg_m, seg, (0.0, float(h)), pairs, cut_px * mpp)


def _param(value: Any) -> Any:
    """An RMF parameter: ``[type, value]`` (traffic editor) or a bare value."""
    if isinstance(value, list) and len(value) == 2 and isinstance(value[0], int):
        return value[1]
    return value


def _load_yaml(path: Path) -> Any:
    if not path.is_file():
        raise InputError(f"building file not found: {path}")
    try:
        return yaml.load(path.read_text(encoding="utf-8"), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not valid YAML: {str(exc).splitlines()[0]}") from None


def _rmf_levels_of(path: Path, data: Any) -> dict[str, Any]:
    if not isinstance(data, dict) or not isinstance(data.get("levels"), dict):
        raise InputError(f"{path}: expected an RMF building map with a 'levels' mapping")
    system = data.get("coordinate_system", "reference_image")
    if system not in ("reference_image", "legacy"):
        raise InputError(f"{path}: coordinate system {system!r} is not in drawing pixels (expected reference_image)")
    return dict(data["levels"])


def rmf_levels(building_yaml: str | Path) -> list[str]:
    """The levels of an RMF building map that have a drawing and traced walls, in file order."""
    path = Path(building_yaml)
    levels = _rmf_levels_of(path, _load_yaml(path))
    return [name for name, lv in levels.items()
            if isinstance(lv, dict) and lv.get("walls") and isinstance(lv.get("drawing"), dict)
            and lv["drawing"].get("filename")]  # fmt: skip


def read_rmf_level(building_yaml: str | Path, level: str, *, clip: bool = True) -> TracedWalls:
    """The traced walls of one level of an Open-RMF building map (see the module docstring)."""
    path = Path(building_yaml)
    levels = _rmf_levels_of(path, _load_yaml(path))
    src = f"{path.name}: level {level}"
    lv = levels.get(level)
    if not isinstance(lv, dict):
        raise InputError(f"{path}: no level {level!r} (levels: {', '.join(map(str, levels)) or 'none'})")
    drawing = lv.get("drawing")
    if not isinstance(drawing, dict) or not drawing.get("filename"):
        raise InputError(f"{src}: no drawing (expected drawing: {{filename: IMAGE}})")
    image = path.parent / str(drawing["filename"])
    try:
        verts = np.array([[float(v[0]), float(v[1])] for v in lv.get("vertices") or []], dtype=np.float64)
    except (TypeError, ValueError, IndexError):
        raise InputError(f"{src}: vertices must be [x, y, z, name] lists of numbers") from None
    verts = verts.reshape(-1, 2)

    def pair(item: Any, what: str) -> tuple[int, int, Any]:
        if not isinstance(item, list) or len(item) < 2 or not all(isinstance(i, int) for i in item[:2]):
            raise InputError(f"{src}: each of {what} must be [i, j, params] with vertex indices, got {item!r}")
        i, j = item[0], item[1]
        if not (0 <= i < len(verts) and 0 <= j < len(verts)):
            raise InputError(f"{src}: {what} refer to vertex {max(i, j)}, but the level has {len(verts)} vertices")
        return i, j, item[2] if len(item) > 2 else {}

    walls = [pair(w, "walls") for w in lv.get("walls") or []]
    if not walls:
        raise InputError(f"{src}: no walls traced")
    if not np.isfinite(verts).all():
        raise InputError(f"{src}: vertices must be finite numbers")
    pairs: list[PairMeasurement] = []
    for m in lv.get("measurements") or []:
        i, j, params = pair(m, "measurements")
        dist = _param(params.get("distance")) if isinstance(params, dict) else None
        if not isinstance(dist, (int, float)) or isinstance(dist, bool):
            raise InputError(f"{src}: measurement {i}-{j} has no distance in metres (expected distance: [3, D])")
        pairs.append(PairMeasurement((float(verts[i, 0]), float(verts[i, 1])),
                                     (float(verts[j, 0]), float(verts[j, 1])), float(dist)))  # fmt: skip
    if not pairs:
        raise InputError(f"{src}: no measurements, so no scale (expected measurements: [[i, j, {{distance: [3, D]}}]])")
    info = probe(image)
    try:
        mpp = scale_from_pairs(pairs, (info.width, info.height)).metres_per_pixel
    except ParameterError as exc:
        raise InputError(f"{src}: measurements: {exc}") from None
    seg_px = np.array([[verts[i], verts[j]] for i, j, _ in walls], dtype=np.float64)
    return _traced(src, image, seg_px, mpp, tuple(pairs), clip)


def _load_json(path: Path) -> Any:
    if not path.is_file():
        raise InputError(f"floor plan file not found: {path}")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not valid JSON: {exc}") from None


def _mlstruct_of(path: Path, data: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    if not isinstance(data, dict) or not isinstance(data.get("rect"), dict) or not isinstance(data.get("floor"), dict):
        raise InputError(f"{path}: expected an MLSTRUCT-FP file with 'rect' and 'floor' mappings")
    return dict(data["rect"]), {str(k): v for k, v in data["floor"].items()}


def mlstruct_floors(fp_json: str | Path) -> list[str]:
    """The floor ids of an MLSTRUCT-FP file that have wall rectangles, in file order."""
    path = Path(fp_json)
    rects, floors = _mlstruct_of(path, _load_json(path))
    used = {str(r.get("floorID")) for r in rects.values() if isinstance(r, dict)}
    return [fid for fid in floors if fid in used]


def _centre_line(xs: Any, ys: Any) -> FloatArray:
    """The centre line of a four-cornered wall: from the midpoint of one shorter side to that of the other."""
    p = np.stack([np.asarray(xs, dtype=np.float64), np.asarray(ys, dtype=np.float64)], axis=1)
    side = np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)  # side k joins corner k and k + 1
    k = 0 if side[0] + side[2] <= side[1] + side[3] else 1  # sides k and k + 2 are the shorter pair
    return np.array([(p[k] + p[k + 1]) / 2, (p[k + 2] + p[(k + 3) % 4]) / 2])


def read_mlstruct_floor(fp_json: str | Path, floor_id: int | str, *, clip: bool = True) -> TracedWalls:
    """The traced walls of one floor of an MLSTRUCT-FP file (see the module docstring)."""
    path = Path(fp_json)
    rects, floors = _mlstruct_of(path, _load_json(path))
    fid = str(floor_id)
    src = f"{path.name}: floor {fid}"
    floor = floors.get(fid)
    if not isinstance(floor, dict):
        raise InputError(f"{path}: no floor {fid!r} (floors: {', '.join(floors) or 'none'})")
    scale = floor.get("scale")
    if not isinstance(scale, (int, float)) or isinstance(scale, bool) or not (math.isfinite(scale) and scale > 0):
        raise InputError(f"{src}: scale must be positive pixels per metre, got {scale!r}")
    if not isinstance(floor.get("image"), str) or not floor["image"]:
        raise InputError(f"{src}: no image (expected floor.{fid}.image)")
    image = path.parent / floor["image"]
    lines = []
    for rid, r in rects.items():
        if not isinstance(r, dict) or str(r.get("floorID")) != fid:
            continue
        xs, ys = r.get("x"), r.get("y")
        try:
            ok = isinstance(xs, list) and isinstance(ys, list) and len(xs) == len(ys) == 4
            line = _centre_line(xs, ys) if ok else None
        except (TypeError, ValueError):
            line = None
        if line is None or not np.isfinite(line).all():
            raise InputError(f"{src}: rect {rid} must have four corners as numbers in x and y, got x={xs!r} y={ys!r}")
        lines.append(line)
    if not lines:
        raise InputError(f"{src}: no wall rectangles")
    seg_m = np.array(lines, dtype=np.float64)
    seg_px = np.stack([seg_m[..., 0] * scale, -seg_m[..., 1] * scale], axis=-1)
    return _traced(src, image, seg_px, 1.0 / float(scale), (), clip)


def wall_thicknesses(tw: TracedWalls, min_m: float = 0.1, max_m: float = 0.8) -> FloatArray:
    """Each traced wall's thickness (metres), read from the drawing's ink across its centre line: the median
    over the wall of twice the distance from the centre line to the ink's edge (to the paper around a filled wall,
    to the ink around a wall drawn as two lines), clipped to ``min_m`` .. ``max_m``."""
    import cv2

    from plan2pcd.io.images import read_drawing

    grey = read_drawing(tw.drawing)
    _, ink = cv2.threshold(grey, 0, 255, cv2.THRESH_BINARY_INV + cv2.THRESH_OTSU)
    to_paper = cv2.distanceTransform(ink, cv2.DIST_L2, 5)  # on ink: the distance to the paper
    to_ink = cv2.distanceTransform(255 - ink, cv2.DIST_L2, 5)  # on paper: the distance to the ink
    h, w = ink.shape
    out = np.empty(len(tw.segments_px), dtype=np.float64)
    for k, ((u0, v0), (u1, v1)) in enumerate(tw.segments_px):
        t = np.linspace(0.1, 0.9, max(2, int(math.hypot(u1 - u0, v1 - v0))))  # the wall's middle, not its ends
        u = np.clip(np.round(u0 + (u1 - u0) * t).astype(np.int64), 0, w - 1)
        v = np.clip(np.round(v0 + (v1 - v0) * t).astype(np.int64), 0, h - 1)
        half = np.where(ink[v, u] > 0, to_paper[v, u], to_ink[v, u])
        out[k] = np.clip(2.0 * float(np.median(half)) * tw.metres_per_pixel, min_m, max_m)
    return out


def traced_scene(tw: TracedWalls, height_m: float = 3.0) -> Scene:
    """The building the tracing describes, as a simulation scene: every traced wall a box along its centre line,
    as thick as :func:`wall_thicknesses` reads it, from 0 to ``height_m``, over a floor (a
    :class:`plan2pcd.simulation.scene.Scene` of triangles, in the map frame of the tracing)."""
    from plan2pcd.simulation.scene import Scene, SceneTriangles

    verts, faces = [], []
    quad = np.array([[0, 1, 2], [0, 2, 3]])
    sides = np.array([(0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7), (0, 3, 2, 1), (4, 5, 6, 7)])
    box = np.concatenate([s[quad] for s in sides])  # 12 triangles over corners 0-3 (bottom) and 4-7 (top)
    for (a, b), t in zip(tw.segments, wall_thicknesses(tw), strict=True):
        length = float(np.hypot(*(b - a)))
        if length < 1e-6:
            continue
        n = np.array([a[1] - b[1], b[0] - a[0]]) / length * t / 2
        ring = np.array([a - n, b - n, b + n, a + n])
        verts.append(np.concatenate([np.column_stack([ring, np.full(4, z)]) for z in (0.0, height_m)]))
        faces.append(box + 8 * (len(verts) - 1))
    if not verts:
        raise InputError(f"{tw.source}: no traced wall to build a scene of")
    return Scene(triangles=[SceneTriangles(vertices_m=np.concatenate(verts), faces=np.concatenate(faces),
                                           name="traced walls")])  # fmt: skip
