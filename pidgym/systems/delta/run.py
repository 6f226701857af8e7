"""The raw result of a batch of Delta closed loops: :class:`DeltaRun`.

Returned by :func:`pidgym.systems.delta.simulate.simulate_delta` (and its structure and law
forms) and the segment stepping of :mod:`pidgym.systems.delta.segment`: the shared
reference, the time series (when kept), the divergence samples and the in-kernel metrics;
:meth:`DeltaRun.tracking_metrics` computes the metrics from the time series
(:func:`pidgym.systems.delta.metrics.tracking_metrics_k`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pidgym.errors import ConfigError
from pidgym.systems.delta.dispatch import _arg, _run_maybe_parallel
from pidgym.systems.delta.metrics import (
    METRIC_NAMES,
    tracking_metrics_k,
    tracking_metrics_parallel_k,
)
from pidgym.systems.delta.path import JointReference


@dataclass(frozen=True, eq=False)
class DeltaRun:
    """Raw result of :func:`pidgym.systems.delta.simulate.simulate_delta` for a batch of ``B`` rows.

    Attributes
    ----------
    reference : JointReference
        The shared reference (``T`` samples).
    theta, tau : ndarray, shape (B, T, 3), or None
        Joint angles (rad) and applied torques (N·m) at the samples; NaN after divergence.
        ``None`` when the run was simulated without time series (``series=False``).
    div_step : ndarray, shape (B,)
        Sample index of divergence, −1 when the row did not diverge.
    metrics : dict of (B, 3) arrays, optional
        The tracking metrics computed inside the simulation kernel (keys
        :data:`METRIC_NAMES`, over the samples before divergence), when the kernel did.
    """

    reference: JointReference
    theta: np.ndarray | None
    tau: np.ndarray | None
    div_step: np.ndarray
    metrics: dict[str, np.ndarray] | None = None

    @property
    def n_rows(self) -> int:
        """``B``, the number of rows."""
        return int(self.div_step.shape[0])

    @property
    def diverged(self) -> np.ndarray:
        """``(B,)`` bool."""
        return self.div_step >= 0

    def tracking_metrics(self, pv_plant: np.ndarray) -> dict[str, np.ndarray]:
        """The tracking metrics of every row (:func:`tracking_metrics_k`), keyed by
        :data:`METRIC_NAMES`, each ``(B, 3)``, over the samples before divergence (the task
        then reports diverged rows as undefined).

        ``pv_plant (B, N_PARAMS)``: the rows' plant parameters (for the Cartesian FK), e.g.
        ``stack_params([sc.plant for sc in scenarios], B)``.
        """
        if self.theta is None or self.tau is None:
            raise ConfigError(
                "this run has no time series; use run.metrics or simulate with series=True"
            )
        ref = self.reference
        T = self.theta.shape[1]
        dt = float(ref.t[1] - ref.t[0]) if T > 1 else 1.0
        args = (
            _arg(self.theta),
            _arg(self.tau),
            _arg(ref.theta),
            _arg(ref.X),
            _arg(pv_plant),
            np.array(self.div_step, dtype=np.int64),
            dt,
        )
        out = _run_maybe_parallel(
            tracking_metrics_k, tracking_metrics_parallel_k, args, self.theta.shape[0], None
        )
        return {name: out[:, i, :] for i, name in enumerate(METRIC_NAMES)}

    @property
    def valid(self) -> np.ndarray:
        """``(B, T)`` bool: samples before divergence."""
        n = len(self.reference)
        stop = np.where(self.div_step >= 0, self.div_step, n)
        return np.arange(n)[None, :] < stop[:, None]
