"""Closed-loop exoskeleton simulation: the reconstruction's §6.3 numbers, equilibrium,
stability of the two signs, limits, divergence, batched == single, compiled == pure numpy."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pidgym.errors import ConfigError, GainError, ShapeError
from pidgym.systems.exo.human import SinusoidMotion, SmoothStepMotion, StepMotion, pack_motions
from pidgym.systems.exo.pid import PAPER_ZN_GAINS, ExoPIDConfig, check_gains
from pidgym.systems.exo.problem import ExoProblem
from pidgym.systems.exo.robot import ExoParams
from pidgym.systems.exo.scenarios import DEFAULT, PAPER
from pidgym.systems.exo.simulate import closed_loop_rhs, initial_state, simulate_exo

Q0 = (0.3, 0.8)


def test_paper_step_matches_reconstruction_section_6_3():
    res = simulate_exo(
        PAPER_ZN_GAINS, PAPER.params, PAPER.controller, StepMotion(Q0, 0.5), vel_lim=1e4
    )
    assert not res.diverged[0]
    np.testing.assert_allclose(res.mae[0], [0.027, 0.023], atol=0.0015)
    np.testing.assert_allclose(res.rmse[0], [0.137, 0.106], atol=0.0015)
    y = (res.q_m[0] - np.array(Q0)) / 0.5
    assert (y[:, 0].max() - 1) * 100 == pytest.approx(0.4, abs=0.1)
    assert (y[:, 1].max() - 1) * 100 == pytest.approx(180, abs=5)
    assert res.q_m[0, :, 0].min() < 0.3 - 0.85  # the shoulder first swings ~0.9 rad the wrong way
    np.testing.assert_allclose(res.peak_current[0], [8.9e3, 2.7e3], rtol=0.02)


def test_paper_step_fitness_is_flat_in_the_gains():
    g = PAPER_ZN_GAINS[None, :] * np.array([[0.25], [4.0]])
    f = simulate_exo(g, PAPER.params, PAPER.controller, StepMotion(Q0, 0.5), vel_lim=1e4).mse
    np.testing.assert_allclose(f, [0.0195, 0.0140], atol=3e-4)


def test_paper_sinusoid_matches_reconstruction():
    res = simulate_exo(PAPER_ZN_GAINS, PAPER.params, PAPER.controller, SinusoidMotion(Q0, 0.5, 0.5))
    np.testing.assert_allclose(res.mae[0], [0.0004, 0.0008], atol=1e-4)
    np.testing.assert_allclose(res.rmse[0], [0.0007, 0.0015], atol=1.5e-4)


@pytest.mark.parametrize("preset", [PAPER, DEFAULT])
def test_human_at_rest_keeps_robot_at_rest(preset):
    res = simulate_exo(
        PAPER_ZN_GAINS, preset.params, preset.controller, StepMotion(Q0, 0.0), t_end=0.5
    )
    assert np.abs(res.q_m[0] - np.array(Q0)).max() < 1e-10


def _linearised_eigs(sign: str, q=(1.0, 1.0)) -> np.ndarray:
    ctl = ExoPIDConfig(sign=sign)
    motion = StepMotion(q, 0.0)
    x0 = initial_state([PAPER.params], [ctl], [motion])
    pack = pack_motions([motion])
    g = check_gains(PAPER_ZN_GAINS)
    pv = np.atleast_2d(PAPER.params.as_array())
    cv = np.atleast_2d(ctl.as_array())
    active = [0, 1, 2, 3, 4, 5]  # q, qd, z (armature and filter states are unused here)
    f0 = closed_loop_rhs(0.0, x0, g, pv, cv, *pack.arrays())[0, :10]
    assert np.abs(f0).max() < 1e-9  # an equilibrium
    a = np.zeros((6, 6))
    for c, k in enumerate(active):
        h = 1e-7
        xp, xm = x0.copy(), x0.copy()
        xp[0, k] += h
        xm[0, k] -= h
        fp = closed_loop_rhs(0.0, xp, g, pv, cv, *pack.arrays())[0, :10]
        fm = closed_loop_rhs(0.0, xm, g, pv, cv, *pack.arrays())[0, :10]
        a[:, c] = ((fp - fm) / (2 * h))[active]
    return np.linalg.eigvals(a)


def test_linearised_loop_assistive_stable_literal_unstable():
    ev_a = _linearised_eigs("assistive")
    ev_l = _linearised_eigs("literal")
    assert ev_a.real.max() < 0
    assert ev_a.real.min() == pytest.approx(-3.7e3, rel=0.05)
    assert ev_l.real.max() > 100
    assert sorted(ev_l.real[ev_l.real > 0]) == pytest.approx([179, 3764], rel=0.05)


@pytest.mark.parametrize(
    "jac,q0,amp,diverges",
    [
        ("human", (0.0, 0.0), 1.0, True),
        ("robot", (0.0, 0.0), 1.0, True),
        ("robot", Q0, 0.5, True),
        ("robot", Q0, 0.3, False),
        ("human", Q0, 0.3, False),
    ],
)
def test_reconstruction_6_4_divergence_findings(jac, q0, amp, diverges):
    p = PAPER.params.replace(jacobian_at=jac)
    res = simulate_exo(PAPER_ZN_GAINS, p, PAPER.controller, StepMotion(q0, amp))
    assert res.diverged[0] == diverges


def test_default_limits_respected():
    res = simulate_exo(
        PAPER_ZN_GAINS * 5, DEFAULT.params, DEFAULT.controller, SmoothStepMotion(Q0, 0.5, 0.3)
    )
    assert res.peak_current.max() <= 10.0 + 1e-9
    p = ExoParams(current_limit=3.0)
    res = simulate_exo(
        PAPER_ZN_GAINS, p, ExoPIDConfig(anti_windup="clamp"), StepMotion(Q0, 0.5), vel_lim=1e4
    )
    assert res.peak_current.max() <= 3.0 + 1e-12


def test_anti_windup_modes_differ_under_saturation():
    p = ExoParams(current_limit=2.0, voltage_limit=24.0, back_emf=True, jacobian_at="robot")
    m = SmoothStepMotion(Q0, 0.5, 0.3)
    costs = [
        simulate_exo(PAPER_ZN_GAINS * [1, 8, 1, 1, 8, 1], p, ExoPIDConfig(anti_windup=aw), m).mse[0]
        for aw in ("none", "clamp", "backcalc")
    ]
    assert len({round(c, 12) for c in costs}) == 3


def test_divergence_stops_and_flags():
    task = ExoProblem(preset="paper")
    g = task.space.from_action(np.array([[-1, -1, -1, -1, -1, 0.0], [0, 0, 0, 0, 0, 0.0]]))
    b = task.evaluate(g, [task.default_context()] * 2)
    assert b.diverged.tolist() == [True, False]
    assert 10.0 <= b.cost[0] <= 20.0 and np.isfinite(b.cost).all()
    assert b.metrics["t_diverged_s"][0] < 2.0
    assert np.isnan(b.metrics["rmse_rad"][0]).all()
    assert "diverged at t" in b.reasons[0]["rmse_rad"]


def test_batched_equals_single_rows():
    gains = np.array([PAPER_ZN_GAINS, PAPER_ZN_GAINS * 0.3, [0.01, 0.01, 0.01, 0.01, 0.01, 0.1]])
    params = [PAPER.params, DEFAULT.params, PAPER.params]
    ctls = [PAPER.controller, DEFAULT.controller, PAPER.controller]
    motions = [SinusoidMotion(Q0, 0.5, 0.5), SmoothStepMotion(Q0, 0.4, 0.3), StepMotion(Q0, 0.5)]
    kw = dict(t_end=0.3, record_dt=1e-3)
    batch = simulate_exo(gains, params, ctls, motions, **kw)
    assert batch.diverged.tolist() == [False, False, True]
    for i in range(3):
        one = simulate_exo(gains[i : i + 1], params[i], ctls[i], motions[i], **kw)
        np.testing.assert_array_equal(one.q_m[0], batch.q_m[i])
        np.testing.assert_array_equal(one.sum_sq[0], batch.sum_sq[i])
        assert one.diverged[0] == batch.diverged[i]


def test_step_size_converges():
    m = SmoothStepMotion(Q0, 0.5, 0.3)
    f = [
        simulate_exo(
            PAPER_ZN_GAINS * 0.2, DEFAULT.params, DEFAULT.controller, m, dt=dt, record_dt=1e-3
        ).mse[0]
        for dt in (1e-4, 5e-5)
    ]
    assert f[0] == pytest.approx(f[1], rel=0.01)


def test_bad_input_raises():
    with pytest.raises(GainError, match="finite"):
        simulate_exo([np.nan] * 6, PAPER.params, PAPER.controller, StepMotion(Q0, 0.5))
    with pytest.raises(GainError, match=">= 0"):
        simulate_exo([-1.0] + [1.0] * 5, PAPER.params, PAPER.controller, StepMotion(Q0, 0.5))
    with pytest.raises(ShapeError):
        simulate_exo([1.0] * 4, PAPER.params, PAPER.controller, StepMotion(Q0, 0.5))
    with pytest.raises(ConfigError):
        simulate_exo([1.0] * 6, PAPER.params, PAPER.controller, StepMotion(Q0, 0.5), t_end=0.00015)
    with pytest.raises(ShapeError):
        simulate_exo(np.ones((2, 6)), [PAPER.params] * 3, PAPER.controller, StepMotion(Q0, 0.5))


_PURE_SCRIPT = """
import json, numpy as np
from pidgym.systems.exo.pid import PAPER_ZN_GAINS, ExoPIDConfig
from pidgym.systems.exo.scenarios import DEFAULT, PAPER
from pidgym.systems.exo.simulate import simulate_exo
from pidgym.systems.exo.human import SinusoidMotion, MinimumJerkMotion, StepMotion, SampledMotion
t = np.linspace(0, 0.05, 11)
motions = [SinusoidMotion((0.3, 0.8), 0.5, 0.5),
           MinimumJerkMotion([[0.3, 0.8], [0.5, 1.0], [0.2, 0.9]], [0.02, 0.02], 0.005),
           StepMotion((0.3, 0.8), 0.5),
           SampledMotion(t, np.stack([0.3 + t, 0.8 - t**2], 1))]
