"""SMS-EMOA (Beume, Naujoks & Emmerich 2007): steady-state (μ+1) hypervolume selection.

The first ask returns ``pop_size`` uniform random points; afterwards every ask returns
*one* offspring and every tell is one iteration (in unit coordinates):

1. two distinct parents drawn uniformly at random from the population (the paper's random
   mating selection), recombined by bounded SBX (``p_crossover`` = 0.9, ``eta_c`` = 15;
   the first child is kept) and mutated by bounded polynomial mutation (``eta_m`` = 20,
   ``p_mutation`` = 1/dim) (:mod:`pidgym.optimizers.variation`);
2. the μ+1 points are sorted into fronts by constraint domination
   (:mod:`pidgym.optimizers.pareto`) and one point of the *last* front is removed:

   * a feasible last front: the point with the smallest exclusive hypervolume
     contribution (:func:`pidgym.optimizers.hypervolume.hv_contributions`, exact in every
     dimension) against the reference point ``max(F_last) + ref_offset`` per objective
     (the paper: worst value of the last front plus 1, so that its extreme points have
     positive contributions); ties: the newest point;
   * a point with a non-finite objective in the last front (failed evaluation) goes first;
   * an infeasible last front (all with the same, largest violation): the newest point.

With one objective the rule removes the worst point, i.e. a (μ+1) GA.

References
----------
N. Beume, B. Naujoks, M. Emmerich, "SMS-EMOA: Multiobjective selection based on dominated
hypervolume", European Journal of Operational Research 181(3) (2007) 1653-1669.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pidgym.jit import is_compiled, kernel
from pidgym.optimizers.base import Optimizer
from pidgym.optimizers.config import OptimizerConfig, _check_float, _check_int
from pidgym.optimizers.hypervolume import _contrib3d_sorted, hv_contributions
from pidgym.optimizers.pareto import _ranks_kernel, constrained_ranks
from pidgym.optimizers.registry import register_optimizer
from pidgym.optimizers.variation import polynomial_mutation, sbx_bounded

_COMPILED = is_compiled()


@dataclass(frozen=True)
class SMSEMOAConfig(OptimizerConfig):
    """SMS-EMOA settings (Beume et al. 2007, Sect. 4; operators as NSGA-II's).

    Attributes
    ----------
    pop_size : int
        μ (100; >= 3).
    p_crossover : float
        Probability that the parent pair is recombined by SBX (0.9).
    eta_c : float
        SBX distribution index (15).
    p_mutation : float or None
        Per-variable polynomial mutation probability (``None`` = 1/dim).
    eta_m : float
        Polynomial mutation distribution index (20).
    ref_offset : float
        Reference point of the selection: worst value of the last front plus this, in the
        objectives' units (1.0, the paper's choice).
    """

    pop_size: int = 100
    p_crossover: float = 0.9
    eta_c: float = 15.0
    p_mutation: float | None = None
    eta_m: float = 20.0
    ref_offset: float = 1.0

    def validate(self) -> None:
        super().validate()
        _check_int("pop_size", self.pop_size, 3)
        _check_float("p_crossover", self.p_crossover, 0.0, 1.0)
        _check_float("eta_c", self.eta_c, 0.0)
        if self.p_mutation is not None:
            _check_float("p_mutation", self.p_mutation, 0.0, 1.0)
        _check_float("eta_m", self.eta_m, 0.0)
        _check_float("ref_offset", self.ref_offset, 0.0, low_open=True)


@kernel
def _least_feasible_kernel(F: np.ndarray, ref_offset: float) -> int:  # pragma: no cover
    """Compiled step 2 for finite, feasible ``F`` (n, 2 or 3): the same rule as below."""
    n, m = F.shape
    rank = _ranks_kernel(F)
    worst = rank.max()
    k = 0
    for i in range(n):
        if rank[i] == worst:
            k += 1
    last = np.empty(k, dtype=np.int64)
    k = 0
    for i in range(n):
        if rank[i] == worst:
            last[k] = i
            k += 1
    if k == 1:
        return last[0]
    FL = np.empty((k, m))
    for a in range(k):
        for d in range(m):
            FL[a, d] = F[last[a], d]
    r = np.empty(m)
    for d in range(m):
        r[d] = FL[:, d].max() + ref_offset
    c = np.zeros(k)
    if m == 2:  # mutually non-dominated: sorted by f1, f2 decreases
        order = np.argsort(FL[:, 0], kind="mergesort")
        for a in range(k):
            i = order[a]
            xn = r[0] if a == k - 1 else FL[order[a + 1], 0]
            yp = r[1] if a == 0 else FL[order[a - 1], 1]
            c[i] = (xn - FL[i, 0]) * (yp - FL[i, 1])
            if c[i] < 0.0:
                c[i] = 0.0
    else:
        order = np.argsort(FL[:, 2], kind="mergesort")
        P = np.empty((k, 3))
        for a in range(k):
            for d in range(3):
                P[a, d] = FL[order[a], d]
        cs = _contrib3d_sorted(P, r)
        for a in range(k):
            c[order[a]] = cs[a]
    best = 0
    for a in range(1, k):
        if c[a] <= c[best]:
            best = a
    return last[best]


def least_contributor(F: np.ndarray, v: np.ndarray, ref_offset: float) -> int:
    """Index of the row SMS-EMOA removes from ``F (n, m)``, ``v (n,)`` (module doc, step 2).

    Finite feasible 2- and 3-objective sets take a compiled path (numba, the same rule and
    formulas); everything else, and ``PIDGYM_PURE_NUMPY=1``, the numpy path below.
    """
    m = F.shape[1]
    if _COMPILED and m in (2, 3) and not v.any() and np.isfinite(F).all():
        return int(_least_feasible_kernel(np.ascontiguousarray(F), float(ref_offset)))
    rank = constrained_ranks(F, v)
    last = np.flatnonzero(rank == rank.max())
    if last.size == 1:
        return int(last[0])
    bad = ~np.isfinite(F[last]).all(axis=1)
    if bad.any():
        return int(last[np.flatnonzero(bad)[0]])
    if v[last[0]] > 0:
        return int(last[-1])
    FL = F[last]
    c = hv_contributions(FL, FL.max(axis=0) + ref_offset)
    low = np.flatnonzero(c == c.min())
    return int(last[low[-1]])


@register_optimizer("smsemoa")
class SMSEMOA(Optimizer):
    """SMS-EMOA; after the initial population every ask is one offspring (module doc)."""

    config_cls = SMSEMOAConfig
    config: SMSEMOAConfig
    multi_objective = True
    state_keys = ("pop", "pf", "pv", "started")

    def _init_state(self) -> None:
        n = self.config.pop_size
        self.pop = np.zeros((n, self.dim))
        self.pf = np.full((n, 1), np.inf)
        self.pv = np.full(n, np.inf)
        self.started = False

    def _offspring(self, k: int) -> np.ndarray:
        c, rng = self.config, self.rng
        n = self.pop.shape[0]
        i = rng.integers(0, n, size=k)
        j = rng.integers(0, n - 1, size=k)
        j = j + (j >= i)  # a distinct second parent
        c1, _ = sbx_bounded(self.pop[i], self.pop[j], rng, c.eta_c, c.p_crossover)
        pm = 1.0 / self.dim if c.p_mutation is None else c.p_mutation
        return polynomial_mutation(c1, rng, c.eta_m, pm)

    def _ask(self) -> np.ndarray:
        if not self.started:
            return self.rng.random((self.config.pop_size, self.dim))
        return self._offspring(1)

    def _resample_rows(self, rows: np.ndarray) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        m = rows.shape[0]
        if not self.started:
            return self.rng.random((m, self.dim)), ()
        return self._offspring(m), ()

    def _tell(self, U: np.ndarray, f: np.ndarray, v: np.ndarray) -> bool:
        if not self.started:
            self.pop, self.pf, self.pv = U.copy(), f.copy(), v.copy()
            self.started = True
            return True
        P = np.concatenate([self.pop, U])
        F = np.concatenate([self.pf, f])
        V = np.concatenate([self.pv, v])
        out = least_contributor(F, V, self.config.ref_offset)
        keep = np.arange(P.shape[0]) != out
        self.pop, self.pf, self.pv = P[keep], F[keep], V[keep]
        return True

    def _stop(self) -> list[str]:
        if self.started and np.ptp(self.pop, axis=0).max() < self.config.tol_x:
            return ["tol_x"]
        return []
