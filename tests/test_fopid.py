"""FOPID: Oustaloup's filter, exact C(jω), integer orders = PID, discretisation, Monje specs."""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy import optimize, signal

from pidgym.controllers.fopid import FOPID
from pidgym.controllers.oustaloup import (
    accuracy_band,
    default_band,
    oustaloup_response,
    oustaloup_ss,
    oustaloup_zpk,
)
from pidgym.controllers.pid import PAPER_GAINS, REF2_PRINTED, PIDGains, discretize
from pidgym.controllers.structure_base import ss_response
from pidgym.errors import ConfigError, GainError
from pidgym.systems.delta.monje import monje_evaluate
from pidgym.systems.delta.monje_structures import closed_loop_poles_fopid, monje_evaluate_fopid

ALPHAS = np.array([-0.9, -0.6, -0.3, -0.1, 0.1, 0.3, 0.6, 0.9])


def _row(g: PIDGains, lam: float = 1.0, mu: float = 1.0) -> list[float]:
    kp, ki, kd = (float(np.ravel(a)[0]) for a in (g.kp, g.ki, g.kd))
    return [kp, ki, lam, kd, mu]


PAPER = _row(PAPER_GAINS)  # eq. 32 in parallel form, Tf = 0.0041 s


@pytest.mark.parametrize("omega_c", [50.0, 86.6, 150.0])
def test_oustaloup_error_is_bounded_in_the_accuracy_band(omega_c):
    wb, wh = default_band(omega_c, 1e-3)
    lo, hi = accuracy_band(omega_c, 1e-3)
    w = np.logspace(np.log10(lo), np.log10(hi), 3000)
    ratio = oustaloup_response(ALPHAS, w, wb, wh) / (1j * w[None, :]) ** ALPHAS[:, None]
    assert np.abs(20 * np.log10(np.abs(ratio))).max() <= 0.5
    assert np.abs(np.degrees(np.angle(ratio))).max() <= 2.0


def test_oustaloup_matches_scipy_zpk_and_python_control_ss():
    wb, wh = 0.3, 3e4
    w = np.logspace(-2, 6, 400)
    z, p, k = oustaloup_zpk(ALPHAS, wb, wh, 4)
    A, B, C, D = oustaloup_ss(ALPHAS, wb, wh, 4)
    ours = oustaloup_response(ALPHAS, w, wb, wh, 4)
    for i in range(ALPHAS.size):
        _, h = signal.freqs_zpk(-z[i], -p[i], k[i], worN=w)
        np.testing.assert_allclose(ours[i], h, rtol=1e-10)
        sys = control.ss(A[i], B[i][:, None], C[i][None, :], D[i])
        hs = np.asarray(sys(1j * w)).reshape(-1)
        np.testing.assert_allclose(hs, h, rtol=1e-8)
    # DC and high-frequency gains of the formula: ω_b^α and ω_h^α
    np.testing.assert_allclose(k * np.prod(z / p, axis=1), wb**ALPHAS, rtol=1e-12)
    np.testing.assert_allclose(k, wh**ALPHAS, rtol=1e-15)


def test_exact_response_integer_orders_equal_the_pid_transfer_function():
    st = FOPID()
    w = np.logspace(-2, 4, 300)
    kp, ki, _, kd, _ = PAPER
    ctf = control.tf([kd, kp, ki], [0.0041, 1.0, 0.0])
    np.testing.assert_allclose(
        st.frequency_response([PAPER], w)[0], np.asarray(ctf(1j * w)).reshape(-1), rtol=1e-12
    )


def test_exact_response_uses_the_fractional_powers():
    st = FOPID(tf=0.002)
    kp, ki, lam, kd, mu = 10.0, 50.0, 0.7, 0.3, 1.3
    w = np.logspace(-1, 3, 50)
    expect = (
        kp
        + ki * w**-lam * (np.cos(lam * np.pi / 2) - 1j * np.sin(lam * np.pi / 2))
        + kd * w**mu * (np.cos(mu * np.pi / 2) + 1j * np.sin(mu * np.pi / 2))
    ) / (1 + 0.002j * w)
    np.testing.assert_allclose(st.frequency_response([[kp, ki, lam, kd, mu]], w)[0], expect)


def test_integer_orders_take_the_pid_path_exactly():
    dc = FOPID().discretize(np.array([PAPER, _row(PAPER_GAINS, 0.9, 1.1)]), 1e-3)
    coef = discretize(PIDGains.parallel(PAPER[0], PAPER[1], PAPER[3], 0.0041), 1e-3).coef
    assert dc.ad[0, 0, 0] == coef[0] and dc.ad[0, 1, 0] == coef[1] and dc.ad[0, 1, 1] == 1.0
    assert dc.bd[0, 0, 0] == coef[2] and dc.bd[0, 1, 0] == coef[3]
    assert dc.cd[0, 0] == coef[4] and dc.cd[0, 1] == coef[5] and dc.dd[0, 0] == coef[6]
    assert not dc.ad[0, 2:].any() and not dc.cd[0, 2:].any()  # padding is inert
    assert dc.nx == 2 + 2 * 9


def test_rational_realisation_tracks_the_exact_controller():
    st = FOPID()
    P = np.array([_row(PAPER_GAINS, 0.9, 1.1), _row(PAPER_GAINS, 1.2, 0.8)])
    A, B, C, D = st.continuous_ss(P)
    lo, hi = accuracy_band(st.omega_c, 1e-3)
    w = np.logspace(np.log10(lo), np.log10(hi), 500)
    ratio = ss_response(A, B, C, D, 1j * w) / st.frequency_response(P, w)
    assert np.abs(20 * np.log10(np.abs(ratio))).max() <= 0.5
    assert np.abs(np.degrees(np.angle(ratio))).max() <= 2.0
    # the integer part s^-1 is exact: one pole at the origin, the others strictly stable
    eig = np.linalg.eigvals(A)
    assert np.all(np.sum(np.abs(eig) < 1e-9, axis=1) == 1)
    assert np.all(np.sort(eig.real, axis=1)[:, -2] < 0)


