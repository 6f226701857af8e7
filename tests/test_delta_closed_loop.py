"""Closed-loop Delta simulation: CTC facts, the paper's Table VI, batching, divergence."""

from __future__ import annotations

import numpy as np
import pytest

from pidgym.controllers.pid import PIDGains
from pidgym.errors import ConfigError
from pidgym.systems.delta.episode import DIVERGED_COST, evaluate_delta
from pidgym.systems.delta.paper import PAPER_TABLES, paper_controllers
from pidgym.systems.delta.problem import DeltaProblem
from pidgym.systems.delta.scenarios import make_scenario
from pidgym.systems.delta.simulate import simulate_delta

UNSTABLE = np.array([1e4, 0.01, 1e-4])  # Routh-unstable, closed-loop pole at +33.8 rad/s


def _stack(*gains: PIDGains) -> PIDGains:
    return PIDGains.parallel(
        np.array([float(np.ravel(g.kp)[0]) for g in gains]),
        np.array([float(np.ravel(g.ki)[0]) for g in gains]),
        np.array([float(np.ravel(g.kd)[0]) for g in gains]),
        np.array([float(np.ravel(g.tf)[0]) for g in gains]),
    )


def test_exact_ctc_error_is_tiny_and_shrinks_with_the_control_period(short_path):
    g = paper_controllers()["paper"]
    rms = {}
    for ts in (2e-3, 1e-3, 5e-4):
        sc = make_scenario("nominal", waypoints=short_path, ts=ts)
        run = simulate_delta(g, sc, 0)
        err = np.rad2deg(run.reference.theta[None] - run.theta)
        rms[ts] = float(np.sqrt(np.mean(err**2)))
    # exact model + feed-forward: the only error is the zero-order hold, O(ts)
    assert rms[1e-3] < 0.01  # degrees, ~100x below the paper's Table IV
    assert 1.5 < rms[2e-3] / rms[1e-3] < 2.6
    assert 1.5 < rms[1e-3] / rms[5e-4] < 2.6


def test_no_feedforward_error_is_much_larger(short_path):
    g = paper_controllers()["paper"]
    with_ff = simulate_delta(g, make_scenario("nominal", waypoints=short_path), 0)
    without = simulate_delta(
        g, make_scenario("nominal", waypoints=short_path, feedforward=False), 0
    )
    e1 = np.abs(with_ff.reference.theta - with_ff.theta).max()
    e2 = np.abs(without.reference.theta - without.theta).max()
    assert e2 > 20 * e1


@pytest.mark.slow
def test_robust_scenario_reproduces_table_vi():
    ctrls = paper_controllers()
    g = _stack(ctrls["paper"], ctrls["ref2"])
    sc = make_scenario("robust")
    batch = evaluate_delta(g, [sc, sc], np.array([0, 0]))
    paper_rms = batch.metrics["rms_joint_deg"][0]
    ref2_rms = batch.metrics["rms_joint_deg"][1]
    table_paper = np.array(PAPER_TABLES[("robust", "paper")][1])
    # within 20 % of Table VI's joint RMS, and better than the ref. [2] controller
    assert np.all(np.abs(paper_rms / table_paper - 1) < 0.20)
    assert np.all(paper_rms < ref2_rms)
    assert not batch.diverged.any()


def test_batched_equals_single_including_a_diverging_row(short_path):
    task = DeltaProblem(scenario="robust", waypoints=short_path)
    x = np.array([[1853.4, 1073.7, 0.0413], UNSTABLE, [583.42, 0.19369, 0.069431]])
    ctx = [task.default_context()] * 3
    seeds = np.array([3, 4, 5])
    batch = task.evaluate(x, ctx, seeds)
    assert batch.diverged.tolist() == [False, True, False]
    for i in range(3):
        single = task.evaluate(x[i : i + 1], ctx[:1], seeds[i : i + 1])
        np.testing.assert_array_equal(single.cost, batch.cost[i : i + 1])
        for key, value in single.metrics.items():
            # simulation metrics are bit-identical; the vectorised frequency figures may
            # differ in the last ulp between batch sizes (SIMD reduction order)
            np.testing.assert_allclose(value[0], batch.metrics[key][i], rtol=1e-12, err_msg=key)


