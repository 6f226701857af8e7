"""NSGA-II (Deb, Pratap, Agarwal & Meyarivan 2002) on the ask/tell interface.

One generation = one ask of ``pop_size`` offspring (the first ask: ``pop_size`` uniform
random points). In unit coordinates of the :class:`SearchSpace`:

1. parents by binary tournament with the crowded-comparison operator (lower
   constraint-domination rank wins, then the larger crowding distance, then the first
   drawn); ``2 * ceil(pop_size / 2)`` tournaments with replacement;
2. consecutive parents are paired and recombined by bounded SBX (``p_crossover`` = 0.9 per
   pair, ``eta_c`` = 15, each variable with probability 1/2), then every child variable is
   mutated with probability ``p_mutation`` (``None`` = 1/dim) by bounded polynomial
   mutation (``eta_m`` = 20) (:mod:`pidgym.optimizers.variation`);
3. survival: parents and offspring (``2 pop_size``) are sorted into fronts by constraint
   domination (:mod:`pidgym.optimizers.pareto`; Deb et al. 2002, Sect. VI), whole fronts are
   kept in order and the front that does not fit is truncated by descending crowding
   distance (ties: the earlier row).

Defaults: ``pop_size = 100``, ``p_crossover = 0.9`` and ``p_mutation = 1/dim`` (the values
of the paper's experiments, Sect. V), ``eta_c = 15`` and ``eta_m = 20`` (the distribution
indices pidgym uses for every multi-objective run). With one objective the algorithm is a (μ+μ) GA
with Deb's feasibility rules. Tournaments use the rank and crowding distance computed on
the combined parents + offspring during survival, as in the paper's main loop.

References
----------
K. Deb, A. Pratap, S. Agarwal, T. Meyarivan, "A fast and elitist multiobjective genetic
algorithm: NSGA-II", IEEE Trans. Evol. Comput. 6(2) (2002) 182-197.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pidgym.optimizers.base import Optimizer
from pidgym.optimizers.config import OptimizerConfig, _check_float, _check_int
from pidgym.optimizers.pareto import rank_and_crowding
from pidgym.optimizers.registry import register_optimizer
from pidgym.optimizers.variation import polynomial_mutation, sbx_bounded


@dataclass(frozen=True)
class NSGA2Config(OptimizerConfig):
    """NSGA-II settings (Deb et al. 2002, Sect. V; ``eta_c`` see module doc).

    Attributes
    ----------
    pop_size : int
        Population size and offspring per generation (100; >= 4).
    p_crossover : float
        Probability that a parent pair is recombined by SBX (0.9).
    eta_c : float
        SBX distribution index (15).
    p_mutation : float or None
        Per-variable polynomial mutation probability (``None`` = 1/dim).
    eta_m : float
        Polynomial mutation distribution index (20).
    """

    pop_size: int = 100
    p_crossover: float = 0.9
    eta_c: float = 15.0
    p_mutation: float | None = None
    eta_m: float = 20.0

    def validate(self) -> None:
        super().validate()
        _check_int("pop_size", self.pop_size, 4)
        _check_float("p_crossover", self.p_crossover, 0.0, 1.0)
        _check_float("eta_c", self.eta_c, 0.0)
        if self.p_mutation is not None:
            _check_float("p_mutation", self.p_mutation, 0.0, 1.0)
        _check_float("eta_m", self.eta_m, 0.0)


def crowded_tournament(
    rng: np.random.Generator, rank: np.ndarray, crowd: np.ndarray, k: int
) -> np.ndarray:
    """``k`` winners of binary tournaments (with replacement) by crowded comparison."""
    cand = rng.integers(0, rank.shape[0], size=(k, 2))
    a, b = cand[:, 0], cand[:, 1]
    b_wins = (rank[b] < rank[a]) | ((rank[b] == rank[a]) & (crowd[b] > crowd[a]))
    return np.where(b_wins, b, a)


def survivors(rank: np.ndarray, crowd: np.ndarray, n: int) -> np.ndarray:
    """Indices of the ``n`` best rows: by rank, then by descending crowding (stable)."""
    order = np.lexsort((np.arange(rank.shape[0]), -crowd, rank))
    return np.sort(order[:n])


@register_optimizer("nsga2")
class NSGA2(Optimizer):
    """NSGA-II; one generation = one ask of ``pop_size`` offspring (module doc)."""

    config_cls = NSGA2Config
    config: NSGA2Config
    multi_objective = True
    state_keys = ("pop", "pf", "pv", "rank", "crowd", "started")

    def _init_state(self) -> None:
        n = self.config.pop_size
        self.pop = np.zeros((n, self.dim))
        self.pf = np.full((n, 1), np.inf)
        self.pv = np.full(n, np.inf)
        self.rank = np.zeros(n, dtype=np.int64)
        self.crowd = np.zeros(n)
        self.started = False

    def _offspring(self, m: int) -> np.ndarray:
        c, rng = self.config, self.rng
        n_pairs = (m + 1) // 2
        win = crowded_tournament(rng, self.rank, self.crowd, 2 * n_pairs)
        c1, c2 = sbx_bounded(self.pop[win[0::2]], self.pop[win[1::2]], rng, c.eta_c, c.p_crossover)
        kids = np.empty((2 * n_pairs, self.dim))
        kids[0::2] = c1
        kids[1::2] = c2
        pm = 1.0 / self.dim if c.p_mutation is None else c.p_mutation
        return polynomial_mutation(kids[:m], rng, c.eta_m, pm)

    def _ask(self) -> np.ndarray:
        if not self.started:
            return self.rng.random((self.config.pop_size, self.dim))
        return self._offspring(self.config.pop_size)

    def _resample_rows(self, rows: np.ndarray) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        m = rows.shape[0]
        if not self.started:
            return self.rng.random((m, self.dim)), ()
        return self._offspring(m), ()

    def _tell(self, U: np.ndarray, f: np.ndarray, v: np.ndarray) -> bool:
        if not self.started:
            self.pop, self.pf, self.pv = U.copy(), f.copy(), v.copy()
            self.rank, self.crowd = rank_and_crowding(self.pf, self.pv)
            self.started = True
            return True
        P = np.concatenate([self.pop, U])
        F = np.concatenate([self.pf, f])
        V = np.concatenate([self.pv, v])
        rank, crowd = rank_and_crowding(F, V)
        keep = survivors(rank, crowd, self.config.pop_size)
        self.pop, self.pf, self.pv = P[keep], F[keep], V[keep]
        self.rank, self.crowd = rank[keep], crowd[keep]
        return True

    def _stop(self) -> list[str]:
        if self.started and np.ptp(self.pop, axis=0).max() < self.config.tol_x:
            return ["tol_x"]
        return []
