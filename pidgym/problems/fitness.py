"""The optimisers' fitness of a problem: its score, its goals and its constraint violations.

Free functions over a problem (:class:`~pidgym.problems.protocol.Problem`), used by the
tuning runs, campaigns, reports and comparisons alike.

Fitness
-------
:func:`make_fitness` gives ``X (n, dim) -> f (n,)``, or ``(f, violations (n, k))`` with Deb's
feasibility rules. ``f`` is :func:`~pidgym.problems.score.tuning_score` — the one score on
the tuning contexts under the run's noise seed — unless the option ``objectives`` names goals
to minimise instead (their aggregated losses, ``(n, m)`` for ``m >= 2``: a Pareto front).

Constraints
-----------
:func:`all_violations` gives the problem's cheap violations ``problem.violations(X)`` (when its
option ``constraints`` is on) followed by one column per hard goal (option ``goals``, worst
model). ``problem.constraint_mode`` says how they are used: ``"none"``; ``"resample"`` — the
optimiser's ask-time constraint (infeasible proposals are re-drawn ``max_resample`` times,
what is still infeasible is ranked by Deb's rules); ``"deb"`` — the fitness returns
``(f, violations)``. When ``problem.skip_infeasible`` is true, infeasible rows are not
evaluated and get the constant ``2 × divergence_penalty`` (ranked by violation alone, Deb's
rule 2).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from pidgym.problems.model_sets import aggregate
from pidgym.problems.score import context_mean, objective_batch, score, tuning_batch

__all__ = ["Fitness", "all_violations", "context_fitness", "goal_losses", "make_fitness"]

Fitness = Callable[[np.ndarray], Any]
"""``X (n, dim) -> f (n,) | (n, m)`` or ``(f, violations (n, k))``."""


def _own_violations(problem: Any, X: np.ndarray) -> np.ndarray:
    """``problem.violations(X)`` when its ``constraints`` option is on, else ``(n, 0)``."""
    if problem.options.get("constraints", "none") == "none":
        return np.zeros((X.shape[0], 0))
    return problem.violations(X)


def _goal_columns(problem: Any, X: np.ndarray, noise_seed: int, objectives, goals):
    """``(losses (n, m), violations (n, c))`` of the given objective and hard goals."""
    n = X.shape[0]
    if not (objectives or goals):
        return np.zeros((n, 0)), np.zeros((n, 0))
    names = list(dict.fromkeys(g.name for g in (*objectives, *goals)))
    vals = problem.goal_values(X, names, noise_seed)
    how = problem.options.get("aggregate", "worst")
    level = problem.options.get("cvar_level", 0.9)
    F = [aggregate(g.loss(vals[g.name]), how, level) for g in objectives]
    V = [aggregate(g.violation(vals[g.name]), "worst") for g in goals]
    return (
        np.column_stack(F) if F else np.zeros((n, 0)),
        np.column_stack(V) if V else np.zeros((n, 0)),
    )


def goal_losses(problem: Any, X: np.ndarray, noise_seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``(objective losses (n, m), goal violations (n, c))`` of gain rows ``X (n, dim)``.

    The problem's ``objectives`` are aggregated over its model set with option ``aggregate``
    (``cvar_level``), its hard ``goals`` by their worst model (docs/goals.md).
    """
    X = np.atleast_2d(X)
    return _goal_columns(problem, X, noise_seed, problem.objectives, problem.goals)


def all_violations(problem: Any, X: np.ndarray) -> np.ndarray:
    """The problem's own violations followed by one column per hard goal, ``(n, k)``
    (module docstring)."""
    X = np.atleast_2d(X)
    own = _own_violations(problem, X)
    if not problem.goals:
        return own
    _, V = _goal_columns(problem, X, problem.tuning_noise_seed(0), (), problem.goals)
    return np.column_stack([own, V])


def make_fitness(problem: Any, noise_seed: int) -> Fitness:
    """The batched fitness of a tuning run with derived noise seed ``noise_seed``
    (module docstring)."""
    seed = problem.tuning_noise_seed(noise_seed)
    mode = problem.constraint_mode
    if problem.objectives or problem.goals:
        return _goal_fitness(problem, seed, mode)
    penalty = 2.0 * problem.divergence_penalty

    def fitness(X: np.ndarray):
        X = problem.check_gains(X)
        n = X.shape[0]
        if mode == "none":
            return context_mean(score(tuning_batch(problem, X, seed), problem), n)
        if problem.skip_infeasible:
            viol = problem.violations(X)
            f = np.full(n, penalty)
            idx = np.flatnonzero(~(viol > 0).any(axis=1))
            if idx.size:
                batch = tuning_batch(problem, X[idx], seed)
                f[idx] = context_mean(score(batch, problem), idx.size)
        else:
            batch = tuning_batch(problem, X, seed)
            f = context_mean(score(batch, problem), n)
            single = batch.violations is not None and len(batch) == n
            viol = batch.violations if single else problem.violations(X)
        return (f, viol) if mode == "deb" else f

    return fitness


def _goal_fitness(problem: Any, seed: int, mode: str) -> Fitness:
    def fitness(X: np.ndarray):
        X = problem.check_gains(X)
        own = _own_violations(problem, X)
        F, V = goal_losses(problem, X, seed)
        if not problem.objectives:
            F = context_mean(score(tuning_batch(problem, X, seed), problem), X.shape[0])[:, None]
        f = F[:, 0] if F.shape[1] == 1 else F
        return (f, np.column_stack([own, V])) if mode == "deb" else f

    return fitness


def context_fitness(
    problem: Any, context: Any | None = None, noise_seed: int = 0
) -> Callable[[np.ndarray], np.ndarray]:
    """Batched fitness ``X (n, dim) -> score (n,)`` on one fixed context (default: the
    problem's default context) and one noise seed, without constraints.

    Every candidate sees the same scenario and the same noise sample path, so differences in
    score come from the gains alone (common random numbers).
    """
    ctx = problem.default_context() if context is None else context

    def fitness(x: np.ndarray) -> np.ndarray:
        arr = problem.check_gains(x)
        n = arr.shape[0]
        batch = objective_batch(problem, arr, [ctx] * n, np.full(n, int(noise_seed)))
        return score(batch, problem)

    return fitness