def test_tustin_discretisation_matches_python_control_c2d():
    st = FOPID()
    P = np.array([_row(PAPER_GAINS, 0.8, 1.2)])
    A, B, C, D = st.continuous_ss(P)
    dc = st.discretize(P, 1e-3)
    sysd = control.c2d(control.ss(A[0], B[0][:, None], C[0][None, :], D[0]), 1e-3, "tustin")
    w = np.logspace(0, np.log10(3000), 200)
    ref = np.asarray(sysd(np.exp(1j * w * 1e-3))).reshape(-1)
    np.testing.assert_allclose(dc.response(w)[0], ref, rtol=1e-7)
    # the integrator survives discretisation: an eigenvalue at z = 1
    assert np.min(np.abs(np.linalg.eigvals(dc.ad[0]) - 1.0)) < 1e-12


def test_monje_integer_orders_reproduce_monje_evaluate():
    rows = [PAPER, _row(REF2_PRINTED), [1e4, 1e2, 1.0, 1.0, 1.0], [10.0, 1e4, 1.0, 0.01, 1.0]]
    tfs = [0.0041, 0.0069, 0.0041, 0.0041]
    P = np.c_[np.array(rows), tfs]
    ours = monje_evaluate_fopid(P, structure=FOPID(tf="free"))
    P = np.array(rows)
    ref = monje_evaluate(P[:, 0], P[:, 0] / P[:, 1], P[:, 3] / P[:, 0], tfs)
    for name in ref.__dataclass_fields__:
        np.testing.assert_allclose(
            getattr(ours, name), getattr(ref, name), rtol=1e-9, atol=1e-9, err_msg=name
        )


def test_monje_fractional_crossover_and_margin_against_brentq():
    st = FOPID()
    P = np.array([_row(PAPER_GAINS, 0.9, 1.1), _row(PAPER_GAINS, 1.15, 0.85)])
    res = monje_evaluate_fopid(P)
    for i in range(2):

        def L(w, i=i):
            return st.frequency_response(P[i : i + 1], [w])[0, 0] / (1j * w) ** 2

        wc = optimize.brentq(lambda w: abs(L(w)) - 1.0, 10.0, 500.0, xtol=1e-13)
        pm = np.degrees(np.angle(L(wc))) + 180.0
        np.testing.assert_allclose(res.crossover_rad_s[i], wc, rtol=1e-10)
        np.testing.assert_allclose(res.phase_margin_deg[i], pm, rtol=1e-9)
        # Monje's d∠L/dω at ω_cg, by a wide central difference of the principal angle
        h = 1e-3 * wc
        slope = np.angle(L(wc + h) / L(wc - h)) / (2 * h)
        np.testing.assert_allclose(res.phase_slope[i], slope, rtol=1e-4)


def test_monje_fractional_stability_uses_the_realised_loop():
    low = np.array(_row(PAPER_GAINS, 0.9, 1.1))
    low[[0, 1, 3]] *= 1e-6  # the paper's loop with 120 dB less gain: unstable (Routh for PID)
    P = np.array([_row(PAPER_GAINS, 0.9, 1.1), low])
    res = monje_evaluate_fopid(P)
    poles = closed_loop_poles_fopid(P)
    assert res.stable.tolist() == (poles.real.max(axis=1) < 0).tolist()
    assert res.stable.tolist() == [True, False]
    assert res.violations[0, 0] == 0.0
    v = res.violations[1, 0]
    # the violation is the gain change (dB) that stabilises: just beyond it stable, short of
    # it unstable
    assert 0 < v < 60
    k = 10 ** (v / 20)
    for factor, stable in ((1.01, True), (0.99, False)):
        g = k**factor if k > 1 else k ** (1 / factor)
        scaled = P[1].copy()
        scaled[[0, 1, 3]] *= g
        assert (closed_loop_poles_fopid(scaled[None]).real.max() < 0) == stable


def test_bad_fopid_input_raises_clear_errors():
    with pytest.raises(GainError, match="lam"):
        FOPID().discretize([[1.0, 1.0, 2.5, 1.0, 1.0]], 1e-3)
    with pytest.raises(GainError, match="kp"):
        FOPID().frequency_response([[-1.0, 1.0, 1.0, 1.0, 1.0]], [1.0])
    with pytest.raises(ConfigError, match="tf"):
        FOPID(tf=-1.0)
    with pytest.raises(GainError, match="alpha"):
        oustaloup_zpk([1.2], 1.0, 10.0)


def test_monje_dispatch_by_structure():
    from pidgym.systems.delta.monje_structures import monje_evaluate_structure

    std = monje_evaluate_structure("pid", [[1853.4, 1073.7, 0.0413]])
    ref = monje_evaluate([1853.4], [1073.7], [0.0413])
    np.testing.assert_array_equal(std.violations, ref.violations)
    fo = monje_evaluate_structure(FOPID(), [_row(PAPER_GAINS, 0.9, 1.1)])
    assert isinstance(fo.phase_slope, np.ndarray)
    two = monje_evaluate_structure("pid2dof", [[PAPER[0], PAPER[1], PAPER[3], 0.5, 0.0]])
    np.testing.assert_allclose(two.phase_margin_deg, 55.02, atol=0.01)
    # any other structure (ADRC's linear equivalent here) from its own C(jω)
    ad = monje_evaluate_structure("adrc", [[1.0, 50.0, 200.0]])
    assert np.isfinite(ad.phase_margin_deg[0]) and ad.stable[0]
