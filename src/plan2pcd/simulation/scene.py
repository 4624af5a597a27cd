"""The true building, for simulation: a scene (YAML) and its solids as triangles.

The scene is what the drawing describes plus what it does not: walls extruded to their real heights, the
floor (and a ceiling), machines, shelving, stairways with open space below the flight, meshes such as
tablet scans, and triangles given directly (a Gazebo world's models: :mod:`plan2pcd.simulation.gazebo`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import numpy as np
import numpy.typing as npt
from pydantic import AfterValidator, ConfigDict, Field, field_validator, model_validator

from plan2pcd.errors import InputError
from plan2pcd.geometry.transforms import matrix_from_xyzrpy
from plan2pcd.io.console import native_output
from plan2pcd.io.scans import _to_z_up
from plan2pcd.modes import LengthUnit, UpAxis
from plan2pcd.simulation.base import FloatArray, SimModel, load_model
from plan2pcd.validation import revised

Solid = tuple[float, float, float, float, float, float]  # an axis-aligned box: x0, y0, z0, x1, y1, z1


def _rect_ok(r: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    if not (r[2] > r[0] and r[3] > r[1]):
        raise ValueError(f"expected X0,Y0,X1,Y1 with X1 > X0 and Y1 > Y0, got {list(r)}")
    return r


def _direction_ok(d: str) -> str:
    if d not in ("+x", "-x", "+y", "-y"):
        raise ValueError(f"expected +x, -x, +y or -y, got {d!r}")
    return d


Rect = Annotated[tuple[float, float, float, float], AfterValidator(_rect_ok)]  # X0, Y0, X1, Y1 in metres


class Wall(SimModel):
    rect_m: Rect
    height_m: Annotated[float, Field(gt=0)] = 3.0
    name: str = ""


class Box(SimModel):
    """A machine or any block standing on the floor (or from ``z0_m``)."""

    rect_m: Rect
    height_m: Annotated[float, Field(gt=0)]
    z0_m: float = 0.0
    name: str = ""


class Shelving(SimModel):
    """Shelving: four posts and ``levels`` boards; open between them."""

    rect_m: Rect
    height_m: Annotated[float, Field(gt=0)]
    levels: Annotated[int, Field(ge=1)] = 4
    name: str = ""


class Stairway(SimModel):
    """A straight flight of ``steps`` treads rising ``rise_m`` in ``direction``, open below the flight."""

    rect_m: Rect
    steps: Annotated[int, Field(ge=1)]
    rise_m: Annotated[float, Field(gt=0)]
    direction: Annotated[str, AfterValidator(_direction_ok)] = "+x"
    tread_thickness_m: Annotated[float, Field(gt=0)] = 0.15
    name: str = ""


class PlacedMesh(SimModel):
    """A mesh or scan file (OBJ, PLY ...) placed at (x, y, z, yaw in degrees)."""

    path: Path
    units: LengthUnit = LengthUnit.M
    up: UpAxis = UpAxis.Z
    pose: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)


class SceneTriangles(SimModel):
    """Triangles given directly: ``vertices_m`` ``(N, 3)`` in metres in the map frame (z up), ``faces``
    ``(M, 3)`` indices into them. Made in Python (a Gazebo world's models, a mesh built by code); a YAML scene
    may list small ones as nested lists."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, arbitrary_types_allowed=True)

    vertices_m: FloatArray
    faces: npt.NDArray[np.int64]
    name: str = ""

    @field_validator("vertices_m", mode="before")
    @classmethod
    def _vertices(cls, v: object) -> FloatArray:
        try:
            arr = np.array(v, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError("expected vertices as an (N, 3) array of numbers") from None
        if arr.ndim != 2 or arr.shape[1] != 3:
            raise ValueError(f"expected vertices as an (N, 3) array, got shape {arr.shape}")
        if not np.isfinite(arr).all():
            raise ValueError("expected finite vertex coordinates, got NaN or infinity")
        return arr

    @field_validator("faces", mode="before")
    @classmethod
    def _faces(cls, f: object) -> npt.NDArray[np.int64]:
        try:
            arr = np.array(f)
        except (TypeError, ValueError):
            raise ValueError("expected faces as an (M, 3) array of vertex indices") from None
        if arr.size == 0:
            arr = arr.reshape(0, 3)
        if arr.ndim != 2 or arr.shape[1] != 3 or not (np.issubdtype(arr.dtype, np.integer) or arr.size == 0):
            raise ValueError(f"expected faces as an (M, 3) array of vertex indices, got shape {arr.shape} "
                             f"of {arr.dtype}")  # fmt: skip
        return arr.astype(np.int64)

    @model_validator(mode="after")
    def _indices(self) -> SceneTriangles:
        if len(self.faces) and (self.faces.min() < 0 or self.faces.max() >= len(self.vertices_m)):
            raise ValueError(f"expected face indices from 0 to {len(self.vertices_m) - 1}, got "
                             f"{self.faces.min()}..{self.faces.max()}")  # fmt: skip
        return self


class Scene(SimModel):
    """The true building, for simulation."""

    walls: list[Wall] = Field(default_factory=list)
    floor: bool = True
    ceiling_m: Annotated[float, Field(gt=0)] | None = None
    boxes: list[Box] = Field(default_factory=list)
    shelving: list[Shelving] = Field(default_factory=list)
    stairways: list[Stairway] = Field(default_factory=list)
    meshes: list[PlacedMesh] = Field(default_factory=list)
    triangles: list[SceneTriangles] = Field(default_factory=list)
    test_points: dict[str, tuple[float, float, float]] = Field(default_factory=dict)  # name: (x, y, yaw in degrees)


def load_scene(path: str | Path) -> Scene:
    """A scene YAML, validated; the paths of its meshes are taken from the YAML's folder and must exist."""
    path = Path(path)
    scene = load_model(Scene, path, "scene")
    meshes = [m if m.path.is_absolute() else revised(m, path=path.parent / m.path) for m in scene.meshes]
    scene = revised(scene, f"{path}: invalid scene: ", meshes=meshes)
    for m in scene.meshes:
        if not m.path.is_file():
            raise InputError(f"{path}: the scene's mesh {m.path} does not exist")
    return scene


# ---------------------------------------------------------------------------------------------- geometry


def box_mesh(
    x0: float, y0: float, z0: float, x1: float, y1: float, z1: float
) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """The 8 vertices and 12 triangles (outward facing) of an axis-aligned box."""
    v = np.array([[x, y, z] for z in (z0, z1) for y in (y0, y1) for x in (x0, x1)], dtype=np.float64)
    f = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4], [2, 6, 3], [3, 6, 7],
                  [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]], dtype=np.int64)  # fmt: skip
    return v, f


