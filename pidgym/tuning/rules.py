"""Classic tuning rules as tuning runs: ``pidgym tune PROBLEM --rule NAME``.

:func:`run_rule` applies a rule of :mod:`pidgym.controllers.tuning_rules` (its experiment and
model fit on the problem's simulated plant, then the formula) to a problem whose plant is an
LTI loop — the ``ah-<family>`` problems, ``loop`` and loop spec files — and writes the same
files as an optimiser run: ``config.json`` and ``best.json`` with ``best_gains``,
``best_cost``, ``feasible``, ``evaluate`` (the ``pidgym evaluate`` record of those gains) and
``rule`` (the rule's fitted model, experiment and citation). ``optimizer`` is
``"rule:<name>"``, ``n_evals`` 1 (the evaluation of the gains; the rule's own experiment is
not counted). Campaign reports read these records as baseline rows.

Gains are mapped to the problem's columns: parallel ``kp, ki, kd``; standard form
``kp, ti, td`` (``K, Ti, Td``); a free filter column ``tf`` gets ``Td/10`` (``N = 10``). With a
fixed filter the rule's ``kd`` is used as it is, with the problem's filter.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.controllers.tuning_rules import apply_rule, rules
from pidgym.errors import ConfigError
from pidgym.jsonio import to_jsonable, write_json
from pidgym.problems import evaluate_record, make_problem, tuning_score
from pidgym.provenance import provenance

TF_RATIO = 10.0
"""``N`` of ``tf = Td/N`` for a free filter column."""


def lti_plant_of(problem: Any) -> tuple[np.ndarray, np.ndarray, float]:
    """``(num, den, delay)`` of a problem's continuous LTI plant, or a one-line ConfigError."""
    if hasattr(problem, "plant_tf"):
        return problem.plant_tf
    spec = getattr(problem, "spec", None)
    plant = getattr(spec, "plant", None)
    if plant is None or not hasattr(plant, "A") or getattr(plant, "dt", None) is not None:
        raise ConfigError(
            f"--rule needs a problem whose plant is a continuous LTI loop (ah-<family>, loop or "
            f"a loop TOML); {problem.name!r} is not"
        )
    import control

    tf = control.ss2tf(control.ss(plant.A, plant.B.reshape(-1, 1), plant.C.reshape(1, -1),
                                  np.array([[plant.D]])))  # fmt: skip
    num = np.asarray(tf.num[0][0], dtype=float)
    den = np.asarray(tf.den[0][0], dtype=float)
    tiny = np.abs(num) <= 1e-10 * np.abs(num).max()
    lead = int(np.argmax(~tiny))
    return num[lead:], den, float(plant.delay)


def rule_gains(problem: Any, g: Mapping[str, Any]) -> np.ndarray:
    """The rule's gains ``g`` as a ``(dim,)`` row in the problem's columns (module docstring)."""
    cols = {"kp": g["kp"], "ki": g["ki"], "kd": g["kd"], "ti": g["Ti"], "td": g["Td"],
            "tf": g["Td"] / TF_RATIO}  # fmt: skip
    try:
        return np.array([float(cols[n]) for n in problem.space.names])
    except KeyError as e:
        raise ConfigError(f"--rule cannot set the gain column {e.args[0]!r}") from None


def run_rule(
    problem_name: str,
    rule: str,
    out: str | os.PathLike[str] | None = None,
    problem_options: Mapping[str, Any] | None = None,
    rule_options: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Apply ``rule`` to ``problem_name`` (module docstring); write ``out`` if given.

    Parameters
    ----------
    problem_name : str
        Registered problem or loop spec file with an LTI plant.
    rule : {"zn_step", "zn_ultimate", "simc", "amigo", "lambda"}
    out : path, optional
        Result folder (``config.json``, ``best.json``).
    problem_options, rule_options : mapping, optional
        Problem options; keyword options of :func:`~pidgym.controllers.tuning_rules.apply_rule`.

    Returns
    -------
    dict
        The run record (module docstring).
    """
    if rule not in rules():
        raise ConfigError(f"unknown tuning rule {rule!r}; valid: {', '.join(rules())}")
    popts = dict(problem_options or {})
    problem = make_problem(problem_name, **popts)
    num, den, delay = lti_plant_of(problem)
    structure = getattr(getattr(problem, "spec", None), "controller", None)
    structure = getattr(structure, "structure", "pi")
    g = apply_rule(rule, num, den, delay, structure, **dict(rule_options or {}))
    x = rule_gains(problem, g)
    evaluate = evaluate_record(problem, x, 0)
    best = float(tuning_score(problem, x[None, :], problem.tuning_noise_seed(0))[0])
    viol = evaluate.get("violations") or {}
    scenario = popts.get("scenario")
    run_id = f"{problem_name}{'@' + scenario if scenario else ''}/rule:{rule}"
    record = {
        "run_id": run_id,
        "status": "ok",
        "problem": problem_name,
        "scenario": scenario,
        "plant": problem.family,
        "optimizer": f"rule:{rule}",
        "seed": 0,
        "problem_options": popts,
        "best_x": x.tolist(),
        "best_gains": problem.gains_dict(x),
        "best_cost": best,
        "best_violation": float(max(viol.values(), default=0.0)),
        "feasible": bool(evaluate.get("feasible", True)),
        "n_evals": 1,
        "n_iters": 0,
        "stop_reasons": ["rule"],
        "history": [[1, best]],
        "cost_label": problem.cost_label,
        "heldout_label": problem.heldout_label,
        "heldout": {"n": 0, "scores": []},
        "evaluate": evaluate,
        "rule": {
            k: g[k]
            for k in (
                "rule",
                "structure",
                "citation",
                "K",
                "Ti",
                "Td",
                "series",
                "model",
                "experiment",
            )
        },  # fmt: skip
    }
    record = json.loads(json.dumps(to_jsonable(record)))
    if out is not None:
        path = Path(out)
        path.mkdir(parents=True, exist_ok=True)
        config = {"run_id": run_id, "rule": rule, "rule_options": dict(rule_options or {}),
                  "problem": to_jsonable(problem.describe())}  # fmt: skip
        write_json(path / "config.json", {**config, "provenance": provenance()})
        write_json(path / "best.json", {**record, "provenance": provenance()})
    return record
