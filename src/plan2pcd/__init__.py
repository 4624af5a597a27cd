"""plan2pcd: NDT-ready 3D point cloud maps from floor plan drawings."""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from plan2pcd.errors import DrawingError, InputError, OutputError, ParameterError, PlacementError, Plan2PcdError

if TYPE_CHECKING:  # what the lazy names below are, for type checkers; at run time they load on first use
    from plan2pcd.io.info import inspect_pcd
    from plan2pcd.pipeline.build import BuildResult, build_map
    from plan2pcd.recipe.model import BuildRecipe, load_recipe

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = [
    "BuildRecipe",
    "BuildResult",
    "DrawingError",
    "InputError",
    "OutputError",
    "ParameterError",
    "PlacementError",
    "Plan2PcdError",
    "__version__",
    "build_map",
    "inspect_pcd",
    "load_recipe",
]


def __getattr__(name: str) -> object:
    # Heavy modules (OpenCV, numba) load on first use, so `import plan2pcd` and `plan2pcd --help` stay fast.
    if name in ("build_map", "BuildResult"):
        from plan2pcd.pipeline import build

        return getattr(build, name)
    if name in ("BuildRecipe", "load_recipe"):
        from plan2pcd.recipe import model as recipe

        return getattr(recipe, name)
    if name == "inspect_pcd":
        from plan2pcd.io.info import inspect_pcd

        return inspect_pcd
    raise AttributeError(f"module 'plan2pcd' has no attribute {name!r}")
