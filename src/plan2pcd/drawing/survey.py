"""``--walls survey``: the map a LiDAR would make of the drawing's own extruded model.

A map made the paper's way holds surfaces no LiDAR sees (both faces of every wall, the inside of filled walls)
and lacks the floor, so NDT's voxel Gaussians sit off the surfaces that scans hit. Here the drawing's walls are
extruded to the recipe's height over a floor (and under a ceiling when one is given), a virtual LiDAR is placed
on a grid of poses in the building's free space, and the points its rays hit are voxel filtered to the gap.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numba
import numpy as np
import numpy.typing as npt
from scipy import ndimage

from plan2pcd.drawing.extrude import interior_cells, without_pockets
from plan2pcd.errors import DrawingError
from plan2pcd.geometry.calibration import PixelToMap
from plan2pcd.geometry.transforms import matrix_from_xyzrpy
from plan2pcd.localization.ndt import voxel_filter
from plan2pcd.recipe.model import BuildRecipe
from plan2pcd.simulation.lidar import load_lidar
from plan2pcd.simulation.raycast import Raycaster
from plan2pcd.simulation.scene import box_mesh as _box_mesh
from plan2pcd.validation import revised

FloatArray = npt.NDArray[np.float64]
MODEL_CELL_M = 0.05  # the extruded model's resolution


Spans = Sequence[tuple[float, float]]
Model = tuple[FloatArray, npt.NDArray[np.int64], FloatArray, float]
Triangles = tuple[FloatArray, npt.NDArray[np.int64]]  # (n, 3) vertices in map metres, (m, 3) faces


Layers = list[tuple[npt.NDArray[np.uint8], Spans]]


def model_grid(mask: npt.NDArray[np.uint8], to_map: PixelToMap, z0: float, z1: float,
               parts: Sequence[tuple[npt.NDArray[np.uint8], Spans]] = (),
               ) -> tuple[Layers, FloatArray, int]:  # fmt: skip
    """The occupancy grid of :func:`wall_model` (cells of ``cell`` pixels, returned too) and its layers: the
    walls' cells from ``z0`` to ``z1``, then each part's cells (those not already wall) with its height ranges."""
    mpp = to_map.metres_per_pixel
    cell = max(1, round(MODEL_CELL_M / mpp))
    h, w = mask.shape
    gh, gw = -(-h // cell), -(-w // cell)

    def cells(m: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
        padded = np.zeros((gh * cell, gw * cell), dtype=np.uint8)
        padded[:h, :w] = m
        return np.asarray(padded.reshape(gh, cell, gw, cell).max(axis=(1, 3)), dtype=np.uint8)

    occ = cells(mask)
    layers: Layers = [(occ.copy(), [(z0, z1)])]
    for part, spans in parts:
        layer = cells(part) & (1 - occ)  # a cell of wall stays wall to the top
        layers.append((layer, list(spans)))
        occ = occ | layer
    return layers, occ.astype(np.float64), cell


def wall_model(mask: npt.NDArray[np.uint8], to_map: PixelToMap, offset: tuple[int, int], z0: float, z1: float,
               ceiling: float | None, parts: Sequence[tuple[npt.NDArray[np.uint8], Spans]] = ()) -> Model:  # fmt: skip
    """Triangles of the walls (runs of wall cells along rows, extruded from ``z0`` to ``z1``), the floor and
    the ceiling; also the occupancy grid (cells of ``cell`` pixels) the model was made from. ``parts`` are the
    ink of other classes (a mask beside ``mask``) with the height ranges each fills: a counter to 0.8 m, a window
    as wall below its sill and above its head; the occupancy grid holds them too."""
    layers, occ, cell = model_grid(mask, to_map, z0, z1, parts)
    v, f = _layer_mesh(layers, cell, to_map, offset, (mask.shape[1], mask.shape[0]), z0, ceiling)
    return v, f, occ, float(cell)


def _layer_mesh(layers: Layers, cell: int, to_map: PixelToMap, offset: tuple[int, int], size: tuple[int, int],
                z0: float, ceiling: float | None) -> Triangles:  # fmt: skip
    """The layers' cells as boxes (runs along rows) over their height ranges, with the floor and the ceiling."""
    verts, faces = [], []
    n = 0
    for layer, spans in layers:
        for r in range(layer.shape[0]):
            row = np.concatenate([[0], layer[r], [0]]).astype(np.int8)
            edges = np.flatnonzero(np.diff(row))
            for a, b in zip(edges[::2], edges[1::2], strict=True):
                for za, zb in spans:
                    if zb <= za:
                        continue
                    v, f = _box_mesh(a * cell, r * cell, za, b * cell, (r + 1) * cell, zb)
                    verts.append(v)
                    faces.append(f + n)
                    n += len(v)
    if not verts:
        raise DrawingError("no walls to survey")
    v = np.concatenate(verts)
    uv = v[:, :2] + np.asarray(offset, dtype=np.float64)
    v[:, :2] = to_map.apply(uv)
    f = np.concatenate(faces)
    # The floor and the ceiling: one slab each over the drawing's extent (and a margin).
    return with_slabs((v, f), to_map, offset, size, z0, ceiling)


