"""The bundled sample: a factory floor plan drawing, its ground truth (metres) and a build recipe."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from plan2pcd.io.outputs import check_writable, make_folder, remove_created, write_files_atomic

FILES = ("factory.png", "factory_truth.yaml", "factory_recipe.yaml", "factory_scene.yaml")


def sample_path(name: str = "factory.png") -> Path:
    """Path of a bundled sample file (``factory.png``, ``factory_truth.yaml``, ``factory_recipe.yaml``,
    ``factory_scene.yaml``)."""
    if name not in FILES:
        raise ValueError(f"expected one of {', '.join(FILES)}, got {name!r}")
    return Path(str(resources.files(__name__).joinpath(name)))


def sample_truth() -> dict[str, Any]:
    """The sample's ground truth: walls, doors, machines and stairway in metres, map frame."""
    data: dict[str, Any] = yaml.safe_load(sample_path("factory_truth.yaml").read_text(encoding="utf-8"))
    return data


def write_sample(folder: str | Path, force: bool = False) -> list[Path]:
    """Copy the sample's files into ``folder`` (created, with the folders above it, if missing); existing files
    are kept unless ``force``. The files are written as one: all of them, or (on any error) none, and no folder
    this call created is left behind."""
    folder = Path(folder)
    targets = [folder / n for n in FILES]
    if folder.is_dir():
        check_writable(targets, force)
    created = make_folder(folder, parents=True)
    try:
        write_files_atomic([(target, sample_path(name).read_bytes()) for name, target in zip(FILES, targets,
                                                                                             strict=True)], force)
    except BaseException:
        remove_created(created)
        raise
    return targets
