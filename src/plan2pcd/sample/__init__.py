"""The bundled sample: a factory floor plan drawing, its ground truth (metres) and a build recipe."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from plan2pcd.io.outputs import check_writable, write_atomic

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
    """Copy the sample's files into ``folder`` (created if missing); existing files are kept unless ``force``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    targets = [folder / n for n in FILES]
    check_writable(targets, force)
    for name, target in zip(FILES, targets, strict=True):
        write_atomic(target, sample_path(name).read_bytes(), force)
    return targets
