"""When a localized frame counts as a failure: a light module, so the command line can show the defaults."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FailureRules:
    """When a frame counts as a localization failure."""

    min_tp: float = 1.0  # transformation probability below this
    max_jump_m: float = 1.0  # result this far from the prediction
    max_error_m: float = 0.5  # (with ground truth) this far from the true pose