def with_slabs(model: Triangles, to_map: PixelToMap, offset: tuple[int, int], size: tuple[int, int], z0: float,
               ceiling: float | None) -> Triangles:  # fmt: skip
    """The triangles with the floor and the ceiling added: one slab each over the drawing's extent (``size``:
    width, height in pixels) and a margin."""
    v, f = model
    w, h = size
    corners = to_map.apply(np.array([[0, 0], [w, 0], [w, h], [0, h]], dtype=np.float64) + np.asarray(offset))
    lo, hi = corners.min(axis=0) - 5.0, corners.max(axis=0) + 5.0
    slabs = [(z0 - 0.05, z0)] + ([(ceiling, ceiling + 0.05)] if ceiling is not None else [])
    for za, zb in slabs:
        bv, bf = _box_mesh(lo[0], lo[1], za, hi[0], hi[1], zb)
        f = np.concatenate([f, bf + len(v)])
        v = np.concatenate([v, bv])
    return v, f


class SurveyNotTried(DrawingError):
    """A survey left untried: larger than its caller's budget."""


@dataclass
class SurveyPlan:
    """Where the virtual LiDAR goes: the free space it surveys, the rooms in it, and the poses."""

    poses_xy: FloatArray  # (P, 2) map metres
    inside: npt.NDArray[np.bool_]  # free cells surveyed (grid of the model)
    enclosed: npt.NDArray[np.bool_]  # free cells a survey should see: enclosed by the walls, or surveyed
    rooms: npt.NDArray[np.int32]  # room label of each inside cell (0: not inside)
    room_count: int
    rooms_without_pose: list[int]  # labels of rooms too small or narrow for a pose


def _rooms(inside: npt.NDArray[np.bool_], dist_m: FloatArray, door_m: float) -> tuple[npt.NDArray[np.int32], int]:
    """Rooms of the free space: what stays connected once openings up to ``door_m`` wide are cut (cells nearer
    than half of it to a wall are left out), each cell then given to the room of its nearest core cell."""
    core = (inside & (dist_m > door_m / 2)).astype(np.uint8)
    count, labels = cv2.connectedComponents(core, connectivity=4)
    if count <= 1:  # nothing wider than a door: the whole free space is one room
        return inside.astype(np.int32), int(inside.any())

    _, (iy, ix) = ndimage.distance_transform_edt(core == 0, return_indices=True)
    rooms = np.where(inside, labels[iy, ix], 0).astype(np.int32)
    return rooms, count - 1


