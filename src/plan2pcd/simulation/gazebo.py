"""A Gazebo world as a simulation scene: its models' triangles (metres, z up, the world frame as the map frame)."""

from __future__ import annotations

import fnmatch
from collections.abc import Sequence
from pathlib import Path

from plan2pcd.errors import InputError
from plan2pcd.io.gazebo import GazeboWorld, read_gazebo_world
from plan2pcd.modes import GazeboGeometry
from plan2pcd.simulation.scene import Scene, SceneTriangles


def scene_from_world(
    world: GazeboWorld,
    *,
    exclude: Sequence[str] = (),
    floor: bool = False,
    test_points: dict[str, tuple[float, float, float]] | None = None,
) -> Scene:
    """A scene of the world's models, one :class:`SceneTriangles` each (named as in the world), but those whose
    name or URI matches a pattern of ``exclude`` (``fnmatch``, case-insensitive: ``"*roof*"``). ``floor`` adds
    the scene's own floor at z = 0 (for a world whose ground is an infinite plane, which has no triangles)."""
    pats = [p.lower() for p in exclude]

    def left_out(name: str, uri: str) -> bool:
        return any(fnmatch.fnmatch(name.lower(), p) or fnmatch.fnmatch(uri.lower(), p) for p in pats)

    kept = [m for m in world.models if not left_out(m.name, m.uri)]
    tris = [SceneTriangles(vertices_m=m.vertices_m, faces=m.faces, name=m.name) for m in kept if len(m.faces)]
    if not tris and not floor:
        left = f" once {', '.join(exclude)} are left out" if exclude else ""
        raise InputError(f"{world.path}: expected models with triangles in the world{left}, found none "
                         f"({len(world.models)} models)")  # fmt: skip
    return Scene(floor=floor, triangles=tris, test_points=test_points or {})


def gazebo_scene(
    path: str | Path,
    *,
    geometry: GazeboGeometry | str = GazeboGeometry.VISUAL,
    exclude: Sequence[str] = (),
    model_paths: Sequence[str | Path] | None = None,
    floor: bool = False,
) -> Scene:
    """Read a Gazebo ``.world`` file (:func:`plan2pcd.io.gazebo.read_gazebo_world`) and make its scene
    (:func:`scene_from_world`)."""
    world = read_gazebo_world(path, geometry=geometry, model_paths=model_paths)
    return scene_from_world(world, exclude=exclude, floor=floor)
