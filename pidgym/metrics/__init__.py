"""Batched metrics of simulated episodes (batch leads; undefined values are NaN + a reason)."""

from pidgym.metrics import tracking
from pidgym.metrics.step import (
    StepMetrics,
    mae,
    max_error,
    peak_abs,
    rmse,
    step_metrics,
    undefined_step_metrics,
)

__all__ = [
    "tracking",
    "StepMetrics",
    "mae",
    "max_error",
    "peak_abs",
    "rmse",
    "step_metrics",
    "undefined_step_metrics",
]