def survey_plan(occ: FloatArray, cell_px: float, to_map: PixelToMap, offset: tuple[int, int], spacing_m: float,
                clearance_m: float, close_m: float, seeds_m: list[tuple[float, float]] | None = None,
                door_m: float = 1.0, min_clearance_m: float = 0.25,
                min_room_m2: float = 1.0) -> SurveyPlan:  # fmt: skip
    """LiDAR poses on a grid in the building's free space, ``clearance_m`` from any wall, and one more in every
    room the grid misses (at the room's point farthest from its walls, if that is ``min_clearance_m`` clear).

    With ``seeds_m`` (map points), the free space is the parts of the drawing's free space that hold a seed (an
    open plan, or one hall of several); otherwise everything the outside cannot reach once openings up to
    ``close_m`` are closed. Rooms are the parts of it joined by openings up to ``door_m`` wide. Enclosed pockets
    smaller than ``min_room_m2`` (inside symbols, letters, hatching) hold no robot: their faces are not counted
    as walls the survey must see."""
    occ8 = (occ > 0).astype(np.uint8)
    cell_m = cell_px * to_map.metres_per_pixel
    dist = cv2.distanceTransform((occ8 == 0).astype(np.uint8), cv2.DIST_L2, 5) * cell_m
    if seeds_m:
        _, labels = cv2.connectedComponents((occ8 == 0).astype(np.uint8), connectivity=4)
        uv = to_map.inverse(np.asarray(seeds_m, dtype=np.float64)) - np.asarray(offset, dtype=np.float64)
        ij = np.floor(uv / cell_px).astype(np.int64)
        ok = (ij[:, 0] >= 0) & (ij[:, 1] >= 0) & (ij[:, 0] < occ8.shape[1]) & (ij[:, 1] < occ8.shape[0])
        if not ok.all():
            bad = np.asarray(seeds_m)[~ok][0]
            raise DrawingError(f"survey seed ({bad[0]:g}, {bad[1]:g}) m lies outside the drawing")
        hit = labels[ij[:, 1], ij[:, 0]]
        if (hit == 0).any() or (occ8[ij[:, 1], ij[:, 0]] > 0).any():
            bad = np.asarray(seeds_m)[(hit == 0) | (occ8[ij[:, 1], ij[:, 0]] > 0)][0]
            raise DrawingError(f"survey seed ({bad[0]:g}, {bad[1]:g}) m lies in a wall")
        inside = np.isin(labels, hit)
        enclosed = inside | interior_cells(occ8, max(1, round(close_m / cell_m)))
    else:
        inside = enclosed = interior_cells(occ8, max(1, round(close_m / cell_m)))
    enclosed = without_pockets(enclosed, min_room_m2 / cell_m**2)
    rooms, count = _rooms(inside, dist, door_m)
    free = inside & (dist >= clearance_m)
    step = max(1, round(spacing_m / cell_m))
    rows, cols = np.nonzero(free)
    on_grid = (rows % step == step // 2) & (cols % step == step // 2)
    rows, cols = rows[on_grid], cols[on_grid]
    with_pose = set(np.unique(rooms[rows, cols]).tolist())
    missing = []
    for label in range(1, count + 1):
        if label in with_pose:
            continue
        room_dist = np.where(rooms == label, dist, 0.0)
        r, c = np.unravel_index(int(np.argmax(room_dist)), room_dist.shape)
        if room_dist[r, c] >= min_clearance_m:  # a small room: one pose where it is widest
            rows, cols = np.append(rows, r), np.append(cols, c)
        elif (rooms == label).any():
            missing.append(label)
    uv = (np.stack([cols, rows], axis=1) + 0.5) * cell_px + np.asarray(offset, dtype=np.float64)
    return SurveyPlan(to_map.apply(uv), inside, enclosed, rooms, count, missing)


def survey_poses(occ: FloatArray, cell_px: float, to_map: PixelToMap, offset: tuple[int, int], spacing_m: float,
                 clearance_m: float, close_m: float,
                 seeds_m: list[tuple[float, float]] | None = None) -> FloatArray:  # fmt: skip
    """(x, y) of the LiDAR poses of :func:`survey_plan`."""
    return survey_plan(occ, cell_px, to_map, offset, spacing_m, clearance_m, close_m, seeds_m).poses_xy


def wall_coverage(occ: FloatArray, inside: npt.NDArray[np.bool_], hit_cells: npt.NDArray[np.uint8]) -> float:
    """The share of wall faces that face the free space ``inside`` (wall cells with a 4-neighbour there) and
    have a ray hit within one cell; ``hit_cells``: 1 where a ray hit a wall (a grid like ``occ``)."""
    occ8 = (occ > 0).astype(np.uint8)
    near_inside = cv2.dilate(inside.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3)))
    faces = (occ8 > 0) & (near_inside > 0)
    if not faces.any():
        return 0.0
    seen = cv2.dilate(hit_cells, np.ones((3, 3), np.uint8))
    return float((faces & (seen > 0)).sum() / faces.sum())


