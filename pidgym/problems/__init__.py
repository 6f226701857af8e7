"""Tuning problems: the one abstraction every plant implements and every tool consumes.

:class:`~pidgym.problems.base.Problem` (search space, typed options, contexts, batched
``evaluate``, records, figures), the registry (:func:`make_problem`,
:func:`available_problems`, entry-point group ``pidgym.problems``) and the built-in
problems: the Delta robot (``delta``, ``delta-tracking``, ``delta-monje``) and the
exoskeleton (``exo``, ``exo-fitness``, ``exo-fitness-both``, ``exo-fitness-paper``).
Plant modules are imported when a problem of theirs is built.
"""

from __future__ import annotations

from pidgym.problems.base import Problem, summary_stats
from pidgym.problems.batch import EpisodeBatch
from pidgym.problems.heldout import HELDOUT_ENTROPY, NOISE_SEED_HIGH, heldout_noise_seeds
from pidgym.problems.registry import (
    PROBLEMS,
    ProblemInfo,
    available_problems,
    make_problem,
    problem_accepts,
    problem_info,
    register_problem,
)

__all__ = [
    "HELDOUT_ENTROPY",
    "NOISE_SEED_HIGH",
    "PROBLEMS",
    "EpisodeBatch",
    "Problem",
    "ProblemInfo",
    "available_problems",
    "heldout_noise_seeds",
    "make_problem",
    "problem_accepts",
    "problem_info",
    "register_problem",
    "summary_stats",
]
