"""``pidgym evaluate PROBLEM --gains k=v,…``: one gain set of any registered problem.

``pidgym evaluate delta`` and ``pidgym evaluate exo`` have plant-specific flags (gain forms,
scenario overrides; :mod:`pidgym.systems.delta.cli`, :mod:`pidgym.systems.exo.cli`); every other
problem name takes ``--problem-option k=v`` (the problem's typed options), ``--seed`` and
``--json``, and writes the same record a tuning run stores under ``best.json["evaluate"]``.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.cli_common import fmt, parse_kv, require_keys, table, write_result
from pidgym.options import parse_options
from pidgym.problems import Problem, make_problem, record_at


def add_generic_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``pidgym evaluate PROBLEM`` for a registered problem."""
    p.add_argument("--gains", required=True, help="gains by name, k=v,… (the problem's space)")
    p.add_argument(
        "--problem-option",
        action="append",
        default=None,
        metavar="k=v,...",
        help="problem options (typed; true/false, numbers, names)",
    )
    p.add_argument("--seed", type=int, default=0, help="noise seed of the episode (default 0)")
    p.add_argument("--json", type=Path, default=None, metavar="FILE", help="write the record")


def gains_vector(problem: Problem, text: str) -> np.ndarray:
    """``(dim,)`` gains from ``k=v,…`` naming exactly the problem's gains."""
    values = parse_kv(text, what="gain")
    require_keys(values, problem.space.names)
    return np.array([values[n] for n in problem.space.names], dtype=float)


def print_record(problem: Problem, rec: dict[str, Any]) -> None:
    """A short human-readable summary of an ``evaluate`` record."""
    print(f"problem {problem.name!r}: gains {rec.get('gains')}")
    print(
        f"cost ({problem.cost_label if problem.objective == 'cost' else 'episode cost'}): "
        f"{fmt(rec.get('cost'))}; diverged {rec.get('diverged')}"
    )
    rows = [[k, fmt(v)] for k, v in problem.record_summary(rec) if not isinstance(v, bool)]
    if rows:
        print(table(["metric", "value"], rows))


def run_generic(name: str, argv: Sequence[str]) -> int:
    """Parse ``argv`` for problem ``name``, evaluate, print and optionally write JSON."""
    p = argparse.ArgumentParser(prog=f"pidgym evaluate {name}")
    add_generic_arguments(p)
    args = p.parse_args(list(argv))
    problem = make_problem(name, **parse_options(args.problem_option, what="problem option"))
    rec = record_at(problem, gains_vector(problem, args.gains), args.seed)
    print_record(problem, rec)
    if args.json is not None:
        write_result(args.json, rec)
        print(f"wrote {args.json}")
    return 0
