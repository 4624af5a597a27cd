"""NDT settings: a light module (pydantic only), so the command line shows the defaults without loading numba."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from plan2pcd.errors import ParameterError
from plan2pcd.modes import CovarianceEstimation, Judge, NeighborSearch

# Settings whose default depends on the judge: Autoware Universe's ndt_scan_matcher.param.yaml has 2.0 m voxels,
# and its scans are filtered by the sensor preprocessing (AutowareRules), not by a leaf of the NDT.
JUDGE_DEFAULTS: dict[Judge, dict[str, Any]] = {
    Judge.PCL: {},
    Judge.AUTOWARE: {"resolution_m": 2.0, "leaf_m": 0.0},
}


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
    # Whose NDT: PCL 1.13's, or tier4 ndt_omp's multigrid NDT (Autoware Universe): its voxel covariances, its
    # steps without line search and its stopping rule. See docs/ndt.md.
    judge: Judge = Judge.PCL

    @model_validator(mode="after")
    def _judge(self) -> NdtConfig:
        if self.judge == Judge.AUTOWARE and self.search != NeighborSearch.KDTREE:
            raise ValueError(f"the autoware judge (ndt_omp's multigrid NDT) searches neighbour voxels by kdtree "
                             f"only, got search {self.search.value}: drop --search or use --judge pcl")  # fmt: skip
        return self

    @model_validator(mode="after")
    def _ranges(self) -> NdtConfig:
        if self.min_range_m is not None and self.max_range_m is not None and not self.min_range_m < self.max_range_m:
            raise ValueError(f"expected min_range_m below max_range_m, got {self.min_range_m:g} m and "
                             f"{self.max_range_m:g} m")  # fmt: skip
        return self

    @classmethod
    def create(cls, **options: Any) -> NdtConfig:
        """Validated config; a bad value is a :class:`ParameterError` naming it. Options left out (or None)
        take the judge's defaults (:data:`JUDGE_DEFAULTS`)."""
        options = {k: v for k, v in options.items() if v is not None or k in ("min_range_m", "max_range_m")}
        try:
            judge = Judge(options.get("judge", Judge.PCL))
        except ValueError:
            got = options["judge"]
            raise ParameterError(f"invalid NDT setting judge: expected pcl or autoware, got {got!r}") from None
        options = {**JUDGE_DEFAULTS[judge], **options}
        try:
            return cls(**options)
        except ValidationError as exc:
            err = exc.errors()[0]
            loc = ".".join(str(p) for p in err["loc"])
            if not loc:  # a rule about several settings at once
                raise ParameterError(f"invalid NDT settings: {str(err['msg']).removeprefix('Value error, ')}") from None
            raise ParameterError(f"invalid NDT setting {loc}: {err['msg']}, got {err.get('input')!r}") from None


class AutowareRules(BaseModel):
    """What Autoware Universe's ndt_scan_matcher does around an alignment, with the defaults of its
    ``ndt_scan_matcher.param.yaml`` and of autoware_launch's localization preprocessing
    (``crop_box_filter_measurement_range``, ``voxel_grid_filter``, ``random_downsample_filter``)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    # Sensor preprocessing, in the scan's frame: crop box, voxel grid (centroids), random downsampling.
    crop_min: tuple[float, float, float] = (-100.0, -100.0, -30.0)
    crop_max: tuple[float, float, float] = (100.0, 100.0, 50.0)
    voxel_leaf_m: Annotated[float, Field(ge=0)] = 3.0
    sample_num: Annotated[int, Field(ge=1)] = 1500
    # A scan whose farthest point is nearer than this is not matched (sensor_points.required_distance).
    required_distance_m: Annotated[float, Field(ge=0)] = 10.0
    # Acceptance: the score above its threshold (converged_param_type 1: NVTL), iterations below the maximum
    # (or an oscillation of more than 10 reversals).
    converged_param: Literal["nvtl", "tp"] = "nvtl"
    nvtl_threshold: float = 2.3
    tp_threshold: float = 3.0
    oscillation_threshold: Annotated[int, Field(ge=0)] = 10
    # Only a warning in Autoware: the distance from the initial pose to the result.
    initial_to_result_distance_tolerance_m: Annotated[float, Field(ge=0)] = 3.0
    # Covariance of the result: covariance_estimation_type, its offsets, temperature, scale, and the fixed
    # output_pose_covariance's x and y variances (the least the estimate may report).
    covariance: CovarianceEstimation = CovarianceEstimation.FIXED
    offsets_x: tuple[float, ...] = (0.0, 0.0, 0.5, -0.5, 1.0, -1.0)
    offsets_y: tuple[float, ...] = (0.5, -0.5, 0.0, 0.0, 0.0, 0.0)
    temperature: Annotated[float, Field(gt=0)] = 0.05
    scale_factor: Annotated[float, Field(gt=0)] = 1.0
    fixed_xx: Annotated[float, Field(gt=0)] = 0.0225
    fixed_yy: Annotated[float, Field(gt=0)] = 0.0225

    @model_validator(mode="after")
    def _offsets(self) -> AutowareRules:
        if len(self.offsets_x) != len(self.offsets_y):
            raise ValueError(f"expected as many x as y offsets, got {len(self.offsets_x)} and {len(self.offsets_y)}")
        if any(lo >= hi for lo, hi in zip(self.crop_min, self.crop_max, strict=True)):
            raise ValueError(f"expected crop_min below crop_max, got {self.crop_min} and {self.crop_max}")
        return self

    @classmethod
    def create(cls, **options: Any) -> AutowareRules:
        """Validated rules; a bad value is a :class:`ParameterError` naming it."""
        try:
            return cls(**{k: v for k, v in options.items() if v is not None})
        except ValidationError as exc:
            err = exc.errors()[0]
            loc = ".".join(str(p) for p in err["loc"])
            raise ParameterError(f"invalid Autoware rule {loc or ''}: {str(err['msg']).removeprefix('Value error, ')}"
                                 ) from None  # fmt: skip
