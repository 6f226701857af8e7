"""What the campaign report (:mod:`pidgym.tuning.report`) asks of a run's problem.

The problem rebuilt from a run record's name and options, its published reference gains
scored like a run (tuning cost and held-out median), and the classic-rule section
(:mod:`pidgym.tuning.report_rules`); the auxiliary parts report their own failure as a line
of the report instead of raising.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.tuning.report_format import _fmt


def _rules_lines(out: Path, records: list[dict[str, Any]], json_out: dict[str, Any]) -> list[str]:
    """Classic-rule rows when the campaign's problems have rules (:mod:`.report_rules`)."""
    from pidgym.tuning.report_rules import rules_section

    try:
        return rules_section(out, records, json_out)
    except Exception as exc:  # auxiliary, like the figures
        return [f"\n(classic-rule section failed: {type(exc).__name__}: {exc})\n"]


def _problem_of(rec: Mapping[str, Any] | None):
    """The problem of a run record, rebuilt from its name and options (``None`` if it fails)."""
    if not rec:
        return None
    from pidgym.problems import make_problem

    try:
        return make_problem(rec["problem"], **_problem_options(rec))
    except Exception:  # noqa: BLE001 - a report of runs whose problem is gone still renders
        return None


def _reference_lines(rec: Mapping[str, Any], n_heldout: int) -> list[str]:
    """The published gains scored like a run (tuning cost with run seed 0's noise seed)."""
    from pidgym.problems import make_fitness, make_problem, record_and_heldout
    from pidgym.tuning.runner import tuning_noise_seed

    try:
        prob = make_problem(rec["problem"], **_problem_options(rec))
        refs = prob.reference_gains()
        lines = []
        noise = tuning_noise_seed(0)
        for label, x in refs.items():
            out = make_fitness(prob, noise)(x[None, :])
            f, v = out if isinstance(out, tuple) else (out, None)
            viol = 0.0 if v is None else float(np.sum(v))
            if prob.constraint is not None:
                viol += float(np.sum(prob.constraint(x[None, :])))
            _, ho = record_and_heldout(prob, x, n_heldout, noise)
            lines.append(
                f"Reference, {label} {np.round(x, 5).tolist()}: tuning cost {_fmt(float(f[0]))}"
                f" ({'feasible' if viol == 0 else f'violation {_fmt(viol)}'}), held-out median "
                f"{_fmt(ho.get('median'))} over {ho.get('n', 0)} draws.\n"
            )
        return lines
    except Exception as exc:  # auxiliary
        return [f"(reference gains not scored: {type(exc).__name__}: {exc})\n"]


def _problem_options(rec: Mapping[str, Any] | None) -> dict[str, Any]:
    """The problem options of a run (its spec's, which include the campaign scenario)."""
    if not rec:
        return {}
    return dict(rec.get("spec", {}).get("problem_options", {}))