@dataclass
class SurveyResult:
    """The survey map's points and how well the survey saw the drawing's walls."""

    points: FloatArray
    poses_xy: FloatArray
    coverage: float  # share of the wall faces around enclosed (or seeded) free space that rays hit
    rooms: int
    rooms_missed: list[dict[str, float]]  # rooms no pose could be placed in: centre (x, y) m and area m2
    figures: dict[str, Any]


@dataclass(frozen=True)
class CellCentres:
    """Where an occupancy grid's surfaces lie: at its occupied cells' centres on average (a cell is occupied where a
    beam ended in it), half a pixel behind the faces of the cells' extruded boxes that rays are cast at. ``grid``
    is the model's grid (rows and columns of cells of ``cell`` pixels, from the drawing's pixel ``offset``)."""

    grid: FloatArray
    cell: float
    to_map: PixelToMap
    offset: tuple[int, int]
    z_floor_m: float

    def move(self, hits: FloatArray, sensor: FloatArray | None = None) -> FloatArray:
        """Map points: those hit on the boxes' vertical faces moved half a pixel into their cells (``sensor``, where
        the rays came from, is not needed)."""
        origin = np.asarray(self.offset, dtype=np.float64)
        return _into_cells(hits, self.grid, self.cell, self.to_map, origin, self.z_floor_m)


@dataclass(frozen=True)
class InkFaces:
    """Where a drawing's surfaces lie: on the faces of its ink, within the cells of the model rays are cast at.

    The model's cells are ``cell`` pixels (``MODEL_CELL_M``), and a cell is solid when any of its pixels is ink,
    so its boxes' faces stand up to a cell in front of the ink's: half a cell (2.5 cm) on average, every wall of a
    room that much nearer. A hit on a box's vertical face is carried on along its ray, over the drawing's pixels
    (``ink``: 1 where any class's ink is, from the pixel ``offset``), to the first ink pixel; a ray that meets no
    ink within two cells keeps its hit (ink in a corner of the cell the ray only grazes), and so does a hit at one
    of the heights ``flat_z_m`` of the boxes' horizontal faces (a top lies on a cell's boundary only by chance)."""

    ink: npt.NDArray[np.uint8]
    cell: float
    to_map: PixelToMap
    offset: tuple[int, int]
    z_floor_m: float
    flat_z_m: tuple[float, ...] = ()  # the heights of the boxes' horizontal faces (tops, and bottoms above the floor)

    def move(self, hits: FloatArray, sensor: FloatArray) -> FloatArray:
        """Map points: the hits of rays from ``sensor`` (x, y, z) on the boxes' vertical faces carried on along their
        rays onto the ink."""
        out = np.empty_like(hits, dtype=np.float64)
        t = self.to_map
        a = math.radians(t.rotate_deg)
        _carry_onto_ink(np.ascontiguousarray(hits, dtype=np.float64), np.asarray(sensor, dtype=np.float64), self.ink,
                        float(self.cell), t.metres_per_pixel, float(t.origin_px[0]), float(t.origin_px[1]),
                        math.cos(a), math.sin(a), bool(t.rotate_deg), float(self.offset[0]), float(self.offset[1]),
                        self.z_floor_m + 1e-6, np.array(self.flat_z_m, dtype=np.float64), out)  # fmt: skip
        return out


