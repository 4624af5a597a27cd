"""Reading a Gazebo world: the SDF ``.world`` file, the models it includes and their meshes, as triangles in
the world frame (metres, z up).

A world's models come inline (``<model>`` with links) or included (``<include><uri>model://NAME</uri>``, or
a ``<model>`` that wraps an ``<include>``); an included model is the folder NAME found on the model paths, with
its ``model.config`` naming the SDF file (``model.sdf`` when it has none). Every pose (``x y z roll pitch yaw``,
``R = Rz(yaw) Ry(pitch) Rx(roll)``) is composed down the tree: model, nested model, link, visual or collision.
An include's own ``<pose>`` takes the place of the included model's pose, as in Gazebo.

Meshes are read with trimesh (Collada through pycollada; STL, OBJ and PLY natively). A Collada file's
``<unit meter="0.01">`` scales it to metres, its ``<up_axis>Y_UP`` is turned to z up, and the transforms of
its nodes are applied (trimesh's scene graph); the SDF ``<scale>`` applies after, in metres, as in Gazebo.
Boxes, cylinders and spheres become triangles too; an infinite ``<plane>`` cannot, and is listed among the
model's ``skipped`` shapes (a scene's own floor stands in for a ground plane).
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from plan2pcd.errors import InputError
from plan2pcd.geometry.transforms import matrix_from_xyzrpy
from plan2pcd.modes import GazeboGeometry
from plan2pcd.validation import finite_numbers

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
Triangles = tuple[FloatArray, IntArray]

_EMPTY: Triangles = (np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))


@dataclass(frozen=True)
class GazeboModel:
    """One model of the world (a top-level ``<model>`` or ``<include>``): its name in the world, the URI it
    was included from (empty for an inline model), its pose in the world and its triangles in the world frame."""

    name: str
    uri: str
    T_world_model: FloatArray
    vertices_m: FloatArray
    faces: IntArray
    skipped: tuple[str, ...] = ()  # shapes that have no triangles: "plane in link/visual", ...

    @property
    def bounds_m(self) -> FloatArray:
        """``(2, 3)``: the lowest and highest x, y, z of its vertices (NaN when it has none)."""
        if len(self.vertices_m) == 0:
            return np.full((2, 3), np.nan)
        return np.stack([self.vertices_m.min(axis=0), self.vertices_m.max(axis=0)])


@dataclass(frozen=True)
class GazeboWorld:
    """A world read from its SDF file: its models in the order the file gives them."""

    path: Path
    name: str
    models: list[GazeboModel] = field(default_factory=list)


def default_model_paths(world_path: str | Path) -> list[Path]:
    """Where ``model://NAME`` is looked for when no model paths are given: the folders of the environment's
    ``GAZEBO_MODEL_PATH`` (then ``GZ_SIM_RESOURCE_PATH``), the world's folder, its ``models/`` and the
    ``models/`` beside it (the layout of most world packages: ``worlds/`` and ``models/`` side by side)."""
    here = Path(world_path).resolve().parent
    env = [os.environ.get(k, "") for k in ("GAZEBO_MODEL_PATH", "GZ_SIM_RESOURCE_PATH")]
    paths = [Path(p) for e in env for p in e.split(os.pathsep) if p]
    return [*paths, here, here / "models", here.parent / "models"]


def read_gazebo_world(
    path: str | Path,
    *,
    geometry: GazeboGeometry | str = GazeboGeometry.VISUAL,
    model_paths: Sequence[str | Path] | None = None,
) -> GazeboWorld:
    """The world's models with their triangles in the world frame (metres, z up).

    ``geometry`` picks the models' ``<visual>`` or ``<collision>`` shapes; ``model_paths`` are the folders
    holding the included models (:func:`default_model_paths` when None). A file that is not SDF XML, a model
    or mesh that cannot be found or read is one :class:`InputError`."""
    path = Path(path)
    try:
        kind = GazeboGeometry(geometry)
    except ValueError:
        names = " or ".join(g.value for g in GazeboGeometry)
        raise InputError(f"expected the Gazebo geometry {names}, got {geometry!r}") from None
    root = _parse_xml(path, "a Gazebo world (SDF XML)")
    if root.tag != "sdf":
        raise InputError(f"{path}: expected a Gazebo world with an <sdf> root element, got <{root.tag}>")
    world = root.find("world")
    if world is None:
        raise InputError(f"{path}: expected a <world> element in the SDF file, found none")
    paths = [Path(p) for p in model_paths] if model_paths is not None else default_model_paths(path)
    reader = _Reader(path, kind, paths)
    models: list[GazeboModel] = []
    for child in world:
        if child.tag == "model":
            models.append(reader.top_model(child))
        elif child.tag == "include":
            models.append(reader.top_include(child))
    return GazeboWorld(path, world.get("name", ""), models)


def read_mesh_file(path: str | Path) -> Triangles:
    """A mesh file's triangles in metres, z up: Collada's unit and up axis and its node transforms applied."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"mesh not found: {path}")
    try:
        import trimesh
    except ImportError:  # pragma: no cover - depends on the installation
        raise InputError("reading Gazebo meshes needs trimesh and pycollada: pip install 'plan2pcd[gazebo]'") from None
    collada = path.suffix.lower() == ".dae"
    unit_m, up = _collada_asset(path) if collada else (1.0, "Z_UP")
    try:
        scene: Any = trimesh.load(str(path), force="scene", process=False)
    except ImportError:  # pragma: no cover - depends on the installation
        raise InputError("reading Collada meshes needs pycollada: pip install 'plan2pcd[gazebo]'") from None
    except Exception as exc:  # trimesh and pycollada raise many kinds; each is this file's fault
        raise InputError(f"{path}: unreadable mesh ({type(exc).__name__}: {_one_line(exc)})") from None
    verts: list[FloatArray] = []
    faces: list[IntArray] = []
    n = 0
    for node in scene.graph.nodes_geometry:
        T_file_node, geom_name = scene.graph[node]
        geom = scene.geometry[geom_name]
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue  # lines and points of a drawing have no surface to hit
        v = np.asarray(geom.vertices, dtype=np.float64) @ T_file_node[:3, :3].T + T_file_node[:3, 3]
        verts.append(v)
        faces.append(np.asarray(geom.faces, dtype=np.int64) + n)
        n += len(v)
    if not verts:
        raise InputError(f"{path}: the mesh has no triangles")
    v = np.concatenate(verts) * unit_m
    if up == "Y_UP":  # y up, right-handed, to z up: (x, y, z) -> (x, -z, y)
        v = np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)
    if not np.isfinite(v).all():
        raise InputError(f"{path}: the mesh has vertices that are not finite numbers")
    return v, np.concatenate(faces)


