"""LiDAR models: a spinning multi-beam sensor (the Velodyne VLP-16 by default), from YAML or by name."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import numpy.typing as npt
from pydantic import Field, model_validator

from plan2pcd.simulation.base import FloatArray, SimModel, load_model


class Lidar(SimModel):
    """A spinning multi-beam LiDAR."""

    name: str = "VLP-16"
    elevations_deg: list[float] = Field(default_factory=lambda: [-15.0 + 2.0 * k for k in range(16)])
    azimuth_step_deg: Annotated[float, Field(gt=0)] = 0.2
    rate_hz: Annotated[float, Field(gt=0)] = 10.0
    min_range_m: Annotated[float, Field(ge=0)] = 0.4
    max_range_m: Annotated[float, Field(gt=0)] = 100.0
    range_noise_m: Annotated[float, Field(ge=0)] = 0.03
    mount_height_m: float = 1.0

    @model_validator(mode="after")
    def _check(self) -> Lidar:
        if not self.elevations_deg:
            raise ValueError("elevations_deg: expected one elevation a ring, got none")
        bad = [e for e in self.elevations_deg if not -90 <= e <= 90]
        if bad:
            raise ValueError(f"elevations_deg: expected angles of -90 to 90 degrees, got {bad[0]:g}")
        if not self.min_range_m < self.max_range_m:
            raise ValueError(f"expected min_range_m below max_range_m, got {self.min_range_m:g} m and "
                             f"{self.max_range_m:g} m")  # fmt: skip
        if self.azimuth_step_deg > 360:
            raise ValueError(f"azimuth_step_deg: expected at most 360 degrees, got {self.azimuth_step_deg:g}")
        return self

    def directions(self) -> tuple[FloatArray, npt.NDArray[np.uint16]]:
        """Unit ray directions in the sensor frame (x forward, z up) and the ring of each."""
        el = np.radians(np.asarray(self.elevations_deg, dtype=np.float64))
        az = np.radians(np.arange(0.0, 360.0, self.azimuth_step_deg))
        e, a = np.meshgrid(el, az, indexing="ij")
        d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1).reshape(-1, 3)
        ring = np.repeat(np.arange(len(el), dtype=np.uint16), len(az))
        return d, ring


VLP16 = Lidar()


def load_lidar(spec: str | Path) -> Lidar:
    """``vlp16`` or a LiDAR YAML file."""
    if str(spec).lower() in ("vlp16", "vlp-16"):
        return VLP16
    return load_model(Lidar, spec, "LiDAR model")
