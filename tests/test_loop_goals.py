"""Tuning goals and model sets on user loops, against independent facts."""

from __future__ import annotations

import control
import numpy as np
import pytest

from pidgym.errors import ConfigError
from pidgym.problems import make_fitness, make_problem
from pidgym.systems.loop.problem import loop_problem

G3 = control.tf([1.0], [1.0, 3.0, 3.0, 1.0])


def _prob(**kw):
    return loop_problem(G3, structure="pi", period=0.01, horizon=30.0, **kw)


def test_ms_goal_equals_python_control_peak_sensitivity():
    p = _prob(goals="ms<=1.6")
    kp, ki = 1.0, 0.4
    v = p.goal_values(np.array([[kp, ki]]), ["ms", "pm"], 0)
    L = control.tf([kp, ki], [1.0, 0.0]) * G3
    w = np.logspace(-3, 2, 200_000)
    ms = np.max(np.abs(1.0 / (1.0 + L(1j * w))))
    _, pm, _, _, _, _ = control.stability_margins(L)
    assert v["ms"][0, 0] == pytest.approx(ms, rel=1e-3)
    assert v["pm"][0, 0] == pytest.approx(pm, rel=1e-3)


def test_gain_and_time_scale_models_obey_the_loop_identities():
    """C·(kP) = (kC)·P, and C(s)P(τs) has the peaks of the PI (kp, ki·τ) on P (s' = τs)."""
    k, tau = 1.7, 2.5
    ms = {"ranges": {"gain": [k, k], "time_scale": [tau, tau]}, "kind": "grid", "points": 1}
    p = _prob(model_set=ms, objectives="ms")
    nominal = _prob(objectives="ms")
    x = np.array([[0.6, 0.3]])
    got = p.goal_values(x, ["ms", "mt"], 0)
    want = nominal.goal_values(np.array([[0.6 * k, 0.3 * k * tau]]), ["ms", "mt"], 0)
    for g in ("ms", "mt"):
        assert got[g][0, 0] == pytest.approx(want[g][0, 0], rel=1e-3)


def test_worst_case_objective_over_a_model_set():
    ms = {"ranges": {"gain": [0.8, 1.25], "delay": [0.0, 0.4]}, "kind": "grid", "points": 2}
    worst = _prob(model_set=ms, objectives="ms", aggregate="worst")
    mean = _prob(model_set=ms, objectives="ms", aggregate="mean")
    x = np.array([[0.8, 0.3], [0.4, 0.2]])
    per_model = worst.goal_values(x, ["ms"], 0)["ms"]
    assert per_model.shape == (2, 4)
    fw, fm = make_fitness(worst, 0)(x)[0], make_fitness(mean, 0)(x)[0]
    np.testing.assert_allclose(fw, per_model.max(axis=1))
    np.testing.assert_allclose(fm, per_model.mean(axis=1))
    assert np.all(fw >= fm)


def test_goals_constrain_tuning_and_bad_names_are_errors():
    from pidgym.optimizers import minimize

    p = make_problem("loop", goals="ms<=1.3")
    res = minimize(make_fitness(p, 0), p.space, "de", 600, seed=0)
    assert res.feasible
    assert p.goal_values(res.best_x[None], ["ms"], 0)["ms"][0, 0] <= 1.3 * (1 + 1e-9)
    with pytest.raises(ConfigError, match="model_set"):
        make_problem("loop", model_set={"ranges": {"mass": [1, 2]}})
    with pytest.raises(ConfigError):
        make_problem("loop", goals="j<=1")  # the Delta's flat phase is not a loop goal
