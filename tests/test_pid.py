"""Tests of the PID gains, eq. 23, the ref. [2] reconstruction and the discrete controller."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from pidgym.controllers import pid as pidmod
from pidgym.controllers.pid import (
    PAPER_GAINS,
    PAPER_GAINS_TD10,
    REF2_PRINTED,
    DiscretePID,
    PIDGains,
    discretize,
    pid_output_k,
    pid_step_k,
    pid_update_k,
    ref2_gains,
    tf_eq23,
)
from pidgym.errors import ConfigError, GainError, ShapeError


def c_of_s(g: PIDGains) -> control.TransferFunction:
    """Independent construction of C(s) = (Kd s² + Kp s + Ki)/(s (Tf s + 1))."""
    kp, ki, kd, tf = (float(g.kp), float(g.ki), float(g.kd), float(g.tf))
    return control.tf([kd, kp, ki], [tf, 1.0, 0.0])


def run(
    g: PIDGains, e: np.ndarray, ts: float, method: str = pidmod.DEFAULT_METHOD, freeze=None
) -> np.ndarray:
    pid = DiscretePID(g, ts, method)
    pid.reset(1, 1)
    out = np.empty(len(e))
    for k, ek in enumerate(e):
        out[k] = pid.step(np.array([[ek]]), None if freeze is None else freeze[k])[0, 0]
    return out


# ----------------------------------------------------------------------------- gains
def test_eq23_and_paper_constants():
    assert PAPER_GAINS.as_standard() == pytest.approx(
        {"kp": 1853.4, "ti": 1073.7, "td": 0.0413, "tf": 0.0041}
    )
    assert float(PAPER_GAINS_TD10.tf) == pytest.approx(0.00413, rel=1e-12)
    assert float(tf_eq23(np.inf, 0.05)) == pytest.approx(0.005)
    assert tf_eq23([0.1, 1.0], [1.0, 0.1]) == pytest.approx([0.01, 0.01])
    g = PIDGains.standard(2.0, np.inf, 0.1)
    assert float(g.ki) == 0.0 and float(g.ti) == np.inf and float(g.tf) == pytest.approx(0.01)


def test_ref2_reconstruction_matches_printed_digits():
    g = ref2_gains()
    assert float(g.kp) == pytest.approx(583.4195, abs=1e-4)
    assert float(g.ki) == pytest.approx(3012.145, abs=1e-3)
    assert float(g.kd) == pytest.approx(40.50732, abs=1e-5)
    assert float(g.tf) == pytest.approx(0.0069431, abs=1e-7)
    # the printed values are these, rounded as printed
    assert round(float(g.kp), 2) == float(REF2_PRINTED.kp)
    assert round(float(g.ki), 1) == float(REF2_PRINTED.ki)
    assert round(float(g.kd), 4) == float(REF2_PRINTED.kd)
    assert round(float(g.tf), 4) == float(REF2_PRINTED.tf)
    # unfiltered error dynamics s³ + Kd s² + Kp s + Ki have the placed poles
    poles = np.sort_complex(np.roots([1.0, float(g.kd), float(g.kp), float(g.ki)]))
    assert poles[0].real == pytest.approx(-15.0, abs=1e-9)
    assert poles[1] == pytest.approx(complex(-12.754, -6.177), abs=1e-3)


@settings(max_examples=60, deadline=None)
@given(
    kp=st.floats(1e-2, 1e5),
    ti=st.floats(1e-3, 1e4),
    td=st.floats(1e-5, 10.0),
)
def test_standard_parallel_round_trip(kp, ti, td):
    g = PIDGains.standard(kp, ti, td)
    h = PIDGains.parallel(g.kp, g.ki, g.kd)  # eq. 23 again, from the parallel gains
    assert float(h.ti) == pytest.approx(ti, rel=1e-12)
    assert float(h.td) == pytest.approx(td, rel=1e-12)
    assert float(h.tf) == pytest.approx(min(ti, td) / 10, rel=1e-12)


def test_broadcast_and_dicts():
    g = PIDGains.standard([1.0, 2.0, 3.0], 10.0, 0.1)
    assert g.shape == (3,)
    b = g.broadcast(4, 3)
    assert b.shape == (4, 3) and b.kp[2, 1] == 2.0
    d = g.as_dict()
    assert set(d) == {"kp", "ki", "kd", "tf"} and d["kd"].shape == (3,)
    with pytest.raises(ShapeError):
        g.broadcast(4, 2)
    with pytest.raises(ValueError):  # frozen, read-only arrays
        g.kp[0] = 5.0


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"kp": np.nan, "ti": 1.0, "td": 0.1}, "kp"),
        ({"kp": 1.0, "ti": 1.0, "td": np.inf}, "td"),
        ({"kp": -1.0, "ti": 1.0, "td": 0.1}, "kp"),
        ({"kp": 1.0, "ti": -1.0, "td": 0.1}, "ti"),
        ({"kp": 1.0, "ti": 0.0, "td": 0.1}, "ti"),
        ({"kp": 1.0, "ti": 1.0, "td": -0.1}, "td"),
        ({"kp": 1.0, "ti": 1.0, "td": 0.1, "tf": 0.0}, "tf"),
        ({"kp": 1.0, "ti": 1.0, "td": 0.0}, "eq. 23"),
        ({"kp": 1.0, "ti": 1.0, "td": "x"}, "td"),
    ],
)
def test_bad_gains_raise_clear_errors(kwargs, needle):
    with pytest.raises(GainError, match=needle):
        PIDGains.standard(**kwargs)


def test_error_names_row_and_joint():
    kp = np.ones((3, 2))
    kp[2, 1] = -4.0
    with pytest.raises(GainError, match=r"kp\[2, 1\] = -4.0"):
        PIDGains.parallel(kp, 0.0, 1.0)
    with pytest.raises(GainError, match=r"ki\[1\]"):
        PIDGains.parallel(1.0, [0.0, -1.0], 1.0)
    with pytest.raises(GainError, match="broadcast"):
        PIDGains.parallel([1.0, 2.0], [1.0, 2.0, 3.0], 1.0)


# ----------------------------------------------------------------------------- discrete
@pytest.mark.parametrize("method", ["zoh", "tustin"])
@pytest.mark.parametrize("g", [PAPER_GAINS, REF2_PRINTED], ids=["paper", "ref2"])
def test_discrete_equals_python_control_c2d(method, g):
    ts = 1e-3
    rng = np.random.default_rng(0)
    e = rng.standard_normal(300)
    ours = run(g, e, ts, method)
    cd = control.c2d(c_of_s(g), ts, method)
    ref = control.forced_response(cd, np.arange(len(e)) * ts, e).outputs
    assert np.allclose(ours, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def test_zoh_is_exact_for_piecewise_constant_error():
    """Continuous C(s) driven by a held error equals the ZOH controller at the samples."""
    g = REF2_PRINTED
    ts = 1e-3
    rng = np.random.default_rng(1)
    e = np.repeat(rng.standard_normal(40), 5)  # held over 5 samples at a time
    ours = run(g, e, ts, "zoh")
    # continuous-time simulation with a zero-order-held input (scipy, matrix exponential)
    num, den = c_of_s(g).num[0][0], c_of_s(g).den[0][0]
    t = np.arange(len(e)) * ts
    _, y, _ = scipy.signal.lsim((num, den), e, t, interp=False)
    assert np.allclose(ours, y, rtol=1e-9, atol=1e-8)
    # and the step response at the sample instants (python-control, continuous)
    step = control.step_response(c_of_s(g), t).outputs
    assert np.allclose(run(g, np.ones_like(t), ts, "zoh"), step, rtol=1e-9, atol=1e-8)


@pytest.mark.parametrize(("method", "order"), [("zoh", 1), ("tustin", 2), ("forward_euler", 1)])
def test_converges_to_continuous_for_sine_error(method, order):
    g = PIDGains.standard(50.0, 0.5, 0.05)  # Tf = 5 ms
    T = 0.3

    def max_err(ts):
        t = np.arange(0, T, ts)
        e = np.sin(40.0 * t)
        ours = run(g, e, ts, method)
        tf_fine = np.linspace(0, t[-1], 20 * len(t) + 1)
        ref = control.forced_response(c_of_s(g), tf_fine, np.sin(40.0 * tf_fine)).outputs
        return np.max(np.abs(ours - np.interp(t, tf_fine, ref))) / np.max(np.abs(ref))

    e1, e2 = max_err(1e-3), max_err(2.5e-4)
    assert e2 < e1 / (4**order) * 1.6  # error falls like ts**order
    assert e2 < 0.03  # and is small against the output amplitude


def test_batched_rows_equal_single_runs_and_kernels_compile():
    kp = np.array([[10.0, 20.0, 30.0], [5.0, 1.0, 2.0]])
    g = PIDGains.standard(kp, [[1.0, 2.0, np.inf], [0.3, 0.2, 5.0]], 0.05)
    pid = DiscretePID(g, 1e-3)
    pid.reset(2)
    rng = np.random.default_rng(2)
    es = rng.standard_normal((50, 2, 3))
    u = np.array([pid.step(ek) for ek in es])
    for i in range(2):
        for j in range(3):
            gij = PIDGains.parallel(g.kp[i, j], g.ki[i, j], g.kd[i, j], g.tf[i, j])
            assert np.allclose(u[:, i, j], run(gij, es[:, i, j], 1e-3), rtol=1e-12, atol=1e-12)
    # compiled kernel == interpreted source of the same kernels
    if hasattr(pid_step_k, "py_func"):
        coef = discretize(g).as_array()
        s1, s2 = np.zeros((2, 3, 2)), np.zeros((2, 3, 2))
        fr = np.zeros((2, 3))
        for ek in es:
            u1 = pid_step_k(coef, s1, ek, fr)
            u2 = pid_output_k.py_func(coef, s2, ek)
            pid_update_k.py_func(coef, s2, ek, fr)
            assert np.allclose(u1, u2, rtol=1e-14, atol=0)
        assert np.allclose(s1, s2, rtol=1e-14, atol=0)


def test_freeze_holds_integrator_only():
    g = REF2_PRINTED
    pid = DiscretePID(g, 1e-3)
    pid.reset(1, 2)
    for _ in range(20):
        pid.step(np.array([[1.0, 1.0]]))
    i_before = pid.state[0, :, 1].copy()
    ef_before = pid.state[0, :, 0].copy()
    pid.step(np.array([[1.0, 1.0]]), freeze=np.array([[True, False]]))
    assert pid.state[0, 0, 1] == i_before[0]  # held
    assert pid.state[0, 1, 1] > i_before[1]  # integrating
    assert pid.state[0, 0, 0] == pid.state[0, 1, 0] != ef_before[0]  # filter evolves in both


def test_conditional_integration_reduces_windup_overshoot():
    """Double integrator with a saturated input: anti-windup cuts the step overshoot."""
    g = PIDGains.standard(400.0, 0.05, 0.06)  # strong integral action
    ts, umax, n = 1e-3, 30.0, 3000

    def overshoot(antiwindup: bool) -> float:
        pid = DiscretePID(g, ts)
        pid.reset(1, 1)
        q = qd = 0.0
        peak = 0.0
        for _ in range(n):
            e = 1.0 - q
            u = pid_output_k(pid._coef, pid.state, np.array([[e]]))[0, 0]
            us = min(max(u, -umax), umax)
            freeze = antiwindup and us != u and np.sign(u) == np.sign(e)
            pid_update_k(pid._coef, pid.state, np.array([[e]]), np.array([[float(freeze)]]))
            # exact ZOH step of the double integrator
            q += qd * ts + 0.5 * us * ts**2
            qd += us * ts
            peak = max(peak, q)
        return peak - 1.0

    with_aw, without = overshoot(True), overshoot(False)
    assert with_aw < 0.5 * without
    assert without > 0.1


def test_discrete_errors():
    with pytest.raises(ConfigError, match="method"):
        discretize(PAPER_GAINS, 1e-3, "euler")
    with pytest.raises(ConfigError, match="ts"):
        discretize(PAPER_GAINS, 0.0)
    pid = DiscretePID(PAPER_GAINS)
    with pytest.raises(ConfigError, match="reset"):
        pid.step(np.zeros((1, 1)))
    pid.reset(2, 3)
    with pytest.raises(ShapeError):
        pid.step(np.zeros((3, 2)))
    with pytest.raises(ShapeError, match="NaN"):
        pid.step(np.full((2, 3), np.nan))
    with pytest.raises(ShapeError):
        discretize(PAPER_GAINS).as_array()  # scalar gains need batch, n_joints
    assert discretize(PAPER_GAINS).as_array(2, 3).shape == (2, 3, pidmod.N_COEF)


def test_default_discretisation_emulates_c_of_jw_at_crossover():
    """Why Tustin is the default: at 1 ms it reproduces C(jω) near ω_cg; ZOH does not."""
    assert pidmod.DEFAULT_METHOD == "tustin"
    w, ts = 76.6, 1e-3
    z = np.exp(1j * w * ts)
    for g in (PAPER_GAINS, REF2_PRINTED):
        cont = c_of_s(g)(1j * w)
        ratios = {}
        for method in ("tustin", "zoh"):
            ad, bd, cd, dd = discretize(g, ts, method).state_space()
            cz = (cd @ np.linalg.solve(z * np.eye(2) - ad, bd) + dd)[0, 0]
            ratios[method] = cz / cont
        assert abs(ratios["tustin"] - 1.0) < 1e-3
        assert abs(ratios["zoh"] - 1.0) > 0.05
