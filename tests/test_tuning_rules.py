"""Model fitting, loop experiments, tuning rules and the batch Ms check.

Reference values are analytic (derived in the comments), computed by python-control, or typed
from the publications named at each test.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from pidgym.analysis.sensitivity import loop_gain, sensitivity_peak, survey
from pidgym.controllers import loop_experiments as le
from pidgym.controllers import model_fit as mf
from pidgym.controllers import tuning_rules as tr
from pidgym.errors import ConfigError
from pidgym.systems.loop import ah_batch

CUBE = (np.array([1.0]), np.poly([-1.0, -1.0, -1.0]))  # 1/(s+1)^3


# --- exact step response --------------------------------------------------------------------


def test_step_response_matches_python_control_without_delay():
    num, den = CUBE
    t, y = mf.step_response(num, den)
    ref = control.step_response(control.tf(num, den), T=t).outputs
    np.testing.assert_allclose(y, ref, atol=1e-10)


def test_step_response_delay_is_an_exact_shift():
    # e^{-1.3 s}/(1+2s)^2: y = 1 - (1 + τ/2) e^{-τ/2}, τ = t - 1.3 (analytic)
    t = np.linspace(0.0, 30.0, 3001)
    _, y = mf.step_response([1.0], np.polymul([2, 1], [2, 1]), 1.3, t)
    tau = np.maximum(t - 1.3, 0.0)
    np.testing.assert_allclose(y, 1 - (1 + tau / 2) * np.exp(-tau / 2), atol=1e-12)


# --- step-response model fits ---------------------------------------------------------------


def test_tangent_on_third_order_lag_is_analytic():
    # y = 1 - e^{-t}(1 + t + t^2/2); slope t^2 e^{-t}/2 peaks at t = 2 with R = 2 e^{-2};
    # tangent: L = 2 - y(2)/R = 2 - (e^2 - 5)/2, T = 1/R = e^2/2, a = R L.
    fit = mf.fit_tangent(*mf.step_response(*CUBE))
    R = 2 * math.exp(-2)
    L = 2 - (math.exp(2) - 5) / 2
    assert fit.k == pytest.approx(1.0, abs=1e-6)
    assert fit.max_slope == pytest.approx(R, rel=1e-5)
    assert fit.L == pytest.approx(L, rel=1e-4)
    assert fit.T_tangent == pytest.approx(math.exp(2) / 2, rel=1e-5)
    assert fit.a == pytest.approx(R * L, rel=1e-4)


@pytest.mark.parametrize(("k", "T", "L"), [(1.0, 2.0, 1.0), (2.5, 0.3, 1.0), (0.5, 50.0, 1.0)])
def test_fits_recover_a_foptd_plant(k, T, L):
    t, y = mf.step_response([k], [T, 1.0], L)
    tan = mf.fit_tangent(t, y)
    assert tan.L == pytest.approx(L, rel=2e-3)
    assert tan.T63 == pytest.approx(T, rel=2e-3)
    assert tan.a == pytest.approx(k * L / T, rel=5e-3)
    two = mf.fit_two_point(t, y)
    assert (two.k, two.T, two.L) == pytest.approx((k, T, L), rel=2e-3)
    ls = mf.fit_least_squares(t, y)
    assert (ls.k, ls.T, ls.L) == pytest.approx((k, T, L), rel=1e-6)
    assert ls.tau == pytest.approx(L / (L + T))


def test_soptd_least_squares_recovers_two_lags():
    t, y = mf.step_response([1.0], np.polymul([3.0, 1.0], [0.5, 1.0]), 0.4)
    m = mf.fit_least_squares(t, y, order=2)
    assert (m.k, m.T1, m.T2, m.L) == pytest.approx((1.0, 3.0, 0.5, 0.4), rel=1e-5)


def test_integrating_fit_asymptote():
    # e^{-s L1}/(s (1 + s T1)): ramp asymptote y = t - L1 - T1, so kv = 1, L = L1 + T1 = 1
    m = ah_batch.family("amigo_p6").member(L1=0.3)
    fit = mf.fit_integrating(*mf.step_response(m.num, m.den, m.delay))
    assert (fit.kv, fit.L) == pytest.approx((1.0, 1.0), rel=1e-6)
    with pytest.raises(ConfigError, match="not settled"):
        mf.fit_tangent(*mf.step_response(m.num, m.den, m.delay))


def test_half_rule_skogestad_example():
    # Skogestad (2003), worked half-rule example with
    # g0 = (-0.3s+1)(0.08s+1)/((2s+1)(s+1)(0.4s+1)(0.2s+1)(0.05s+1)^3): the paper gives
    # FOPTD tau1 = 2.5, theta = 1.47 and SOPTD tau1 = 2, tau2 = 1.2, theta = 0.77 (the zero
    # 0.08 cancels against 0.2, leaving 0.12). Values quoted from the paper (not retrievable
    # here) and re-derived by hand: 1.47 = 1/2 + 0.4 + 0.12 + 0.15 + 0.3.
    num = np.polymul([-0.3, 1], [0.08, 1])
    den = np.array([1.0])
    for tau in (2, 1, 0.4, 0.2, 0.05, 0.05, 0.05):
        den = np.polymul(den, [tau, 1])
    h1 = mf.half_rule(num, den, 0.0, order=1)
    assert (h1.k, h1.tau1, h1.theta) == pytest.approx((1.0, 2.5, 1.47))
    h2 = mf.half_rule(num, den, 0.0, order=2)
    assert (h2.tau1, h2.tau2, h2.theta) == pytest.approx((2.0, 1.2, 0.77))
    # SIMC with tau_c = theta on these models: Kc = 2.5/(2 1.47) = 0.85, tauI = 2.5;
    # PID Kc = 2/(2 0.77) = 1.30, tauI = 2, tauD = 1.2 (same example)
    pi = tr.simc(h1.k, h1.tau1, h1.theta)
    assert (pi.series["Kc"], pi.series["tauI"]) == pytest.approx((0.850, 2.5), abs=5e-3)
    pid = tr.simc(h2.k, h2.tau1, h2.theta, h2.tau2, structure="pid")
    assert (pid.series["Kc"], pid.series["tauI"], pid.series["tauD"]) == pytest.approx(
        (1.30, 2.0, 1.2), abs=5e-3
    )


def test_half_rule_integrator_and_errors():
    h = mf.half_rule([1.0], np.polymul([1, 0], [0.5, 1]), 0.5)  # e^{-0.5s}/(s(0.5s+1))
    assert h.integrating and h.k == 1.0 and h.theta == pytest.approx(0.75)
    m = ah_batch.family("amigo_p9").member(T=0.5)  # complex pair, zeta = 0.7
    with pytest.raises(ConfigError, match="real stable poles"):
        mf.half_rule(m.num, m.den, m.delay)


# --- ultimate gain: exact, P-loop experiment, relay ---------------------------------------


def test_ultimate_point_exact():
    u = le.ultimate_point(*CUBE)
    assert (u.ku, u.tu) == pytest.approx((8.0, 2 * math.pi / math.sqrt(3)), rel=1e-9)
    # e^{-s}/(1+s): phase crossover w + atan(w) = pi; Ku = sqrt(1 + w^2)
    w = __import__("scipy").optimize.brentq(lambda x: x + math.atan(x) - math.pi, 1, 3)
    u = le.ultimate_point([1.0], [1.0, 1.0], 1.0)
    assert (u.ku, u.tu) == pytest.approx((math.sqrt(1 + w * w), 2 * math.pi / w), rel=1e-9)
    with pytest.raises(ConfigError, match="never reaches -180"):
        le.ultimate_point([1.0], [1.0, 2.0, 1.0])


@pytest.mark.parametrize(
    ("name", "params"),
    [("amigo_p1", {"T": 1.0}), ("amigo_p6", {"L1": 0.3}), ("amigo_p4", {"n": 3})],
)
def test_p_loop_experiment_finds_the_ultimate_point(name, params):
    m = ah_batch.family(name).member(**params)
    exact = le.ultimate_point(m.num, m.den, m.delay)
    exp = le.p_loop_ultimate(m.num, m.den, m.delay)
    assert exp.ku == pytest.approx(exact.ku, rel=2e-3)
    assert exp.tu == pytest.approx(exact.tu, rel=2e-3)


def test_relay_on_foptd_matches_the_analytic_limit_cycle():
    # relay d on K e^{-sL}/(1+sT): y rises for L after each switch, so the amplitude is
    # a = K d (1 - e^{-L/T}) and the half period L + T ln(2 - e^{-L/T}) (hand derivation).
    K, T, L, d = 2.0, 1.5, 0.7, 0.5
    r = le.relay_experiment([K], [T, 1.0], L, d=d)
    a = K * d * (1 - math.exp(-L / T))
    assert r.amplitude == pytest.approx(a, rel=2e-3)
    assert r.tu == pytest.approx(2 * (L + T * math.log(2 - math.exp(-L / T))), rel=2e-3)
    assert r.ku == pytest.approx(4 * d / (math.pi * a), rel=2e-3)


def test_relay_describing_function_is_close_on_a_third_order_lag():
    r = le.relay_experiment(*CUBE)
    assert r.ku == pytest.approx(8.0, rel=0.05)  # describing-function approximation
    assert r.tu == pytest.approx(2 * math.pi / math.sqrt(3), rel=0.03)


# --- the rules --------------------------------------------------------------------------


def test_ziegler_nichols_step_table():
    # Ziegler & Nichols (1942) reaction-curve rules with a = K L/T; the PI reset of the
    # original paper gives kp = 0.9 T/(K L), ki = 0.27 T/(K L^2) (Åström & Murray, Feedback
    # Systems, 2nd ed., eq. (11.10a) as corrected in the book's errata).
    K, T, L = 2.0, 5.0, 0.5
    a = K * L / T
    assert tr.ziegler_nichols_step(a, L, "p").as_tuple() == pytest.approx((1 / a, 0, 0))
    pi = tr.ziegler_nichols_step(a, L, "pi")
    assert (pi.kp, pi.ki) == pytest.approx((0.9 * T / (K * L), 0.27 * T / (K * L * L)))
    pid = tr.ziegler_nichols_step(a, L, "pid")
    assert (pid.K, pid.Ti, pid.Td) == pytest.approx((1.2 / a, 2 * L, L / 2))


def test_ziegler_nichols_ultimate_table():
    pid = tr.ziegler_nichols_ultimate(10.0, 4.0, "pid")
    assert (pid.K, pid.Ti, pid.Td) == pytest.approx((6.0, 2.0, 0.5))
    pi = tr.ziegler_nichols_ultimate(10.0, 4.0, "pi")
    assert (pi.K, pi.Ti) == pytest.approx((4.5, 4.0 / 1.2))


def _margins(num, den, delay, g):
    w, L = loop_gain(num, den, delay, g.kp, g.ki, g.kd, w=np.logspace(-4, 3, 400_001))
    L = L[0]
    ph = np.unwrap(np.angle(L))
    gm = 1 / abs(L[np.argmax(ph <= -np.pi)])
    pm = math.degrees(ph[np.argmax(np.abs(L) <= 1)] + np.pi)
    return gm, pm


def test_simc_robustness_margins_published():
    # Skogestad (2003): with tau_c = theta the SIMC PI settings give GM = 3.14, PM = 61.4 deg,
    # Ms = 1.59 for first-order processes with tau1 <= 8 theta, and GM = 2.96, PM = 46.9 deg,
    # Ms = 1.70 for integrating processes. (The first row is also analytic: an I-controller
    # on e^{-s theta} with ki = 1/(2 k theta) has GM = pi and PM = 90 deg - 0.5 rad.)
    for tau1 in (1e-9, 1.0, 4.0, 8.0):
        g = tr.simc(1.0, tau1, 1.0)
        den = [1.0] if tau1 < 1e-6 else [tau1, 1.0]
        gm, pm = _margins([1.0], den, 1.0, g)
        ms = sensitivity_peak([1.0], den, 1.0, g.kp, g.ki, g.kd)[0][0]
        # printed to 3 significant digits
        assert (gm, pm, ms) == pytest.approx((3.14, 61.4, 1.59), abs=0.006, rel=1e-3)
    g = tr.simc_integrating(1.0, 1.0)
    gm, pm = _margins([1.0], [1.0, 0.0], 1.0, g)
    ms = sensitivity_peak([1.0], [1.0, 0.0], 1.0, g.kp, g.ki, g.kd)[0][0]
    assert (gm, pm, ms) == pytest.approx((2.96, 46.9, 1.70), abs=0.006, rel=1e-3)


def test_simc_cascade_to_parallel_is_the_same_controller():
    g = tr.simc(2.0, 5.0, 0.5, tau2=1.5, structure="pid")
    Kc, tI, tD = g.series["Kc"], g.series["tauI"], g.series["tauD"]
    s = 1j * np.array([0.01, 0.3, 2.0, 40.0])
    cascade = Kc * (1 + 1 / (tI * s)) * (1 + tD * s)
    np.testing.assert_allclose(g.kp + g.ki / s + g.kd * s, cascade, rtol=1e-12)
    np.testing.assert_allclose(g.K * (1 + 1 / (g.Ti * s) + g.Td * s), cascade, rtol=1e-12)
    assert (Kc, tI, tD) == pytest.approx((5.0 / (2.0 * 1.0), 4.0, 1.5))  # tauI = min(5, 4)


def test_amigo_formulas_by_hand():
    # k = 1, L = T = 1: PI K = 0.15 + (0.35 - 1/4) = 0.25, Ti = 0.35 + 13/20 = 1.0;
    # PID K = 0.2 + 0.45 = 0.65, Ti = 1.2/1.1, Td = 0.5/1.3 (Åström & Hägglund 2004 formulas)
    pi = tr.amigo(1.0, 1.0, 1.0, "pi")
    assert (pi.K, pi.Ti) == pytest.approx((0.25, 1.0))
    pid = tr.amigo(1.0, 1.0, 1.0, "pid")
    assert (pid.K, pid.Ti, pid.Td) == pytest.approx((0.65, 1.2 / 1.1, 0.5 / 1.3))
    # integrating rules are the T -> inf limits with kv = k/T
    big = tr.amigo(1e6, 0.5, 1e6, "pi")
    lim = tr.amigo_integrating(1.0, 0.5, "pi")
    assert (big.K, big.Ti) == pytest.approx((lim.K, 13.35 * 0.5), rel=1e-4)
    assert lim.Ti == pytest.approx(13.4 * 0.5)


def test_lambda_formulas_by_hand():
    g = tr.lambda_tuning(2.0, 1.0, 4.0)  # lambda = T: K = 4/(2 5) = 0.4, Ti = 4
    assert (g.K, g.Ti) == pytest.approx((0.4, 4.0))
    g = tr.lambda_tuning(2.0, 1.0, 4.0, lam=2.0, structure="pid")
    assert (g.K, g.Ti, g.Td) == pytest.approx((4.5 / 5.0, 4.5, 4.0 / 9.0))
    g = tr.lambda_integrating(0.5, 1.0, 3.0)  # K = 7/(0.5 16), Ti = 7
    assert (g.K, g.Ti) == pytest.approx((7 / 8, 7.0))


def test_rule_input_errors():
    with pytest.raises(ConfigError, match="structure must be one of"):
        tr.amigo(1, 1, 1, "pd")
    with pytest.raises(ConfigError, match="L must be finite and > 0"):
        tr.amigo(1, 0.0, 1)
    with pytest.raises(ConfigError, match="pass tau_c for a delay-free model"):
        tr.simc(1.0, 1.0, 0.0)
    assert tr.simc(1.0, 1.0, 0.0, tau_c=0.5).kp == pytest.approx(2.0)


# --- apply_rule on the simulated plant -----------------------------------------------------


def test_apply_rule_amigo_on_a_foptd_plant_uses_the_true_model():
    d = tr.apply_rule("amigo", [1.0], [2.0, 1.0], 1.0, "pi")
    ref = tr.amigo(1.0, 1.0, 2.0, "pi")
    assert (d["kp"], d["ki"]) == pytest.approx((ref.kp, ref.ki), rel=3e-3)
    assert d["model"]["type"] == "FOPTD" and d["rule"] == "amigo"
    assert "Åström" in d["citation"]


def test_apply_rule_every_rule_runs_and_is_stabilising():
    m = ah_batch.family("amigo_p2").member(T=1.0)
    for rule in tr.rules():
        for structure in ("pi", "pid"):
            d = tr.apply_rule(rule, m.num, m.den, m.delay, structure)
            tf = d["Td"] / 10
            ms, ok = sensitivity_peak(m.num, m.den, m.delay, d["kp"], d["ki"], d["kd"], tf)
            assert ok[0], (rule, structure)
            # the step-response Ziegler-Nichols rules are notoriously aggressive (Ms ~ 6-12)
            assert 1.0 < ms[0] < (15.0 if rule == "zn_step" else 2.5), (rule, structure)
    zn = tr.apply_rule("zn_ultimate", m.num, m.den, m.delay, "pid", experiment="exact")
    u = le.ultimate_point(m.num, m.den, m.delay)
    assert zn["kp"] == pytest.approx(0.6 * u.ku)


def test_apply_rule_errors():
    with pytest.raises(ConfigError, match="unknown tuning rule"):
        tr.apply_rule("cohen_coon", [1.0], [1.0, 1.0], 1.0)
    with pytest.raises(ConfigError, match="takes options"):
        tr.apply_rule("amigo", [1.0], [1.0, 1.0], 1.0, lam=2.0)
    with pytest.raises(ConfigError, match="needs lam"):
        tr.apply_rule("lambda", [1.0], [1.0, 0.0], 1.0)
    with pytest.raises(ConfigError, match="apparent delay is L = 0"):
        tr.apply_rule("amigo", [1.0], [1.0, 1.0], 0.0)
    # SIMC handles a delay-free lag when given tau_c: Kc = tau1/(k tau_c), tauI = tau1
    d = tr.apply_rule("simc", [1.0], [1.0, 1.0], 0.0, tau_c=0.5)
    assert (d["kp"], d["ki"]) == pytest.approx((2.0, 2.0))


# --- Ms with python-control; the batch check ---------------------------------------------


def test_sensitivity_peak_matches_python_control_and_poles():
    num, den = CUBE
    for kp, ki in [(1.0, 0.5), (4.0, 2.0), (2.0, 3.0)]:
        C, G = control.tf([kp, ki], [1, 0]), control.tf(num, den)
        S = control.feedback(1, C * G)
        ms, ok = sensitivity_peak(num, den, 0.0, kp, ki, 0.0)
        assert ok[0] == bool(np.all(control.poles(S).real < 0))
        if ok[0]:
            w = np.logspace(-3, 3, 200_001)
            assert ms[0] == pytest.approx(np.abs(S(1j * w)).max(), rel=1e-5)
    # with the delay: P control of e^{-s}/(1+s) is stable exactly below Ku
    ku = le.ultimate_point([1.0], [1.0, 1.0], 1.0).ku
    ms, ok = sensitivity_peak([1.0], [1.0, 1.0], 1.0, [0.99 * ku, 1.01 * ku], 0.0, 0.0)
    assert ok.tolist() == [True, False] and np.isinf(ms[1])


def test_amigo_pi_ms_near_design_value_on_a_batch_sample():
    # AMIGO PI is designed for Ms = 1.4 (Åström & Hägglund 2004); over the batch it gives
    # Ms between ~1.2 and ~1.5 (docs/benchmark_batch.md lists the full survey)
    sample = [ah_batch.family(f"amigo_p{i}").members()[j] for i in range(1, 10) for j in (0, -1)]
    res = survey(sample, "amigo", "pi")
    ms = np.array([r["ms"] for r in res])
    assert np.all((ms > 1.15) & (ms < 1.55)), [(r["label"], r["ms"]) for r in res]


@pytest.mark.slow
def test_amigo_pi_ms_over_the_whole_amigo_batch():
    res = survey(ah_batch.amigo_batch(), "amigo", "pi")
    ms = np.array([r["ms"] for r in res])
    assert np.all((ms > 1.15) & (ms < 1.55))
    assert abs(np.median(ms) - 1.4) < 0.1


def test_growth_ratio_treats_a_decayed_record_as_stable():
    # a loop that settled to round-off: mid and last thirds are both ~1e-17 about their means,
    # which must not read as growth (the fix made for the batch's fast-settling P loops)
    from pidgym.controllers.ziegler_nichols import growth_ratio

    t = np.linspace(0, 60, 3001)
    y = 1 - np.exp(-3 * t) + 1e-17 * np.sin(37 * t) * (t > 30)
    assert growth_ratio(y[None, :])[0] == 0.0
    grow = np.sin(2 * t) * np.exp(0.05 * t)
    assert growth_ratio(grow[None, :])[0] > 1.0
