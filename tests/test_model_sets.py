"""Model sets: reproducible draws, aggregation against numpy, and the Delta worst case."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from pidgym.errors import ConfigError, ShapeError
from pidgym.problems import make_fitness, make_problem
from pidgym.problems.model_sets import ModelSet, aggregate
from pidgym.systems.delta.goals import (
    MODEL_SETS,
    POSE_SAMPLES,
    loop_gain_factors,
    model_scenarios,
)

L = np.array(
    [
        [3.0, 1.0, 2.0, 5.0, 4.0, 0.0, 9.0, 6.0, 7.0, 8.0],
        [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
        [-2.0, 0.5, 0.25, -1.0, 10.0, 3.0, 2.0, 2.0, 1.0, 0.0],
    ]
)


def test_aggregate_matches_numpy_on_a_hand_made_batch():
    np.testing.assert_array_equal(aggregate(L, "worst"), L.max(axis=1))
    np.testing.assert_allclose(aggregate(L, "mean"), L.mean(axis=1))
    # CVaR 0.9 of 10 models: the single worst; 0.7: the mean of the 3 worst
    np.testing.assert_array_equal(aggregate(L, "cvar", 0.9), L.max(axis=1))
    top3 = np.sort(L, axis=1)[:, -3:].mean(axis=1)
    np.testing.assert_allclose(aggregate(L, "cvar", 0.7), top3)
    np.testing.assert_allclose(aggregate(L, "cvar", 0.0), L.mean(axis=1))
    # first row by hand: worst 3 of 3,1,2,5,4,0,9,6,7,8 are 9, 8, 7
    assert aggregate(L[:1], "cvar", 0.7)[0] == pytest.approx(8.0)


def test_worst_ge_cvar_ge_mean_ge_best():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(200, 13))
    w, c, m = aggregate(X, "worst"), aggregate(X, "cvar", 0.9), aggregate(X, "mean")
    assert np.all(w >= c) and np.all(c >= m) and np.all(m >= X.min(axis=1))


def test_aggregate_errors():
    with pytest.raises(ConfigError, match="aggregate='median'"):
        aggregate(L, "median")
    with pytest.raises(ConfigError, match="cvar level"):
        aggregate(L, "cvar", 1.0)
    with pytest.raises(ShapeError, match="losses must be"):
        aggregate(np.zeros(3))


def test_draws_are_reproducible_and_inside_the_ranges():
    ms = ModelSet({"a": (0.0, 0.5), "b": (0.8, 1.25)}, kind="sample", points=50, seed=7, log=("b",))
    A, B = ms.draw(), ModelSet(**{**vars(ms)}).draw()
    np.testing.assert_array_equal(A, B)
    assert not np.array_equal(A, ModelSet(ms.ranges, "sample", 50, 8, ("b",)).draw())
    assert A.shape == (50, 2)
    assert np.all((A[:, 0] >= 0) & (A[:, 0] <= 0.5) & (A[:, 1] >= 0.8) & (A[:, 1] <= 1.25))
    g = ModelSet({"a": (0.0, 0.5), "b": (0.8, 1.25)}, points=3, log=("b",)).draw()
    assert g.shape == (9, 2)
    np.testing.assert_allclose(np.unique(g[:, 1]), [0.8, 1.0, 1.25])  # geometric midpoint
    assert ModelSet.from_config(ms.to_config()).to_config() == ms.to_config()
    with pytest.raises(ConfigError, match="low <= high"):
        ModelSet({"a": (1.0, 0.0)})
    with pytest.raises(ConfigError, match="unknown keys"):
        ModelSet.from_config({"ranges": {"a": [0, 1]}, "typo": 1})


def test_delta_models_scale_the_plant_not_the_controller_model():
    p = make_problem("delta-monje")
    ms = MODEL_SETS["table-v-grid"]
    rows = ms.draw()
    assert rows.shape == (32, 5)
    scs = model_scenarios(p.scenario, rows, ms.names)
    i = 5
    v = dict(zip(ms.names, rows[i], strict=True))
    assert scs[i].plant.m1 == pytest.approx(p.scenario.plant.m1 * v["m1"])
    assert scs[i].plant.m4 == pytest.approx(v["payload"])
    assert scs[i].model == p.scenario.model
    # a heavier plant lowers the loop gain M^-1 M_hat
    k_light = loop_gain_factors(model_scenarios(p.scenario, [[0.0, 0.8, 0.8, 0.8, 0.8]], ms.names))
    k_heavy = loop_gain_factors(
        model_scenarios(p.scenario, [[0.5, 1.25, 1.25, 1.25, 1.25]], ms.names)
    )
    assert np.all(k_heavy < k_light)
    # plant == controller model: the gain is exactly 1
    same = replace(p.scenario, plant=p.scenario.model)
    np.testing.assert_allclose(loop_gain_factors([same]), 1.0, atol=1e-12)


def test_delta_worst_case_over_the_model_set():
    X = make_problem("delta-monje").reference_gains()["paper eq. 32"][None, :]
    losses = {}
    for how in ("worst", "cvar", "mean"):
        p = make_problem("delta-monje", objectives="ms,j", model_set="table-v", aggregate=how)
        losses[how] = make_fitness(p, 0)(X)[0]
    nominal = make_fitness(make_problem("delta-monje", objectives="ms,j"), 0)(X)[0]
    assert np.all(losses["worst"] >= losses["cvar"]) and np.all(losses["cvar"] >= losses["mean"])
    p = make_problem("delta-monje", objectives="ms", model_set="table-v", aggregate="mean")
    vals = p.goal_values(X, ["ms"], 0)["ms"]
    assert vals.shape == (1, 9 * 3 * POSE_SAMPLES)  # 9 models x 3 loop gains x poses
    assert losses["mean"][0] == pytest.approx(vals.mean())
    assert math.isfinite(nominal[0]) and nominal[0] != losses["worst"][0]