low = [0.01, 0.01, 0.01, 0.01, 0.01, 0.1]
g = np.array([PAPER_ZN_GAINS, PAPER_ZN_GAINS * 0.5, low, PAPER_ZN_GAINS])
params = [DEFAULT.params, PAPER.params, PAPER.params, DEFAULT.params]
fc = ExoPIDConfig(derivative="filtered", anti_windup="clamp")
ctl = [DEFAULT.controller, fc, PAPER.controller,
       ExoPIDConfig(anti_windup="backcalc", control_period=2e-4)]
r = simulate_exo(g, params, ctl, motions, t_end=0.08, dt=1e-4, err_lim=0.3)
print(json.dumps({"q": np.nan_to_num(r.q_m, nan=-99.0).tolist(), "acc": r.sum_sq.tolist(),
                  "div": r.diverged.tolist()}))
"""


def _run(pure: bool) -> dict:
    env = dict(os.environ)
    env["PIDGYM_PURE_NUMPY"] = "1" if pure else "0"
    out = subprocess.run(
        [sys.executable, "-c", _PURE_SCRIPT], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_compiled_equals_pure_numpy():
    a, b = _run(False), _run(True)
    assert a["div"] == b["div"] and any(a["div"])  # includes a diverging row
    np.testing.assert_allclose(np.array(a["q"]), np.array(b["q"]), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(np.array(a["acc"]), np.array(b["acc"]), rtol=1e-10, atol=1e-14)


@settings(max_examples=8, deadline=None)
@given(
    st.lists(st.floats(-1.0, 1.0), min_size=12, max_size=12),
    st.sampled_from(["paper", "default"]),
)
def test_batched_equals_single_property(actions, preset):
    task = ExoProblem(preset=preset, randomize=True, test="mixed")
    g = task.space.from_action(np.reshape(actions, (2, 6)))
    ctxs = [task.draw_context(np.random.default_rng(k)) for k in range(2)]
    short = task.preset.with_changes(t_end=0.05)
    task.preset = short
    both = task.evaluate(g, ctxs)
    for i in range(2):
        one = task.evaluate(g[i : i + 1], ctxs[i : i + 1])
        assert one.cost[0] == both.cost[i]
        np.testing.assert_array_equal(one.metrics["rmse_rad"][0], both.metrics["rmse_rad"][i])


def test_digital_controller_converges_to_continuous():
    good = np.array([4.64, 10.0, 0.0794] * 2)
    m = SmoothStepMotion(Q0, 0.5, 0.3)
    cont = simulate_exo(good, DEFAULT.params, DEFAULT.controller, m).mse[0]
    dig = ExoPIDConfig(
        derivative="filtered", omega_f=200.0, anti_windup="backcalc", control_period=1e-4
    )
    assert simulate_exo(good, DEFAULT.params, dig, m).mse[0] == pytest.approx(cont, rel=1e-2)


def test_digital_controller_sampling_destabilises_paper_zn():
    slow = ExoPIDConfig(control_period=1e-3)
    res = simulate_exo(PAPER_ZN_GAINS, PAPER.params, slow, StepMotion(Q0, 0.5))
    assert res.diverged[0]
    with pytest.raises(ConfigError, match="multiple"):
        simulate_exo(
            PAPER_ZN_GAINS, PAPER.params, ExoPIDConfig(control_period=1.5e-4), StepMotion(Q0, 0.5)
        )
    with pytest.raises(ConfigError):
        ExoPIDConfig(control_period=-1.0)
