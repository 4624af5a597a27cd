"""The base of the simulation's models (scenes, LiDAR models, trajectories) and reading one from YAML."""

from __future__ import annotations

from pathlib import Path
from typing import TypeVar

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict

from plan2pcd.errors import InputError
from plan2pcd.io.yamlfile import read_yaml
from plan2pcd.validation import validated

FloatArray = npt.NDArray[np.float64]


class SimModel(BaseModel):
    """A simulation model: unknown keys are refused and a model, once made, does not change."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)  # every number finite


M = TypeVar("M", bound=SimModel)


def load_model(cls: type[M], path: str | Path, what: str) -> M:
    """A scene, LiDAR or trajectory from YAML, validated; a bad file is one clear :class:`InputError`."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{what} not found: {path}")
    return validated(cls, read_yaml(path), f"{path}: invalid {what}: ", error=InputError)