@numba.njit(cache=True, nogil=True)
def _carry_onto_ink(hits: FloatArray, sensor: FloatArray, ink: npt.NDArray[np.uint8], cell: float, mpp: float,
                    ox: float, oy: float, cos_a: float, sin_a: float, rotated: bool, off_u: float, off_v: float,
                    z_floor: float, flat_z: FloatArray, out: FloatArray) -> None:  # fmt: skip
    # One pass over the hits, in the drawing's pixels (PixelToMap's inverse and apply, written out): a hit above
    # the floor that lies on a cell's face (within a hundredth of a pixel of a cell boundary) is carried on along
    # its ray from pixel to pixel, through every pixel the ray crosses (Amanatides and Woo's grid walk), to where it
    # enters the first ink pixel, at most two cells on; its height goes on along the ray too. A hit at the height of
    # a horizontal face (a box's top, or a bottom above the floor) stays: it may lie on a boundary by chance.
    h, w = ink.shape
    reach = 2.0 * cell
    sx, sy = sensor[0], sensor[1]
    if rotated:
        sx, sy = sensor[0] * cos_a + sensor[1] * sin_a, -sensor[0] * sin_a + sensor[1] * cos_a
    su, sv = sx / mpp + ox - off_u, oy - sy / mpp - off_v
    for i in range(len(hits)):
        x, y, z = hits[i, 0], hits[i, 1], hits[i, 2]
        out[i, 0], out[i, 1], out[i, 2] = x, y, z
        if z <= z_floor:
            continue
        on_flat = False
        for zf in flat_z:
            on_flat = on_flat or abs(z - zf) < 1e-4
        if on_flat:
            continue
        px, py = x, y
        if rotated:
            px, py = x * cos_a + y * sin_a, -x * sin_a + y * cos_a
        u, v = px / mpp + ox - off_u, oy - py / mpp - off_v
        gu, gv = u / cell, v / cell
        if abs(gu - math.floor(gu + 0.5)) * cell >= 0.01 and abs(gv - math.floor(gv + 0.5)) * cell >= 0.01:
            continue  # not on a cell's vertical face
        du, dv = u - su, v - sv
        norm = math.sqrt(du * du + dv * dv)
        if norm == 0.0:
            continue
        du, dv = du / norm, dv / norm
        cx, cy = math.floor(u), math.floor(v)
        step_x, step_y = (1 if du > 0 else -1), (1 if dv > 0 else -1)
        next_x = ((cx + 1 if du > 0 else cx) - u) / du if du != 0.0 else np.inf  # the ray's t at the next column
        next_y = ((cy + 1 if dv > 0 else cy) - v) / dv if dv != 0.0 else np.inf
        dx = 1.0 / abs(du) if du != 0.0 else np.inf
        dy = 1.0 / abs(dv) if dv != 0.0 else np.inf
        t = 0.0
        while t <= reach:
            if 0 <= cx < w and 0 <= cy < h and ink[cy, cx]:
                break
            if next_x < next_y:
                t, next_x, cx = next_x, next_x + dx, cx + step_x
            else:
                t, next_y, cy = next_y, next_y + dy, cy + step_y
        if t > reach or t == 0.0:
            continue  # no ink within reach, or the hit is on the ink's face already
        mx, my = (u + du * t + off_u - ox) * mpp, (oy - (v + dv * t + off_v)) * mpp
        if rotated:
            mx, my = mx * cos_a - my * sin_a, mx * sin_a + my * cos_a
        flat = math.hypot(x - sensor[0], y - sensor[1])
        out[i, 0], out[i, 1] = mx, my
        if flat > 0.0:
            out[i, 2] = z + math.hypot(mx - x, my - y) * (z - sensor[2]) / flat


Surfaces = CellCentres | InkFaces  # where a model's surfaces lie when not on its boxes' faces


def ink_faces(mask: npt.NDArray[np.uint8], parts: Sequence[tuple[npt.NDArray[np.uint8], Spans]], cell: float,
              to_map: PixelToMap, offset: tuple[int, int], z_floor_m: float, z_top_m: float,
              ceiling_m: float | None = None) -> InkFaces:
    """The :class:`InkFaces` of the model :func:`wall_model` makes of ``mask`` (walls from ``z_floor_m`` to
    ``z_top_m``) and ``parts``, under a ceiling at ``ceiling_m`` if any."""
    ink = mask
    flat = {float(z_top_m)} | ({float(ceiling_m)} if ceiling_m is not None else set())
    for part, spans in parts:
        ink = np.maximum(ink, part)
        flat |= {float(z) for span in spans for z in span if z > z_floor_m}
    return InkFaces(np.ascontiguousarray(ink, dtype=np.uint8), cell, to_map, offset, z_floor_m, tuple(sorted(flat)))


