"""Frequency constraints and tuning goals of the Delta problem, memoised per gain row.

The mixin :class:`DeltaConstraints` of :class:`pidgym.systems.delta.problem.DeltaProblem`: the
Monje J and violation rows (:meth:`~DeltaConstraints.monje_rows`, through
:func:`pidgym.systems.delta.monje.monje_evaluate` or, for other controller structures,
:func:`pidgym.systems.delta.monje_structures.monje_evaluate_structure`), the model set's
scenarios and loop gains, and the goal values of :mod:`pidgym.systems.delta.goals`.
``_standard_columns`` turns gain rows into the standard-form columns ``monje_evaluate`` takes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pidgym.controllers.pid import tf_eq23
from pidgym.systems.delta.goals import (
    FREQUENCY_GOALS,
    frequency_goal_values,
    loop_gain_factors,
    model_scenarios,
    simulation_goal_values,
)
from pidgym.systems.delta.monje import monje_evaluate
from pidgym.systems.delta.scenarios import DeltaScenario

__all__ = ["DeltaConstraints"]


class DeltaConstraints:
    """Monje constraints and goal values of :class:`pidgym.systems.delta.problem.DeltaProblem` (a
    mixin; the caches live on the problem)."""

    def monje_rows(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(J (n,), violations (n, m))`` of the rows of ``X``, memoised per row.

        The cache (keyed by the exact bytes of a row) makes the optimisers' re-sampling loops
        and the fitness after an ask-time check cost one frequency analysis per distinct row.
        """
        X = np.atleast_2d(np.asarray(X, dtype=float))
        keys = [row.tobytes() for row in X]
        cache = self._cache
        if len(cache) + len(keys) > self._CACHE_MAX:  # evict before looking up, never between
            cache.clear()
        new = [i for i, k in enumerate(keys) if k not in cache]
        if new:
            uniq = list(dict.fromkeys(keys[i] for i in new))
            first = {k: i for i, k in reversed(list(enumerate(keys)))}
            rows = X[[first[k] for k in uniq]]
            if self.structure is None:
                fr = monje_evaluate(*_standard_columns(rows), spec=self.spec)
            else:
                from pidgym.systems.delta.monje_structures import monje_evaluate_structure

                fr = monje_evaluate_structure(self.structure, rows, self.spec, self.scenario.ts)
            viol = fr.violations
            ms = self.options["ms_max_db"]
            if ms is not None:
                extra = np.maximum(0.0, np.asarray(fr.peak_s_db, dtype=float) - ms)
                viol = np.column_stack([viol, np.where(np.isfinite(extra), extra, 1e3)])
            for j, k in enumerate(uniq):
                cache[k] = (float(fr.flat_phase_j[j]), viol[j].copy())
        J = np.array([cache[k][0] for k in keys])
        V = np.stack([cache[k][1] for k in keys])
        return J, V

    def models(self) -> tuple[list[DeltaScenario], np.ndarray]:
        """``(scenarios (k,), loop-gain factors (k, 3))`` of the model set (docs/goals.md);
        without one the tuning scenario and gain 1."""
        if self._models is None:
            if self.model_set is None:
                self._models = ([self.scenario], np.ones((1, 1)))
            else:
                scs = model_scenarios(self.scenario, self.model_set.draw(), self.model_set.names)
                self._models = (scs, loop_gain_factors(scs))
        return self._models

    def goal_values(
        self, X: np.ndarray, names: Sequence[str], noise_seed: int
    ) -> dict[str, np.ndarray]:
        """Goals ``name -> (n, k)``: frequency goals over the loops ``k_i·C/s²`` of every model
        (``k = 3·models``), simulation goals over the models' scenarios, one batched call each
        (module :mod:`pidgym.systems.delta.goals`)."""
        X = self.check_gains(X)
        n = X.shape[0]
        scs, gains = self.models()
        freq = [k for k in names if k in FREQUENCY_GOALS]
        sim = [k for k in names if k not in FREQUENCY_GOALS]
        out: dict[str, np.ndarray] = {}
        if freq:
            out.update(self._frequency_goals(X, freq, gains))
        if sim:
            rows = np.concatenate([X] * len(scs), axis=0)
            ctxs = [sc for sc in scs for _ in range(n)]
            seeds = np.full(rows.shape[0], int(noise_seed))
            batch = self._simulate(rows, ctxs, seeds, None)
            for k, v in simulation_goal_values(batch, sim).items():
                out[k] = v.reshape(len(scs), n).T
        return out

    def _frequency_goals(self, X: np.ndarray, names: list[str], gains: np.ndarray) -> dict:
        """Frequency goals ``name -> (n, loops)``, memoised per (row, goal) like
        :meth:`monje_rows` (an ask-time check and the fitness then cost one analysis)."""
        if self.options["aggregate"] == "worst":  # equal loops cannot change a worst case
            gains = np.unique(np.round(gains, 12))
        cache = self._goal_cache
        keys = [row.tobytes() for row in X]
        if len(cache) + len(keys) * len(names) > self._CACHE_MAX:  # evict before looking up
            cache.clear()
        new = [i for i, k in enumerate(keys) if any((k, m) not in cache for m in names)]
        if new:
            idx = list({keys[i]: i for i in new}.values())
            g = self.gains(X[idx])
            vals = frequency_goal_values(g.kp, g.ti, g.td, g.tf, self.spec, names, gains)
            for j, i in enumerate(idx):
                for m in names:
                    cache[(keys[i], m)] = vals[m][j]
        return {m: np.stack([cache[(k, m)] for k in keys]) for m in names}

    def violations(self, X: np.ndarray) -> np.ndarray:
        """Monje violation vectors ``(n, m)`` of the rows of ``X`` (see :meth:`monje_rows`)."""
        return self.monje_rows(X)[1]


def _standard_columns(rows: np.ndarray) -> tuple[np.ndarray, ...]:
    """``(kp, ti, td, tf)`` of gain rows ``(n, 3|4)`` with the arithmetic of
    ``gains_from_vectors(rows)`` and its ``ti``/``td`` views (parallel-form round trip,
    eq. 23 filter), bit for bit, without re-running the gain checks (monje_evaluate checks)."""
    kp, ti0, td0 = rows[:, 0], rows[:, 1], rows[:, 2]
    tf = rows[:, 3] if rows.shape[1] == 4 else tf_eq23(ti0, td0)
    ki, kd = kp / ti0, kp * td0
    with np.errstate(divide="ignore"):
        ti = np.where(ki > 0, kp / np.where(ki > 0, ki, 1.0), np.inf)
    return kp, ti, kd / kp, tf
