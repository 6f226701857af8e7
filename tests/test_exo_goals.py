"""Exoskeleton goals and model sets: goal values against the simulated time series computed by
hand (forward kinematics, Jacobian and integrals written out here), one-model sets against the
nominal evaluation, aggregate identities, one batched simulation per call, and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pidgym.errors import ConfigError
from pidgym.problems import make_fitness, make_problem, tuning_score
from pidgym.problems.model_sets import aggregate
from pidgym.systems.exo.goals import EXO_GOAL_NAMES, MODEL_SETS
from pidgym.systems.exo.scenarios import paper_zn_gains

ZN = paper_zn_gains()
X2 = np.vstack([ZN, ZN * [1.5, 1.0, 0.8, 1.5, 1.0, 0.8]])


def _fk_jac(q, l1, l2):
    """Wrist position (vertical reference, 0 = hanging down) and Jacobian, by hand."""
    q1, q12 = q[..., 0], q[..., 0] + q[..., 1]
    p = np.stack([l1 * np.sin(q1) + l2 * np.sin(q12), -l1 * np.cos(q1) - l2 * np.cos(q12)], -1)
    J = np.empty((*q.shape[:-1], 2, 2))
    J[..., 0, 0] = l1 * np.cos(q1) + l2 * np.cos(q12)
    J[..., 0, 1] = l2 * np.cos(q12)
    J[..., 1, 0] = l1 * np.sin(q1) + l2 * np.sin(q12)
    J[..., 1, 1] = l2 * np.sin(q12)
    return p, J


def test_goal_values_equal_the_time_series_by_hand():
    # paper preset: recorded at every integration sample, J at the human's posture
    p = make_problem("exo-fitness-paper")
    names = list(EXO_GOAL_NAMES)
    v = p.goal_values(X2, names)
    res = p.simulate(X2, [p.default_context()] * 2)
    assert not res.diverged.any()
    t, dt, deg = res.t, res.dt, 180.0 / np.pi
    e = res.q_m - res.q_h  # (2, n, 2) rad, every sample
    assert e.shape[1] == int(round(res.t_end / dt)) + 1
    prm = p.preset.params
    pH, JH = _fk_jac(res.q_h, prm.l1, prm.l2)
    pM, _ = _fk_jac(res.q_m, prm.l1, prm.l2)
    T = np.einsum("bnji,bnj->bni", JH, prm.kf * (pH - pM))  # Jᵀ f, N·m
    tr = np.trapezoid if hasattr(np, "trapezoid") else np.trapz
    hand = {
        "cost": np.mean(e**2, axis=(1, 2)),
        "rms": deg * np.sqrt(np.mean(e**2, axis=1)).mean(axis=1),
        "max_error": deg * np.abs(e).max(axis=(1, 2)),
        "iae": deg * dt * np.abs(e).sum(axis=(1, 2)),
        "ise": deg**2 * dt * (e**2).sum(axis=(1, 2)),
        "itae": deg * tr(t[None, :, None] * np.abs(e), t, axis=1).sum(axis=1),
        "peak_u": np.abs(res.current).max(axis=(1, 2)),
        "peak_torque": prm.kt * np.abs(res.current).max(axis=(1, 2)),
        "rms_u": np.sqrt((tr(res.current**2, t, axis=1) / t[-1]).mean(axis=1)),
        "interaction_rms": np.sqrt((tr(T**2, t, axis=1) / t[-1]).mean(axis=1)),
        "interaction_iae": tr(np.abs(T), t, axis=1).sum(axis=1),
        "interaction_ise": tr(T**2, t, axis=1).sum(axis=1),
        "interaction_itae": tr(t[None, :, None] * np.abs(T), t, axis=1).sum(axis=1),
        "interaction_peak": np.abs(T).max(axis=(1, 2)),
    }
    hand["rms_torque"] = prm.kt * hand["rms_u"]
    for k, h in hand.items():
        np.testing.assert_allclose(v[k][:, 0], h, rtol=1e-9, err_msg=k)
    # step metrics: overshoot relative to the commanded 0.5 rad step, the worse joint
    c = p.default_context()
    target = np.array(c.q0) + np.array(c.amplitude)
    over = 100 * np.maximum(0, (res.q_m.max(axis=1) - c.q0) / np.array(c.amplitude) - 1)
    np.testing.assert_allclose(v["overshoot"][:, 0], over.max(axis=1), rtol=1e-9)
    assert np.all(np.abs(res.q_m[:, -1] - target) < 0.5)  # sanity: the response is a step
    # the instantaneous step: at t = 0 the human is 0.5 rad ahead, the spring torque is kf·l²-sized
    assert np.all(np.abs(T[:, 0]).max(axis=1) > 0.1 * prm.kf * prm.l2**2)


def test_one_model_set_equals_the_nominal_evaluation():
    nominal = make_problem("exo")
    c = nominal.default_context()
    one = make_problem(
        "exo",
        model_set={
            "ranges": {"kf": [c.kf, c.kf], "payload": [0.0, 0.0], "amplitude": [1.0, 1.0]},
            "points": 1,
        },
    )
    names = ["cost", "iae", "interaction_rms", "peak_torque"]
    a, b = nominal.goal_values(X2, names), one.goal_values(X2, names)
    batch = nominal.evaluate(X2, [c, c])
    np.testing.assert_array_equal(a["cost"][:, 0], batch.cost)
    for k in names:
        assert a[k].shape == b[k].shape == (2, 1)
        np.testing.assert_array_equal(a[k], b[k])
    # test="both": the cost goal is the tuning objective (mean of the two tests)
    both = make_problem("exo-fitness-both")
    np.testing.assert_allclose(
        both.goal_values(X2, ["cost"])["cost"][:, 0], tuning_score(both, X2, 0), rtol=1e-12
    )


def test_model_values_equal_direct_evaluations_and_aggregates(monkeypatch):
    import pidgym.systems.exo.problem as exo_mod

    p = make_problem("exo", model_set="interface", objectives="iae")
    calls = []
    real = exo_mod.simulate_contexts
    monkeypatch.setattr(
        exo_mod,
        "simulate_contexts",
        lambda pre, g, ctxs, **kw: calls.append(len(ctxs)) or real(pre, g, ctxs, **kw),
    )
    v = p.goal_values(X2, ["iae", "peak_u"])
    assert calls == [2 * 9]  # population × models in one batched simulation
    models = MODEL_SETS["interface"].draw()
    ctx = p.default_context()
    from dataclasses import replace

    direct = []
    for kf, pay in models:
        c = replace(ctx, kf=float(kf), payload_kg=float(pay))
        res = real(p.preset, X2, [c, c])
        direct.append(np.degrees(res.dt * res.sum_abs.sum(axis=1)))
    np.testing.assert_allclose(v["iae"], np.array(direct).T, rtol=1e-12)
    assert np.ptp(v["iae"], axis=1).min() > 0  # the models differ
    worst, cvar, mean = (aggregate(v["iae"], h, 0.7) for h in ("worst", "cvar", "mean"))
    assert np.all(worst >= cvar) and np.all(cvar >= mean)
    np.testing.assert_allclose(cvar, np.sort(v["iae"], axis=1)[:, -3:].mean(axis=1))
    f = make_problem("exo", model_set="interface", objectives="iae", aggregate="mean")
    np.testing.assert_allclose(make_fitness(f, 0)(X2), mean, rtol=1e-12)


def test_posture_and_amplitude_models_move_the_motion():
    p = make_problem("exo", model_set={"ranges": {"q1": [0.2, 0.4], "amplitude": [0.5, 1.0]}})
    ctxs, c = p.goal_contexts()
    assert c == 1 and len(ctxs) == 4
    assert {x.q0[0] for x in ctxs} == {0.2, 0.4}
    assert {x.amplitude for x in ctxs} == {(0.25, 0.25), (0.5, 0.5)}
    assert all(x.q0[1] == p.default_context().q0[1] for x in ctxs)
    # a smaller motion needs less interaction torque
    v = p.goal_values(ZN[None, :], ["interaction_iae"])["interaction_iae"][0]
    assert v[0] < v[1] and v[2] < v[3]  # (q1, amplitude) grid order: amplitude fastest


def test_pareto_fitness_and_hard_goals():
    p = make_problem("exo", objectives="interaction_rms,peak_torque", goals="max_error<=30")
    f, viol = make_fitness(p, 0)(X2)
    assert f.shape == (2, 2) and viol.shape == (2, 1)
    v = p.goal_values(X2, ["interaction_rms", "peak_torque", "max_error"])
    np.testing.assert_allclose(f, np.column_stack([v["interaction_rms"], v["peak_torque"]]))
    np.testing.assert_allclose(viol[:, 0], np.maximum(0, v["max_error"][:, 0] - 30))


@pytest.mark.parametrize(
    "opts, match",
    [
        ({"model_set": "nope"}, "unknown; valid"),
        ({"model_set": {"ranges": {"mass": [1, 2]}}}, "parameters.*unknown"),
        ({"model_set": {"ranges": {"kf": [0, 2]}}}, "kf"),
        ({"objectives": "overshoot", "test": "sinusoid"}, "need a step test"),
        ({"objectives": "j"}, "cannot compute goal"),
    ],
)
def test_bad_goal_options_are_one_line_errors(opts, match):
    with pytest.raises(ConfigError, match=match):
        make_problem("exo", **opts)


def test_cli_tune_exo_writes_a_front(tmp_path):
    from pidgym.cli import main

    out = tmp_path / "run"
    rc = main(
        [
            "tune",
            "exo",
            "--optimizer",
            "nsga2",
            "--budget",
            "16",
            "--config",
            "pop_size=8",
            "--objectives",
            "interaction_rms,itae",
            "--goal",
            "peak_u<=12",
            "--model-set",
            "posture",
            "--heldout",
            "0",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert rc == 0
    best = json.loads((out / "best.json").read_text())
    assert best["pareto"]["objectives"] == ["interaction_rms (N·m)", "itae (deg·s²)"]
    assert best["spec"]["problem_options"]["model_set"] == "posture"
    assert (out / "pareto.csv").exists()
