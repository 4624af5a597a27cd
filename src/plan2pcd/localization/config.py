"""NDT settings: a light module (pydantic only), so the command line shows the defaults without loading numba."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from plan2pcd.errors import ParameterError
from plan2pcd.modes import NeighborSearch


class NdtConfig(BaseModel):
    """NDT parameters; the defaults are Autoware ``ndt_matching``'s. ``threads`` (not a parameter of NDT)
    sets how many threads evaluate the score: 0 (the default) chooses by the scan's size and the cores other
    processes leave free (see :func:`plan2pcd.localization.ndt.kernel_threads`), 1 runs in the calling thread,
    N runs on at most N threads (no more than the cores); the alignment is the same, to the bit, for any
    number."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)  # every number finite

    resolution_m: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 1.0
    leaf_m: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 2.0  # scan voxel grid filter; 0 = off
    step_size: Annotated[float, Field(gt=0)] = 0.1
    trans_epsilon: Annotated[float, Field(ge=0)] = 0.01
    max_iterations: Annotated[int, Field(ge=1)] = 30
    outlier_ratio: Annotated[float, Field(gt=0, lt=1)] = 0.55
    search: NeighborSearch = NeighborSearch.KDTREE
    min_points_per_voxel: Annotated[int, Field(ge=3)] = 6
    min_eigen_ratio: Annotated[float, Field(gt=0, le=1)] = 0.01
    min_range_m: Annotated[float, Field(ge=0)] | None = None  # scan points nearer than this are dropped
    max_range_m: Annotated[float, Field(gt=0)] | None = None  # ... and farther than this
    # Threads of the score evaluation: 0 = automatic (one per PARALLEL_POINTS_PER_THREAD = 256 scan points after
    # the filter, so scans under 512 points run in the calling thread, and none on a core another process is
    # busy on when the call starts); 1 = the calling thread alone; N = N threads. Never more than the cores this
    # process may use (nor numba's thread pool). Results do not depend on it, to the bit.
    threads: Annotated[int, Field(ge=0)] = 0

    @model_validator(mode="after")
    def _ranges(self) -> NdtConfig:
        if self.min_range_m is not None and self.max_range_m is not None and not self.min_range_m < self.max_range_m:
            raise ValueError(f"expected min_range_m below max_range_m, got {self.min_range_m:g} m and "
                             f"{self.max_range_m:g} m")  # fmt: skip
        return self

    @classmethod
    def create(cls, **options: Any) -> NdtConfig:
        """Validated config; a bad value is a :class:`ParameterError` naming it."""
        try:
            return cls(**options)
        except ValidationError as exc:
            err = exc.errors()[0]
            loc = ".".join(str(p) for p in err["loc"])
            if not loc:  # a rule about several settings at once
                raise ParameterError(f"invalid NDT settings: {str(err['msg']).removeprefix('Value error, ')}") from None
            raise ParameterError(f"invalid NDT setting {loc}: {err['msg']}, got {err.get('input')!r}") from None
