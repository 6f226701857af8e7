"""The one score: the number minimised, read from an :class:`EpisodeBatch`.

:func:`score` is the only way gains become a number. The Gymnasium envs reward ``-score``,
the optimisers minimise it (:func:`tuning_score`, the fitness of
:mod:`pidgym.problems.fitness`), ``tune`` and ``campaign`` store its best value and its
held-out values (:func:`heldout_score`), the RL evaluator and ``compare-rl`` print it.

A problem names what it minimises in ``objective``: ``"cost"`` (the episode cost
``batch.cost``) or one metric of its batches (e.g. the Delta paper's flat-phase cost
``"flat_phase_j"``). Its ``heldout_objective`` (default: the objective) names what the
held-out episodes are scored by — the Delta's J is a property of the nominal model, equal on
every held-out episode, so its held-out score is the simulated tracking cost.

A problem whose objective is computable without the full episode may offer the optional
capability ``evaluate_objective(X, contexts, noise_seeds) -> EpisodeBatch``: a cheaper batch
from which :func:`score` reads the same numbers as from ``evaluate`` (the Delta's J from the
frequency analysis alone, a loop's cost without its frequency figures).
:func:`objective_batch` uses it when present.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from pidgym.errors import ConfigError
from pidgym.problems.batch import EpisodeBatch

__all__ = [
    "context_mean",
    "heldout_score",
    "objective_batch",
    "score",
    "tuning_batch",
    "tuning_score",
]


def score(batch: EpisodeBatch, problem: Any, objective: str | None = None) -> np.ndarray:
    """The number minimised for every row of ``batch``.

    Parameters
    ----------
    batch : EpisodeBatch
        ``n`` evaluated episodes of ``problem``.
    problem : Problem
        The problem that produced the batch; its ``objective`` names what is read.
    objective : str, optional
        Read this instead of ``problem.objective`` (``"cost"`` or a metric key); used for
        the held-out score (:func:`heldout_score`).

    Returns
    -------
    ndarray of float, shape (n,)
        ``batch.cost`` for ``"cost"``, else the metric (NaN where it is undefined).
    """
    key = problem.objective if objective is None else objective
    if key == "cost":
        return np.array(batch.cost, dtype=float)
    if key not in batch.metrics:
        raise ConfigError(
            f"problem {problem.name or type(problem).__name__} minimises {key!r}, which its "
            f"batch does not have; set objective to 'cost' or one of {sorted(batch.metrics)}"
        )
    values = np.asarray(batch.metrics[key], dtype=float)
    if values.shape != batch.cost.shape:
        raise ConfigError(
            f"objective {key!r} has shape {values.shape} per batch, expected one number per "
            f"row {batch.cost.shape}; choose a scalar metric"
        )
    return values.copy()


def heldout_score(batch: EpisodeBatch, problem: Any) -> np.ndarray:
    """The held-out score ``(n,)`` of a held-out batch: :func:`score` of the problem's
    ``heldout_objective`` (default: its objective; module docstring)."""
    key = getattr(problem, "heldout_objective", None) or problem.objective
    return score(batch, problem, key)


def objective_batch(
    problem: Any,
    X: np.ndarray,
    contexts: Sequence[Any],
    noise_seeds: Sequence[int] | np.ndarray,
) -> EpisodeBatch:
    """The batch :func:`score` needs for gain rows ``X (n, dim)``: the problem's
    ``evaluate_objective`` when it has one (module docstring), else ``evaluate``."""
    evaluate = getattr(problem, "evaluate_objective", None) or problem.evaluate
    return evaluate(X, contexts, noise_seeds)


def tuning_batch(problem: Any, X: np.ndarray, noise_seed: int) -> EpisodeBatch:
    """:func:`objective_batch` of gain rows ``X (n, dim)`` on each of the problem's ``k``
    tuning contexts, ``(k·n)`` rows (context-major), every row under the same noise seed
    (common random numbers)."""
    ctxs = problem.tuning_contexts()
    n = X.shape[0]
    rows = np.concatenate([X] * len(ctxs), axis=0)
    contexts = [c for c in ctxs for _ in range(n)]
    return objective_batch(problem, rows, contexts, np.full(rows.shape[0], int(noise_seed)))


def tuning_score(problem: Any, X: np.ndarray, noise_seed: int) -> np.ndarray:
    """Score ``(n,)`` of gain rows ``X (n, dim)``: the mean over the tuning contexts of
    :func:`score` of their :func:`tuning_batch`."""
    return context_mean(score(tuning_batch(problem, X, noise_seed), problem), X.shape[0])


def context_mean(values: np.ndarray, n: int) -> np.ndarray:
    """Mean ``(n,)`` over the contexts of context-major values ``(k·n,)``."""
    return np.asarray(values, dtype=float).reshape(-1, n).mean(axis=0)
