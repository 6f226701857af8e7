"""Tuning problems: the protocol every plant implements and the generic code over it.

:class:`~pidgym.problems.protocol.ProblemProtocol` is what a plant implements (search space,
typed options, contexts, batched ``evaluate``, records, figures);
:class:`~pidgym.problems.base.Problem` is a base class with its shared defaults. Generic code
calls free functions over a problem and its :class:`EpisodeBatch`: :func:`score` (the one
number minimised, :mod:`~pidgym.problems.score`), the fitness, goal losses and violations
(:mod:`~pidgym.problems.fitness`), records and held-out scores
(:mod:`~pidgym.problems.records`). The registry (:func:`make_problem`,
:func:`available_problems`) holds the problems the plant packages declare in their
catalogues (``delta``, ``delta-monje``, ``exo``, ``loop``, ``ah-*``, ...; entry-point group
``pidgym.systems``) and single plug-in problems (group ``pidgym.problems``). Plant modules
are imported when a problem of theirs is built.
"""

from __future__ import annotations

from pidgym.problems.base import Problem
from pidgym.problems.batch import EpisodeBatch
from pidgym.problems.fitness import (
    Fitness,
    all_violations,
    context_fitness,
    goal_losses,
    make_fitness,
)
from pidgym.problems.heldout import HELDOUT_ENTROPY, NOISE_SEED_HIGH, heldout_noise_seeds
from pidgym.problems.protocol import ProblemProtocol
from pidgym.problems.records import (
    evaluate_record,
    heldout_scenarios,
    heldout_scores,
    record_and_heldout,
    record_at,
    record_seed,
    summary_stats,
)
from pidgym.problems.registry import (
    PROBLEMS,
    ProblemInfo,
    available_problems,
    make_problem,
    problem_accepts,
    problem_info,
    register_problem,
)
from pidgym.problems.score import (
    heldout_score,
    objective_batch,
    score,
    tuning_batch,
    tuning_score,
)

__all__ = [
    "HELDOUT_ENTROPY",
    "NOISE_SEED_HIGH",
    "PROBLEMS",
    "EpisodeBatch",
    "Fitness",
    "Problem",
    "ProblemInfo",
    "ProblemProtocol",
    "all_violations",
    "available_problems",
    "evaluate_record",
    "context_fitness",
    "goal_losses",
    "heldout_scenarios",
    "heldout_score",
    "heldout_scores",
    "heldout_noise_seeds",
    "make_fitness",
    "make_problem",
    "objective_batch",
    "problem_accepts",
    "problem_info",
    "record_and_heldout",
    "record_at",
    "record_seed",
    "register_problem",
    "score",
    "summary_stats",
    "tuning_batch",
    "tuning_score",
]
