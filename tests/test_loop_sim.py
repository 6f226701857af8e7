"""Batched loop simulator against python-control, a plain-Python loop and its numpy reference."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import control
import numpy as np
import pytest

from pidgym.analysis.lti import as_lti_plant, discretize, stack_discrete
from pidgym.controllers.loop_pid import LoopPIDConfig, parallel_gains
from pidgym.errors import GainError, ShapeError
from pidgym.systems.loop.simulate import noise_matrix, simulate_loop

G4 = control.tf([1.0], [1.0, 4.0, 6.0, 4.0, 1.0])


def _cd(kp, ki, kd, tf, h, flt):
    """The documented digital law as a python-control transfer function (dt = h)."""
    z = control.tf([1, 0], [1], h)
    if flt == "derivative":
        return kp + ki * h / (z - 1) + kd * (z - 1) / ((tf + h) * z - tf)
    return (kp + ki * h / (z - 1) + kd * (z - 1) / (h * z)) * (h * z / ((tf + h) * z - tf))


@pytest.mark.parametrize("flt", ["derivative", "output"])
@pytest.mark.parametrize("L", [0.0, 0.3])
def test_linear_loop_equals_python_control_discrete_feedback(flt, L):
    h, T = 0.05, 30.0
    cfg = LoopPIDConfig("pid", filter=flt, tf=0.2, period=h, b=1.0, c=1.0)
    X = np.array([[0.6, 0.25, 0.8], [1.2, 0.4, 1.0]])
    G = parallel_gains(cfg, X)
    st = stack_discrete([discretize(as_lti_plant(G4, delay=L), h)])
    Pd = control.c2d(G4, h, "zoh") * control.tf([1], [1] + [0] * round(L / h), h)
    N = round(T / h)
    t = np.arange(N + 1) * h
    for load, r in ((1.0, 0.0), (0.0, 1.0)):
        res = simulate_loop(st, G, cfg, T, setpoint=r, load=load, record=True)
        for i in range(2):
            Cd = control.tf2ss(_cd(*G[i], h, flt))
            P_ss = control.tf2ss(Pd)
            sys_ = control.feedback(P_ss, Cd) if load else control.feedback(P_ss * Cd, 1)
            yr = control.forced_response(sys_, t, np.ones(N + 1)).outputs
            np.testing.assert_allclose(res.y[i], yr, atol=1e-9)
            e = np.abs(yr - r)
            assert res.metrics["iae"][i] == pytest.approx(np.trapezoid(e, t), rel=1e-9)
            assert res.metrics["ise"][i] == pytest.approx(np.trapezoid(e**2, t), rel=1e-9)
            assert res.metrics["itae"][i] == pytest.approx(np.trapezoid(t * e, t), rel=1e-9)


def test_small_period_approaches_the_continuous_loop():
    cfg = LoopPIDConfig("pi", period=0.002)
    G = parallel_gains(cfg, np.array([[0.43, 0.19]]))
    st = stack_discrete([discretize(as_lti_plant(G4), 0.002)])
    res = simulate_loop(st, G, cfg, 60.0, record=True)
    t = np.linspace(0, 60, 30001)
    yr = control.forced_response(control.feedback(G4, control.tf([0.43, 0.19], [1, 0])), t,
                                 np.ones_like(t)).outputs  # fmt: skip
    assert res.metrics["iae"][0] == pytest.approx(np.trapezoid(np.abs(yr), t), rel=2e-3)
    np.testing.assert_allclose(res.y[0], yr, atol=2e-3)


def test_setpoint_metrics_match_python_control_step_info():
    h = 0.01
    cfg = LoopPIDConfig("pid", tf=0.1, period=h, b=1.0, c=0.0)
    G = parallel_gains(cfg, np.array([[1.0, 0.5, 1.0], [2.0, 0.8, 1.5]]))
    st = stack_discrete([discretize(as_lti_plant(G4), h)])
    res = simulate_loop(st, G, cfg, 80.0, setpoint=1.0, load=0.0, record=True)
    for i in range(2):
        info = control.step_info(res.y[i], T=res.t, yfinal=1.0)
        assert res.metrics["overshoot_pct"][i] == pytest.approx(info["Overshoot"], rel=1e-3)
        assert res.metrics["settling_time_s"][i] == pytest.approx(info["SettlingTime"], abs=h)
        u = res.u[i, :-1]
        assert res.metrics["peak_u"][i] == pytest.approx(np.abs(u).max())
        assert res.metrics["rms_u"][i] == pytest.approx(np.sqrt(np.mean(u**2)))
        assert res.metrics["tv_u"][i] == pytest.approx(np.abs(np.diff(np.r_[0.0, u])).sum())


def _plain_loop(Phi, Gam, C, kp, ki, kd, tf, h, b, c, umin, umax, N, r, d):
    """Straightforward scalar implementation of the documented law (reference)."""
    x = np.zeros(Phi.shape[0])
    integ = dfilt = edp = 0.0
    ys, us = [], []
    for _ in range(N + 1):
        y = C @ x
        ys.append(y)
        e, ed = r - y, c * r - y
        dfilt = tf / (tf + h) * dfilt + kd / (tf + h) * (ed - edp)
        edp = ed
        u = kp * (b * r - y) + integ + dfilt
        ua = min(max(u, umin), umax)
        if not ((u > umax and e > 0) or (u < umin and e < 0)):
            integ += ki * h * e
        us.append(ua)
        x = Phi @ x + Gam * (ua + d)
    return np.array(ys), np.array(us)


def test_actuator_limits_and_clamping_anti_windup_follow_the_documented_law():
    h = 0.05
    cfg = LoopPIDConfig("pid", tf=0.1, period=h, b=0.7, c=0.5, u_min=-0.5, u_max=1.2)
    G = parallel_gains(cfg, np.array([[2.0, 1.0, 1.0]]))
    d = discretize(as_lti_plant(G4), h)
    res = simulate_loop(stack_discrete([d]), G, cfg, 40.0, setpoint=1.0, load=0.3, record=True)
    ys, us = _plain_loop(d.Phi, d.G0, d.C, *G[0], h, 0.7, 0.5, -0.5, 1.2, 800, 1.0, 0.3)
    np.testing.assert_allclose(res.y[0], ys, atol=1e-10)
    np.testing.assert_allclose(res.u[0, :-1], us[:-1], atol=1e-10)
    assert us.max() == pytest.approx(1.2) and res.metrics["peak_u"][0] <= 1.2 + 1e-12
    # without anti-windup the integrator winds up: clamping gives less overshoot
    free = LoopPIDConfig("pid", tf=0.1, period=h, b=0.7, c=0.5)
    r_free = simulate_loop(stack_discrete([d]), G, free, 40.0, setpoint=1.0, load=0.3)
    assert r_free.metrics["peak_u"][0] > 1.2


def test_divergence_flag_and_time():
    cfg = LoopPIDConfig("pi", period=0.05)
    G = parallel_gains(cfg, np.array([[0.4, 0.2], [20.0, 10.0]]))  # the second is unstable
    res = simulate_loop(stack_discrete([discretize(as_lti_plant(G4), 0.05)]), G, cfg, 200.0,
                        y_bound=1e3)  # fmt: skip
    assert res.metrics["diverged"].tolist() == [False, True]
    assert np.isnan(res.metrics["t_div"][0]) and 0 < res.metrics["t_div"][1] < 200
    assert np.isnan(res.metrics["settling_time_s"][1])


def test_per_row_plants_equal_separate_runs_and_parallel_equals_serial():
    h = 0.05
    cfg = LoopPIDConfig("pi", period=h)
    d1 = discretize(as_lti_plant(G4, delay=0.12), h)
    d2 = discretize(as_lti_plant(G4 * 1.3, delay=0.71), h)
    rng = np.random.default_rng(0)
    G = parallel_gains(cfg, rng.uniform([0.2, 0.1], [0.6, 0.3], (19, 2)))
    pidx = rng.integers(0, 2, 19)
    both = simulate_loop(stack_discrete([d1, d2]), G, cfg, 30.0, pidx=pidx)
    par = simulate_loop(stack_discrete([d1, d2]), G, cfg, 30.0, pidx=pidx, parallel=True)
    for k in both.metrics:
        np.testing.assert_array_equal(both.metrics[k], par.metrics[k])
    for j, d in enumerate((d1, d2)):
        rows = pidx == j
        one = simulate_loop(stack_discrete([d]), G[rows], cfg, 30.0)
        np.testing.assert_allclose(one.metrics["iae"], both.metrics["iae"][rows], rtol=1e-13)


def test_noise_is_reproducible_from_seeds():
    h = 0.05
    cfg = LoopPIDConfig("pi", period=h)
    G = parallel_gains(cfg, np.array([[0.4, 0.2]] * 3))
    st = stack_discrete([discretize(as_lti_plant(G4), h)])
    nz = noise_matrix([1, 1, 2], 600, 0.05)
    res = simulate_loop(st, G, cfg, 30.0, noise=nz)
    assert res.metrics["tv_u"][0] == res.metrics["tv_u"][1] != res.metrics["tv_u"][2]
    clean = simulate_loop(st, G, cfg, 30.0)
    assert res.metrics["tv_u"][0] > 5 * clean.metrics["tv_u"][0]
    with pytest.raises(ShapeError, match="noise"):
        simulate_loop(st, G, cfg, 30.0, noise=nz[:, :10])


def test_gain_layouts():
    std = LoopPIDConfig("pid", form="standard", tf=None, period=0.01)
    G = parallel_gains(std, np.array([[2.0, 4.0, 0.5, 0.05]]))
    np.testing.assert_allclose(G, [[2.0, 0.5, 1.0, 0.05]])
    with pytest.raises(GainError, match="ti"):
        parallel_gains(std, np.array([[2.0, 0.0, 0.5, 0.05]]))
    with pytest.raises(ShapeError, match="kp"):
        parallel_gains(LoopPIDConfig("pi"), np.ones((2, 3)))


_SCRIPT = textwrap.dedent(
    """
    import json
    import control, numpy as np
    from pidgym import jit
    from pidgym.controllers.loop_pid import LoopPIDConfig, parallel_gains
    from pidgym.analysis.lti import as_lti_plant, discretize, stack_discrete
    from pidgym.systems.loop.simulate import noise_matrix, simulate_loop
    G4 = control.tf([1.0], [1.0, 4.0, 6.0, 4.0, 1.0])
    h = 0.05
    cfg = LoopPIDConfig("pid", filter="output", tf=0.2, period=h, b=0.5, c=0.3,
                        u_min=-100.0, u_max=150.0)
    X = np.array([[0.6, 0.25, 0.8], [1.2, 0.4, 1.0], [30.0, 20.0, 0.0]])
    st = stack_discrete([discretize(as_lti_plant(G4, delay=0.33), h)])
    r = simulate_loop(st, parallel_gains(cfg, X), cfg, 20.0, setpoint=1.0, load=0.5,
                      noise=noise_matrix([1, 2, 3], 400, 0.01), record=True, y_bound=50.0)
    from pidgym.analysis.loop_analysis import analyze_loop
    a = analyze_loop(as_lti_plant(G4, delay=0.33), parallel_gains(cfg, X), cfg, n_grid=300)
    print(json.dumps({"compiled": jit.is_compiled(),
                      "ms": [a.ms.tolist(), a.mt.tolist(), a.noise_gain.tolist(),
                             a.disk_margin.tolist(), a.ms_omega.tolist()],
                      "m": {k: np.nan_to_num(v.astype(float), nan=-99).tolist()
                            for k, v in r.metrics.items()},
                      "y": np.nan_to_num(r.y, nan=-99).tolist()}))
    """
)


def _run(pure: bool) -> dict:
    env = dict(os.environ, PIDGYM_PURE_NUMPY="1" if pure else "0")
    out = subprocess.run(
        [sys.executable, "-c", _SCRIPT], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_compiled_equals_pure_numpy():
    a, b = _run(False), _run(True)
    assert a["compiled"] and not b["compiled"]
    assert a["m"]["diverged"] == b["m"]["diverged"] == [0.0, 0.0, 1.0]
    for k in a["m"]:
        np.testing.assert_allclose(a["m"][k], b["m"][k], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(a["y"], b["y"], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(a["ms"], b["ms"], rtol=1e-10)  # compiled peak search