def _into_cells(hits: FloatArray, occ: FloatArray, cell: float, to_map: PixelToMap, origin: FloatArray,
                z_floor: float) -> FloatArray:  # fmt: skip
    """``hits`` with those on the vertical faces of the model's cells (``cell`` pixels; ``occ`` the grid, rows and
    columns of cells) moved half a pixel across the face, into the occupied cell. Hits on the floor, on tops of
    boxes and off every face stay."""
    out = hits.copy()
    walls = np.flatnonzero(hits[:, 2] > z_floor + 1e-6)
    uv = to_map.inverse(hits[walls, :2]) - origin  # pixels of the mask
    g = uv / cell
    for axis in (0, 1):  # faces across u (between columns of cells), then across v (between rows)
        grid = occ if axis == 0 else occ.T  # grid[the other coordinate's cell, this axis's cell]
        boundary = np.round(g[:, axis]).astype(np.int64)
        on_face = np.abs(g[:, axis] - boundary) * cell < 0.01
        other = np.clip(np.floor(g[:, 1 - axis]).astype(np.int64), 0, grid.shape[0] - 1)
        n = grid.shape[1]
        after, before = ((k >= 0) & (k < n) & (grid[other, np.clip(k, 0, n - 1)] > 0) for k in (boundary, boundary - 1))
        uv[:, axis] += np.where(on_face & after & ~before, 0.5, np.where(on_face & before & ~after, -0.5, 0.0))
    out[walls, :2] = to_map.apply(uv + origin)
    return out


