"""Interpolators by name (`upsample.interpolator`); `exact` is the default (see docs/upsample.md)."""

from __future__ import annotations

from eventkubric.config import UpsampleConfig
from eventkubric.errors import ConfigError
from eventkubric.upsample.exact import ExactFlowInterpolator
from eventkubric.upsample.interpolators import (FlowInterpolator, Interpolator, LinearInterpolator,
                                                RifeInterpolator)

INTERPOLATORS = {"exact": ExactFlowInterpolator, "rife": RifeInterpolator, "flow": FlowInterpolator,
                 "linear": LinearInterpolator}


def make_interpolator(name: str, cfg: UpsampleConfig) -> Interpolator:
    if name not in INTERPOLATORS:
        raise ConfigError(f"unknown interpolator '{name}'; choose one of {sorted(INTERPOLATORS)}")
    return INTERPOLATORS[name](cfg)
