"""The goal options of every problem that computes tuning goals, and their parsing.

:data:`GOAL_OPTIONS` (``goals``, ``objectives``, ``model_set``, ``aggregate``,
``cvar_level``) and :func:`parse_goal_options` (options -> parsed goals of
:mod:`pidgym.problems.goals`); the goal fitness is :mod:`pidgym.problems.fitness`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from pidgym.options import Option
from pidgym.problems.model_sets import ModelSet

__all__ = ["GOAL_OPTIONS", "parse_goal_options"]

GOAL_OPTIONS = (
    Option(
        "goals",
        str,
        None,
        "hard-limit tuning goals, e.g. 'ms<=1.6;gm>=6db' (docs/goals.md)",
        none_ok=True,
        accept=(list, tuple),
    ),
    Option(
        "objectives",
        str,
        None,
        "goals to minimise instead of the objective, e.g. 'j,ms' (>= 2: a Pareto front)",
        none_ok=True,
        accept=(list, tuple),
    ),
    Option(
        "model_set",
        str,
        None,
        "plant models the goals are evaluated over (a preset name or a mapping)",
        none_ok=True,
        accept=(dict, ModelSet),
    ),
    Option(
        "aggregate",
        str,
        "worst",
        "objective over the model set: worst, mean or cvar (hard goals: always worst)",
        choices=("worst", "mean", "cvar"),
    ),
    Option("cvar_level", float, 0.9, "CVaR level α (aggregate=cvar)", low=0.0, high=0.99),
)
"""Options of every problem that computes tuning goals (:mod:`pidgym.problems.goals`)."""


def parse_goal_options(options: Mapping[str, Any], supported: Sequence[str], owner: str):
    """``(goals, objectives)`` tuples of :class:`~pidgym.problems.goals.Goal` from options."""
    if options.get("goals") is None and options.get("objectives") is None:
        return (), ()
    from pidgym.problems.goals import check_supported, parse_goals, parse_objectives

    goals = parse_goals(options.get("goals"), f"{owner}: goal")
    objectives = parse_objectives(options.get("objectives"), f"{owner}: objective")
    check_supported(goals + objectives, supported, owner)
    return goals, objectives