def survey_points(
    mask: npt.NDArray[np.uint8], to_map: PixelToMap, offset: tuple[int, int], recipe: BuildRecipe,
    parts: Sequence[tuple[npt.NDArray[np.uint8], Spans]] = (), triangles: Triangles | None = None,
    max_poses: int | None = None, cell_centred: bool = False,
) -> SurveyResult:
    """The survey map's points and what was measured making them (``parts``: ink of other classes and their
    height ranges, as :func:`wall_model` takes them; ``triangles``: the walls' exact faces in map metres, cast
    against instead of the ink's extruded cells, as a drawing of geometry has them). A survey that saw less than
    the recipe's ``survey_min_coverage`` of the walls stops with a :class:`DrawingError` unless
    ``survey_accept_partial``; one that would cast from more than ``max_poses`` poses, with
    :class:`SurveyNotTried` before any ray.

    ``cell_centred``: the mask is an occupancy grid, whose cell is occupied where a beam ended in it, so that the
    surface lies at the cells' centres on average rather than at their edges (as ink drawn to a wall's faces
    does): the hits on the model's faces are moved half a pixel into their cells. Otherwise, without
    ``triangles``, the hits on the faces of the ink's cells are carried on to the ink (:class:`InkFaces`)."""
    s, e = recipe.sampling, recipe.extrusion
    layers, occ, cell_px = model_grid(mask, to_map, e.z_min_m, e.height_m, parts)
    cell = float(cell_px)
    plan = survey_plan(occ, cell, to_map, offset, s.survey_spacing_m, s.survey_clearance_m, s.survey_close_m,
                       s.survey_seeds_m)  # fmt: skip
    xy = plan.poses_xy
    if len(xy) == 0:
        raise DrawingError(
            f"no free space {s.survey_clearance_m:g} m from the walls inside the building to survey from "
            "(an open plan? give a point of it with --survey-seed X,Y; or lower the clearance or the spacing)"
        )
    if max_poses is not None and len(xy) > max_poses:
        raise SurveyNotTried(f"it would cast from {len(xy):,} poses, more than the {max_poses:,} that keep a build in "
                             "seconds")  # fmt: skip
    size = (mask.shape[1], mask.shape[0])
    onto_ink = None
    if triangles is not None:
        v, f = with_slabs(triangles, to_map, offset, size, e.z_min_m, e.ceiling_m)
    else:
        v, f = _layer_mesh(layers, cell_px, to_map, offset, size, e.z_min_m, e.ceiling_m)
        if not cell_centred:
            onto_ink = ink_faces(mask, parts, cell, to_map, offset, e.z_min_m, e.height_m, e.ceiling_m).move
    lidar = revised(load_lidar(s.survey_lidar), range_noise_m=0.0)
    rc = Raycaster((v, f), lidar)
    z = e.z_min_m + s.survey_height_m
    poses = [matrix_from_xyzrpy(x, y, z, 0.0, 0.0, 0.0) for x, y in xy]
    rng = np.random.default_rng(s.seed)
    # Scan by scan, so that no array holds every ray at once (the airport's survey casts 61 million): the points
    # below the walls' top, and the cells of the model whose walls they hit (for the coverage).
    kept: list[FloatArray] = []
    hit_cells = np.zeros(occ.shape, dtype=np.uint8)
    h, w = occ.shape
    origin = np.asarray(offset, dtype=np.float64)
    for (x, y), (scan, _) in zip(xy, rc.scans(poses, rng, moved=onto_ink), strict=True):
        pts = scan.astype(np.float64)
        pts += (x, y, z)  # the pose is a translation: the same numbers as transforming by its matrix
        kept.append(pts[pts[:, 2] <= e.height_m + 1e-6])  # nothing above the walls (no ceiling: nothing there)
        on_walls = pts[(pts[:, 2] > e.z_min_m + 0.05) & (pts[:, 2] < e.height_m - 0.05)]
        rc_cells = np.floor((to_map.inverse(on_walls[:, :2]) - origin)[:, ::-1] / cell).astype(np.int64)
        ok = (rc_cells[:, 0] >= 0) & (rc_cells[:, 1] >= 0) & (rc_cells[:, 0] < h) & (rc_cells[:, 1] < w)
        hit_cells[rc_cells[ok, 0], rc_cells[ok, 1]] = 1
    rays_hit = sum(len(k) for k in kept)
    coverage = wall_coverage(occ, plan.enclosed, hit_cells)
    cell_m = cell * to_map.metres_per_pixel
    missed = []
    for label in plan.rooms_without_pose:
        rr, cc = np.nonzero(plan.rooms == label)
        centre = to_map.apply(np.array([[cc.mean() + 0.5, rr.mean() + 0.5]]) * cell + np.asarray(offset))[0]
        missed.append({"x": round(float(centre[0]), 2), "y": round(float(centre[1]), 2),
                       "area_m2": round(len(rr) * cell_m**2, 2)})  # fmt: skip
    figures = {"survey_poses": len(poses), "model_triangles": len(f), "rays_hit": rays_hit,
               "survey_rooms": plan.room_count, "survey_coverage": round(coverage, 4),
               "survey_rooms_missed": missed, "survey_partial_accepted": False}  # fmt: skip
    if coverage < s.survey_min_coverage:
        where = ""
        if missed:
            where = f"; {len(missed)} room(s) too small for a pose, the largest near ({missed[0]['x']:g}, " \
                    f"{missed[0]['y']:g}) m"  # fmt: skip
        if not s.survey_accept_partial:
            raise DrawingError(
                f"the survey saw {coverage:.0%} of the walls around the building's free space (at least "
                f"{s.survey_min_coverage:.0%} expected){where}: give a point of the missing part with "
                "--survey-seed X,Y (or a smaller --survey-spacing or --survey-clearance), or --accept-partial "
                "to build the partial map"
            )
        figures["survey_partial_accepted"] = True
    # filtered only once the survey is known to be used: the filter is the longest step, and a refusal (as
    # --walls auto meets on most open drawings) need not wait for it
    hits = np.concatenate(kept) if kept else np.empty((0, 3))
    if cell_centred:
        hits = CellCentres(occ, cell, to_map, offset, e.z_min_m).move(hits)
    out = voxel_filter(hits, s.gap_m)
    return SurveyResult(out, xy, coverage, plan.room_count, missed, figures)
