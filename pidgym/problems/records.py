"""Records and held-out scores of gains: free functions over a problem and its batches.

:func:`record_at` is the record ``pidgym evaluate PROBLEM --gains … --seed S`` writes (the
problem's ``record`` of each of its ``record_contexts``, joined by its ``combine_records``);
:func:`record_and_heldout` is what a tuning run stores for its best gains: that record with
the run's record seed (:func:`record_seed`) and the held-out summary — :func:`summary_stats`
of :func:`~pidgym.problems.score.heldout_score` on episodes of the one held-out stream
(:func:`heldout_scenarios`, :mod:`pidgym.problems.heldout`), which never use the tuning noise
seed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pidgym.problems.heldout import heldout_noise_seeds
from pidgym.problems.score import heldout_score

__all__ = [
    "evaluate_record",
    "heldout_scenarios",
    "heldout_scores",
    "record_and_heldout",
    "record_at",
    "record_seed",
    "summary_stats",
]


def summary_stats(scores: np.ndarray) -> dict[str, Any]:
    """``{"n", "mean", "median", "iqr", "std", "min", "max", "scores"}`` of held-out scores."""
    s = np.asarray(scores, dtype=float)
    if s.size == 0:
        return {"n": 0, "scores": []}
    q1, med, q3 = np.percentile(s, [25, 50, 75])
    return {
        "n": int(s.size),
        "mean": float(s.mean()),
        "median": float(med),
        "iqr": float(q3 - q1),
        "std": float(s.std(ddof=1)) if s.size > 1 else 0.0,
        "min": float(s.min()),
        "max": float(s.max()),
        "scores": s.tolist(),
    }


def record_seed(problem: Any, tuning_seed: int) -> int:
    """Noise seed of a run's ``evaluate`` record: the tuning seed when the problem's episodes
    are noisy, else 0 (what ``pidgym evaluate`` uses by default)."""
    return int(tuning_seed) if problem.uses_noise else 0


def heldout_scenarios(
    problem: Any, n: int, exclude: int | None = None
) -> tuple[list[Any], np.ndarray]:
    """``(contexts, noise_seeds (n,))`` of ``n`` held-out episodes from the one stream
    (noise seed ``exclude`` skipped)."""
    seeds = heldout_noise_seeds(n, exclude=exclude)
    return problem.heldout_contexts(n), seeds


def record_at(problem: Any, x: np.ndarray, seed: int) -> dict[str, Any]:
    """The ``evaluate`` record of gains ``x (dim,)`` with noise seed ``seed``."""
    x = problem.check_gains(np.asarray(x, dtype=float).reshape(1, -1))
    ctxs = problem.record_contexts()
    k = len(ctxs)
    X = np.repeat(x, k, axis=0)
    batch = problem.evaluate(X, ctxs, np.full(k, int(seed), dtype=np.int64))
    return problem.combine_records([problem.record(X, batch, j, int(seed)) for j in range(k)])


def record_and_heldout(
    problem: Any, x: np.ndarray, n: int, noise_seed: int
) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(evaluate record, held-out summary)`` of gains ``x (dim,)`` for a run whose derived
    noise seed is ``noise_seed`` (module docstring); the held-out episodes are one batched
    call."""
    tuning = problem.tuning_noise_seed(noise_seed)
    rseed = record_seed(problem, tuning)
    x = problem.check_gains(np.asarray(x, dtype=float).reshape(1, -1))
    rec = record_at(problem, x[0], rseed)  # alone, so it equals `pidgym evaluate` bit for bit
    if not int(n):
        return rec, summary_stats(np.array([]))
    ctxs, seeds = heldout_scenarios(problem, n, exclude=tuning if problem.uses_noise else rseed)
    batch = problem.evaluate(np.repeat(x, len(ctxs), axis=0), ctxs, seeds)
    ho = summary_stats(heldout_score(batch, problem))
    ho["diverged"] = int(batch.diverged.sum())
    ho.update(problem.heldout_extras(batch, seeds))
    return rec, ho


def evaluate_record(problem: Any, x: np.ndarray, noise_seed: int) -> dict[str, Any]:
    """The ``evaluate`` record of :func:`record_and_heldout`."""
    return record_and_heldout(problem, x, 0, noise_seed)[0]


def heldout_scores(problem: Any, x: np.ndarray, n: int, noise_seed: int) -> dict[str, Any]:
    """The held-out summary of :func:`record_and_heldout`."""
    return record_and_heldout(problem, x, n, noise_seed)[1]