def test_divergence_gets_a_finite_documented_penalty(short_path):
    task = DeltaProblem(scenario="robust", waypoints=short_path)
    batch = task.evaluate(UNSTABLE[None], [task.default_context()], [0])
    assert batch.diverged[0]
    assert DIVERGED_COST <= batch.cost[0] <= 2 * DIVERGED_COST
    info = batch.info(0)
    assert info["rms_joint_deg"] is None
    assert info["rms_joint_deg_reason"].startswith("diverged at t =")
    assert 0 < info["t_diverged_s"] < 1.0


def test_noise_seed_controls_the_noise(short_path):
    task = DeltaProblem(scenario="robust", waypoints=short_path, frequency=False)
    x = np.array([[1853.4, 1073.7, 0.0413]] * 3)
    b = task.evaluate(x, [task.default_context()] * 3, [1, 1, 2])
    assert b.cost[0] == b.cost[1]
    assert b.cost[0] != b.cost[2]


def test_payload_mismatch_adds_error(short_path):
    g = paper_controllers()["paper"]
    nominal = simulate_delta(g, make_scenario("nominal", waypoints=short_path), 0)
    heavy = simulate_delta(g, make_scenario("payload", waypoints=short_path, payload=1.0), 0)
    e0 = np.abs(nominal.reference.theta - nominal.theta).mean()
    e1 = np.abs(heavy.reference.theta - heavy.theta).mean()
    assert e1 > 10 * e0


def test_torque_limit_saturates(short_path):
    from dataclasses import replace

    sc = make_scenario("nominal", waypoints=short_path)
    sc = replace(sc, plant=replace(sc.plant, torque_limit=2.0))
    run = simulate_delta(paper_controllers()["paper"], sc, 0)
    assert np.nanmax(np.abs(run.tau)) <= 2.0 + 1e-12


def test_bad_scenarios_raise_clear_errors():
    with pytest.raises(ConfigError, match="unknown Delta scenario"):
        make_scenario("robustt")
    with pytest.raises(ConfigError, match="unknown scenario field"):
        make_scenario("robust", noise=1.0)
    with pytest.raises(ConfigError, match="substeps"):
        make_scenario("robust", substeps=0)
    with pytest.raises(ConfigError, match="noise_deg"):
        make_scenario("robust", noise_deg=-1.0)


def test_bad_gains_raise_clear_errors(short_path):
    task = DeltaProblem(scenario="nominal", waypoints=short_path)
    with pytest.raises(ValueError, match="NaN"):
        task.evaluate(np.array([[np.nan, 1.0, 0.1]]), [task.default_context()], [0])
    with pytest.raises(ValueError, match="shape"):
        task.evaluate(np.array([[1.0, 1.0]]), [task.default_context()], [0])


def test_compiled_metrics_equal_the_numpy_reference(short_path):
    from pidgym.systems.delta.episode import episode_metrics

    task = DeltaProblem(scenario="robust", waypoints=short_path)
    x = np.array([[1853.4, 1073.7, 0.0413], UNSTABLE, [583.42, 0.19369, 0.069431]])
    scs = [task.default_context()] * 3
    run = simulate_delta(task.gains(x), scs, [0, 1, 2])
    m_c, r_c = episode_metrics(run, scs, "compiled")
    m_n, r_n = episode_metrics(run, scs, "numpy")
    assert r_c == r_n
    assert set(m_c) == set(m_n)
    for key in m_c:
        np.testing.assert_allclose(m_c[key], m_n[key], rtol=1e-10, atol=1e-13, err_msg=key)