# ---------------------------------------------------------------------------------------------- helpers


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or "no message"


def _parse_xml(path: Path, what: str) -> ET.Element:
    if not path.is_file():
        raise InputError(f"{what} not found: {path}")
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise InputError(f"{path}: expected {what}, got a file that is not XML ({_one_line(exc)})") from None
    except OSError as exc:
        raise InputError(f"{path}: unreadable ({exc.strerror or _one_line(exc)})") from None


def _collada_asset(path: Path) -> tuple[float, str]:
    """A Collada file's unit (metres per unit) and up axis, from its ``<asset>``."""
    root = _parse_xml(path, "a Collada mesh (XML)")
    unit = root.find("{*}asset/{*}unit")
    up_el = root.find("{*}asset/{*}up_axis")
    text = unit.get("meter", "1") if unit is not None else "1"
    try:
        unit_m = float(text)
    except ValueError:
        raise InputError(f"{path}: expected a number in <unit meter=...>, got {text!r}") from None
    if not (math.isfinite(unit_m) and unit_m > 0):
        raise InputError(f"{path}: expected a positive <unit meter=...>, got {unit_m}")
    up = (up_el.text or "").strip().upper() if up_el is not None else "Y_UP"  # Collada's default is Y_UP
    if up not in ("Y_UP", "Z_UP"):
        raise InputError(f"{path}: expected <up_axis> Y_UP or Z_UP, got {up!r}")
    return unit_m, up


def _floats(el: ET.Element | None, n: int, where: str, default: Sequence[float]) -> list[float]:
    if el is None or not (el.text or "").strip():
        return list(default)
    parts = (el.text or "").split()
    vals = finite_numbers(parts, n)
    if vals is None:
        raise InputError(f"{where}: expected {n} numbers in <{el.tag}>, got {' '.join(parts)!r}")
    return vals


