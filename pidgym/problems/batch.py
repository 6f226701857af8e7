"""The result of simulating a population: one :class:`EpisodeBatch` per ``evaluate`` call.

Every consumer of a problem — the Gymnasium envs, the optimisers' fitness, the campaign
records, the RL evaluator and the reports — reads this one structure through one
:func:`pidgym.problems.score`, so all of them score gains by exactly the same numbers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pidgym.errors import ShapeError


@dataclass
class EpisodeBatch:
    """Results of ``n`` simulated episodes.

    Attributes
    ----------
    cost : ndarray, shape (n,)
        The episode cost (finite: diverged runs carry the task's documented penalty). A batch
        of an analysis alone (a problem's ``evaluate_objective`` without simulating,
        ``extra["simulated"]`` false) carries its objective here.
    diverged : ndarray of bool, shape (n,)
        Whether the simulation of the row diverged (and was stopped early).
    metrics : dict of str -> ndarray
        Every metric, each with leading axis ``n``. NaN means "undefined"; the reason is in
        :attr:`reasons`.
    reasons : list of dict
        Per row, metric key -> why it is undefined (empty dict when all are defined).
    violations : ndarray, shape (n, k), optional
        Constraint violations (``>= 0``; 0 = satisfied) of the problem's constraints, named by
        ``extra["violation_names"]``; ``None`` when the problem has none.
    extra : dict
        Problem-specific data that are not metrics (e.g. time series for plots).
    """

    cost: np.ndarray
    diverged: np.ndarray
    metrics: dict[str, np.ndarray] = field(default_factory=dict)
    reasons: list[dict[str, str]] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)
    violations: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.cost = np.asarray(self.cost, dtype=float)
        self.diverged = np.asarray(self.diverged, dtype=bool)
        n = self.cost.shape[0]
        if self.cost.shape != (n,) or self.diverged.shape != (n,):
            raise ShapeError(
                f"cost and diverged must both have shape (n,), got {self.cost.shape} "
                f"and {self.diverged.shape}"
            )
        if not np.all(np.isfinite(self.cost)):
            raise ValueError("episode costs must be finite (diverged rows carry a finite penalty)")
        for key, value in self.metrics.items():
            if np.shape(value)[:1] != (n,):
                raise ShapeError(f"metric {key!r} has shape {np.shape(value)}, expected ({n}, ...)")
        if not self.reasons:
            self.reasons = [{} for _ in range(n)]
        if self.violations is not None:
            self.violations = np.asarray(self.violations, dtype=float)
            if self.violations.ndim != 2 or self.violations.shape[0] != n:
                raise ShapeError(
                    f"violations must have shape ({n}, k), got {self.violations.shape}"
                )

    def __len__(self) -> int:
        return int(self.cost.shape[0])

    def info(self, i: int) -> dict[str, Any]:
        """Row ``i`` as a flat info dict: cost, diverged, every metric and the reasons.

        A metric that is undefined (NaN anywhere in it) is ``None``, with its reason under
        ``"<key>_reason"``.
        """
        out: dict[str, Any] = {"cost": float(self.cost[i]), "diverged": bool(self.diverged[i])}
        for key, value in self.metrics.items():
            v = value[i]
            if isinstance(v, np.ndarray):
                # undefined (NaN) metrics become None, as in JSON: NaN != NaN would make
                # identical episodes look different to equality checks
                out[key] = None if v.dtype.kind == "f" and not np.all(np.isfinite(v)) else v.copy()
            else:
                v = v.item() if hasattr(v, "item") else v
                out[key] = None if isinstance(v, float) and not np.isfinite(v) else v
        for key, reason in self.reasons[i].items():
            out[f"{key}_reason"] = reason
        return out

    def select(self, index: Sequence[int] | np.ndarray) -> EpisodeBatch:
        """A new batch with the given rows."""
        idx = np.asarray(index, dtype=int)
        extra = {
            k: (v[idx] if isinstance(v, np.ndarray) and v.shape[:1] == self.cost.shape else v)
            for k, v in self.extra.items()
        }
        return EpisodeBatch(
            cost=self.cost[idx],
            diverged=self.diverged[idx],
            metrics={k: v[idx] for k, v in self.metrics.items()},
            reasons=[self.reasons[i] for i in idx],
            extra=extra,
            violations=None if self.violations is None else self.violations[idx],
        )

    @staticmethod
    def concatenate(parts: Sequence[EpisodeBatch]) -> EpisodeBatch:
        """Rows of several batches, in order (metrics present in every part only)."""
        if len(parts) == 1:
            return parts[0]
        keys = [k for k in parts[0].metrics if all(k in p.metrics for p in parts)]
        viol = None
        if all(p.violations is not None for p in parts):
            viol = np.concatenate([p.violations for p in parts], axis=0)
        extra = {
            k: v
            for k, v in parts[0].extra.items()
            if not (isinstance(v, np.ndarray) and v.shape[:1] == parts[0].cost.shape)
        }
        return EpisodeBatch(
            cost=np.concatenate([p.cost for p in parts]),
            diverged=np.concatenate([p.diverged for p in parts]),
            metrics={k: np.concatenate([p.metrics[k] for p in parts], axis=0) for k in keys},
            reasons=[r for p in parts for r in p.reasons],
            extra=extra,
            violations=viol,
        )