def scene_boxes(scene: Scene) -> list[Solid]:
    """Every solid of the scene (but meshes) as an axis-aligned box (x0, y0, z0, x1, y1, z1)."""
    out = [(w.rect_m[0], w.rect_m[1], 0.0, w.rect_m[2], w.rect_m[3], w.height_m) for w in scene.walls]
    out += [(b.rect_m[0], b.rect_m[1], b.z0_m, b.rect_m[2], b.rect_m[3], b.z0_m + b.height_m) for b in scene.boxes]
    for s in scene.shelving:
        x0, y0, x1, y1 = s.rect_m
        p = 0.08
        for cx, cy in ((x0, y0), (x1 - p, y0), (x0, y1 - p), (x1 - p, y1 - p)):
            out.append((cx, cy, 0.0, cx + p, cy + p, s.height_m))
        for k in range(s.levels):
            z = 0.15 + (s.height_m - 0.15) * k / max(1, s.levels - 1)
            out.append((x0, y0, z - 0.03, x1, y1, z))
    for st in scene.stairways:
        x0, y0, x1, y1 = st.rect_m
        along_x = st.direction in ("+x", "-x")
        length = (x1 - x0) if along_x else (y1 - y0)
        for k in range(st.steps):
            top = st.rise_m * (k + 1) / st.steps
            a = length * k / st.steps
            b = length * (k + 1) / st.steps
            if st.direction in ("-x", "-y"):
                a, b = length - b, length - a
            z0 = max(0.0, top - st.tread_thickness_m)
            if along_x:
                out.append((x0 + a, y0, z0, x0 + b, y1, top))
            else:
                out.append((x0, y0 + a, z0, x1, y0 + b, top))
    return out


def scene_triangles(scene: Scene, pad_m: float = 5.0) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """The scene as one triangle mesh (vertices, faces): boxes, floor, ceiling, placed meshes and triangles.
    The floor and ceiling reach ``pad_m`` beyond the boxes and the given triangles."""
    verts: list[FloatArray] = []
    faces: list[npt.NDArray[np.int64]] = []
    n = 0

    def add(v: FloatArray, f: npt.NDArray[np.int64]) -> None:
        nonlocal n
        verts.append(v)
        faces.append(f + n)
        n += len(v)

    boxes = scene_boxes(scene)
    for b in boxes:
        add(*box_mesh(*b))
    corners = [np.array([b[:2], b[3:5]]) for b in boxes]
    corners += [t.vertices_m[:, :2] for t in scene.triangles if len(t.vertices_m)]
    if corners:
        arr = np.concatenate(corners)
        lo, hi = arr.min(axis=0) - pad_m, arr.max(axis=0) + pad_m
    else:
        lo, hi = np.array([-50.0, -50.0]), np.array([50.0, 50.0])
    if scene.floor:
        add(*box_mesh(lo[0], lo[1], -0.05, hi[0], hi[1], 0.0))
    if scene.ceiling_m is not None:
        add(*box_mesh(lo[0], lo[1], scene.ceiling_m, hi[0], hi[1], scene.ceiling_m + 0.05))
    for m in scene.meshes:
        v, f = read_placed_mesh(m)
        add(v, f)
    for t in scene.triangles:
        if len(t.faces):
            add(t.vertices_m, t.faces)
    if not verts:
        raise InputError("the scene has nothing in it: no walls, floor, objects or meshes")
    return np.concatenate(verts), np.concatenate(faces)


def read_placed_mesh(m: PlacedMesh) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """The mesh's vertices in the map frame (metres, z up, at its pose) and its faces."""
    # open3d (and the scan reader) are imported here, not at the top, so that importing this module stays fast.
    import open3d as o3d


    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error), native_output(stdout=True):
        mesh = o3d.io.read_triangle_mesh(m.path)
    v = np.asarray(mesh.vertices, dtype=np.float64) * m.units.metres
    f = np.asarray(mesh.triangles, dtype=np.int64)
    if len(f) == 0:
        raise InputError(f"{m.path}: the scene's mesh has no faces")
    v = _to_z_up(v, m.up)
    x, y, z, yaw = m.pose
    T_map_mesh = matrix_from_xyzrpy(x, y, z, 0, 0, math.radians(yaw))
    return v @ T_map_mesh[:3, :3].T + T_map_mesh[:3, 3], f