def _pose(el: ET.Element, where: str) -> FloatArray:
    """The element's own ``<pose>`` as a 4x4 transform (identity when it has none)."""
    p = el.find("pose")
    if p is None:
        return np.eye(4)
    frame = p.get("relative_to") or p.get("frame") or ""
    if frame.strip():
        raise InputError(f"{where}: poses relative to a named frame ({frame!r}) are not supported; expected a pose "
                         "relative to the parent")  # fmt: skip
    x, y, z, r, pi, ya = _floats(p, 6, where, [0.0] * 6)
    if p.get("degrees", "").strip().lower() in ("true", "1"):
        r, pi, ya = (math.radians(a) for a in (r, pi, ya))
    return matrix_from_xyzrpy(x, y, z, r, pi, ya)


class _Reader:
    """Walks a world's tree; each mesh file is read once, however many models use it."""

    def __init__(self, world: Path, geometry: GazeboGeometry, model_paths: list[Path]) -> None:
        self.world = world
        self.geometry = geometry
        self.model_paths = model_paths
        self.meshes: dict[Path, Triangles] = {}

    # -- the world's models

    def top_model(self, el: ET.Element) -> GazeboModel:
        name = el.get("name", "")
        parts: list[Triangles] = []
        skipped: list[str] = []
        T = _pose(el, f"{self.world}: model {name!r}")
        uri = self.model(el, T, self.world.parent, name, parts, skipped)
        return self._made(name, uri, T, parts, skipped)

    def top_include(self, el: ET.Element) -> GazeboModel:
        parts: list[Triangles] = []
        skipped: list[str] = []
        name, uri, T = self.include(el, np.eye(4), parts, skipped, self.world.parent)
        return self._made(name, uri, T, parts, skipped)

    @staticmethod
    def _made(name: str, uri: str, T: FloatArray, parts: list[Triangles], skipped: list[str]) -> GazeboModel:
        v, f = _concatenate(parts)
        return GazeboModel(name, uri, T, v, f, tuple(skipped))

    def model(self, el: ET.Element, T_world_model: FloatArray, base: Path, name: str, parts: list[Triangles],
              skipped: list[str]) -> str:  # fmt: skip
        """Add a ``<model>``'s shapes (its pose already in ``T_world_model``); the URI of the first model it
        includes, if any."""
        uri = ""
        for child in el:
            if child.tag == "link":
                self.link(child, T_world_model, base, f"{name}/{child.get('name', '')}", parts, skipped)
            elif child.tag == "model":
                sub = child.get("name", "")
                T = T_world_model @ _pose(child, f"{self.world}: model {name}/{sub}")
                uri = self.model(child, T, base, f"{name}/{sub}", parts, skipped) or uri
            elif child.tag == "include":
                _, inc_uri, _ = self.include(child, T_world_model, parts, skipped, base)
                uri = uri or inc_uri
        return uri

    def include(self, el: ET.Element, T_world_parent: FloatArray, parts: list[Triangles], skipped: list[str],
                base: Path) -> tuple[str, str, FloatArray]:  # fmt: skip
        """Add an included model's shapes; its name, URI and pose in the world."""
        uri = (el.findtext("uri") or "").strip()
        where = f"{self.world}: include {uri!r}"
        if not uri:
            raise InputError(f"{self.world}: expected a <uri> in every <include>, found an empty one")
        folder = self.resolve(uri, base, where)
        if not folder.is_dir():
            raise InputError(f"{where}: expected a model folder, got the file {folder}")
        sdf = self.model_sdf(folder)
        root = _parse_xml(sdf, "a model's SDF file (XML)")
        m = root.find("model") if root.tag == "sdf" else None
        if m is None:
            raise InputError(f"{sdf}: expected <sdf><model>...</model></sdf>, found no model")
        name = (el.findtext("name") or "").strip() or m.get("name", "")
        own = el if el.find("pose") is not None else m  # the include's pose replaces the model's own
        T = T_world_parent @ _pose(own, f"{sdf}: model {name!r}")
        self.model(m, T, sdf.parent, name, parts, skipped)
        return name, uri, T

    @staticmethod
    def model_sdf(folder: Path) -> Path:
        config = folder / "model.config"
        name = "model.sdf"
        if config.is_file():
            sdfs = [s for s in _parse_xml(config, "a model.config (XML)").iter("sdf") if (s.text or "").strip()]
            if sdfs:  # the highest version the folder offers
                best = max(sdfs, key=lambda s: tuple(int(p) for p in s.get("version", "0").split(".") if p.isdigit()))
                name = (best.text or "").strip()
        sdf = folder / name
        if not sdf.is_file():
            raise InputError(f"{folder}: expected the model's SDF file {name}, found none")
        return sdf

    def resolve(self, uri: str, base: Path, where: str) -> Path:
        """A URI of a model or a mesh as a path: ``model://NAME/...`` on the model paths, ``file://`` as it
        is, anything else relative to the SDF file that names it."""
        if uri.startswith("model://"):
            rest = uri[len("model://") :].strip("/")
            name, _, inner = rest.partition("/")
            for folder in self.model_paths:
                if (folder / name).is_dir():
                    return folder / name / inner if inner else folder / name
            searched = ", ".join(str(p) for p in self.model_paths) or "none"
            raise InputError(f"{where}: model {name!r} not found in the model paths ({searched}): expected a "
                             f"folder {name} there (give the folder that holds it)")  # fmt: skip
        if uri.startswith("file://"):
            return Path(uri[len("file://") :])
        if "://" in uri:
            raise InputError(f"{where}: expected a model://, file:// or relative URI, got {uri!r}")
        return base / uri

    # -- links and their shapes

    def link(self, el: ET.Element, T_world_model: FloatArray, base: Path, name: str, parts: list[Triangles],
             skipped: list[str]) -> None:  # fmt: skip
        T_link = T_world_model @ _pose(el, f"{self.world}: link {name}")
        for shape in el.findall(self.geometry.value):
            where = f"{name}/{shape.get('name', '')}"
            T = T_link @ _pose(shape, f"{self.world}: {self.geometry.value} {where}")
            geom = shape.find("geometry")
            for g in geom if geom is not None else []:
                tri = self.shape(g, base, where, skipped)
                if tri is not None:
                    v, f = tri
                    parts.append((v @ T[:3, :3].T + T[:3, 3], f))

    def shape(self, g: ET.Element, base: Path, where: str, skipped: list[str]) -> Triangles | None:
        at = f"{self.world}: {g.tag} of {where}"
        if g.tag == "mesh":
            if g.find("submesh") is not None:
                raise InputError(f"{at}: <submesh> is not supported; expected a whole mesh")
            uri = (g.findtext("uri") or "").strip()
            if not uri:
                raise InputError(f"{at}: expected a <uri> in the <mesh>, found none")
            path = self.resolve(uri, base, at)
            if not path.is_file():
                raise InputError(f"{at}: the mesh {uri} does not exist (looked for {path})")
            if path not in self.meshes:
                self.meshes[path] = read_mesh_file(path)
            v, f = self.meshes[path]
            sx, sy, sz = _floats(g.find("scale"), 3, at, (1.0, 1.0, 1.0))
            return v * np.array([sx, sy, sz]), f
        if g.tag == "box":
            sx, sy, sz = _floats(g.find("size"), 3, at, (1.0, 1.0, 1.0))
            return _box(sx, sy, sz)
        if g.tag in ("cylinder", "sphere", "capsule"):
            import trimesh

            r = _floats(g.find("radius"), 1, at, (0.5,))[0]
            length = _floats(g.find("length"), 1, at, (1.0,))[0]
            prim: Any = (trimesh.creation.icosphere(subdivisions=2, radius=r) if g.tag == "sphere" else
                         trimesh.creation.cylinder(r, length, sections=32) if g.tag == "cylinder" else
                         trimesh.creation.capsule(length, r))  # fmt: skip
            return np.asarray(prim.vertices, dtype=np.float64), np.asarray(prim.faces, dtype=np.int64)
        skipped.append(f"{g.tag} in {where}")
        return None


def _box(sx: float, sy: float, sz: float) -> Triangles:
    x, y, z = sx / 2, sy / 2, sz / 2
    v = np.array([[a, b, c] for c in (-z, z) for b in (-y, y) for a in (-x, x)], dtype=np.float64)
    f = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4], [2, 6, 3], [3, 6, 7],
                  [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]], dtype=np.int64)  # fmt: skip
    return v, f


def _concatenate(parts: list[Triangles]) -> Triangles:
    if not parts:
        return _EMPTY
    offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    faces = [f + o for (_, f), o in zip(parts, offsets, strict=True)]
    return np.concatenate([v for v, _ in parts]), np.concatenate(faces)
