"""User LTI plants: normalisation, exact ZOH sampling with a fractional dead time, P(jω)."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.signal

from pidgym.analysis.lti import LTIPlant, as_lti_plant, discretize, stack_discrete
from pidgym.errors import ConfigError, ShapeError

G4 = control.tf([1.0], [1.0, 4.0, 6.0, 4.0, 1.0])  # 1/(s+1)^4
W = np.logspace(-2, 2, 37)


@pytest.mark.parametrize(
    "plant",
    [
        G4,
        control.tf2ss(G4),
        ([1.0], [1.0, 4.0, 6.0, 4.0, 1.0]),
        tuple(
            np.asarray(m)
            for m in (
                control.tf2ss(G4).A,
                control.tf2ss(G4).B,
                control.tf2ss(G4).C,
                control.tf2ss(G4).D,
            )
        ),  # fmt: skip
    ],
    ids=["tf", "ss", "num-den", "abcd"],
)
def test_every_input_form_has_the_python_control_frequency_response(plant):
    p = as_lti_plant(plant, delay=0.3)
    ref = G4(1j * W) * np.exp(-1j * W * 0.3)
    np.testing.assert_allclose(p.frequency_response(W), ref, rtol=1e-10, atol=1e-14)
    assert p.delay == 0.3 and p.nx == 4 and not p.is_discrete


def test_zpk_and_dc_gain():
    p = as_lti_plant(control.tf([2.0, 2.0], [1.0, 5.0, 6.0]))  # 2(s+1)/((s+2)(s+3))
    z, poles, k = p.zpk()
    np.testing.assert_allclose(np.sort(z.real), [-1.0], atol=1e-10)
    np.testing.assert_allclose(np.sort(poles.real), [-3.0, -2.0], atol=1e-10)
    assert k == pytest.approx(2.0)
    assert p.dc_gain() == pytest.approx(2.0 / 6.0)


def test_zoh_without_delay_matches_scipy_cont2discrete():
    p = as_lti_plant(G4)
    d = discretize(p, 0.1)
    Ad, Bd, *_ = scipy.signal.cont2discrete((p.A, p.B[:, None], p.C[None], [[0.0]]), 0.1, "zoh")
    np.testing.assert_allclose(d.Phi, Ad, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(d.G0, Bd[:, 0], rtol=1e-12, atol=1e-14)
    assert d.m == 0 and d.tau == 0.0
    np.testing.assert_allclose(d.G1, 0.0, atol=1e-15)


def test_sampled_frequency_response_matches_python_control_c2d():
    h = 0.05
    for L in (0.0, 0.2):  # 0.2 = 4 whole samples
        d = discretize(as_lti_plant(G4, delay=L), h)
        Pd = control.c2d(G4, h, "zoh")
        z = np.exp(1j * W * h)
        ref = Pd(z) * z ** (-round(L / h))
        np.testing.assert_allclose(d.frequency_response(W), ref, rtol=1e-9, atol=1e-13)


@pytest.mark.parametrize("L", [0.0, 0.1, 0.237, 0.5, 1.03])
def test_fractional_delay_is_exact_against_a_fine_step_reference(L):
    """Piecewise-constant input through 1/(s+1)^4 with dead time L (not a multiple of h).

    Reference: scipy.signal.lsim with zero-order interpolation on a 1 ms grid that contains
    every switching instant k h + L of the delayed input (exact up to rounding).
    """
    h, N = 0.1, 60
    rng = np.random.default_rng(3)
    v = rng.normal(size=N)
    p = as_lti_plant(G4, delay=L)
    d = discretize(p, h)
    Ap, Bp, Cp = d.augmented()
    z = np.zeros(Ap.shape[0])
    y = np.empty(N)
    for k in range(N):
        y[k] = Cp @ z
        z = Ap @ z + Bp * v[k]
    dt = 0.001
    t = np.arange(0, round(N * h / dt) + 1) * dt
    kk = np.floor((t - L) / h + 1e-9).astype(int)
    u = np.where(kk >= 0, v[np.clip(kk, 0, N - 1)], 0.0)
    _, yr, _ = scipy.signal.lsim((p.A, p.B[:, None], p.C[None], [[0.0]]), u, t, interp=False)
    idx = np.round(np.arange(N) * h / dt).astype(int)
    np.testing.assert_allclose(y, yr[idx], atol=1e-9)


def test_feedthrough_uses_the_input_before_the_hold_update():
    # P = (s + 2)/(s + 1): y = u + x with dx = -x + u; sampled just before the update
    d = discretize(as_lti_plant(([1.0, 2.0], [1.0, 1.0])), 0.1)
    Ap, Bp, Cp = d.augmented()
    z = Ap @ np.zeros(Ap.shape[0]) + Bp * 1.0  # unit input held over [0, h)
    assert Cp @ z == pytest.approx(1.0 + (1.0 - np.exp(-0.1)), rel=1e-12)


def test_discrete_plant_accepted_only_at_its_own_period():
    Pd = control.c2d(G4, 0.1, "zoh")
    p = as_lti_plant(Pd, delay=0.3, period=0.1)
    d = discretize(p, 0.1)
    assert d.m == 3
    z = np.exp(1j * W * 0.1)
    np.testing.assert_allclose(d.frequency_response(W), Pd(z) * z**-3, rtol=1e-9)
    with pytest.raises(ConfigError, match="dt=0.1.*0.05"):
        as_lti_plant(Pd, period=0.05)
    with pytest.raises(ConfigError, match="multiple of its dt"):
        as_lti_plant(Pd, delay=0.25, period=0.1)


def test_bad_plants_are_one_line_errors():
    with pytest.raises(ConfigError, match="SISO"):
        as_lti_plant(control.tf([[[1]], [[1]]], [[[1, 1]], [[1, 2]]]))
    with pytest.raises(ConfigError, match="improper"):
        as_lti_plant(([1.0, 0.0, 0.0], [1.0, 1.0]))
    with pytest.raises(ConfigError, match="delay"):
        as_lti_plant(G4, delay=-1.0)
    with pytest.raises(ShapeError, match="B must have 2"):
        as_lti_plant((np.eye(2), [1.0], [1.0, 0.0], 0.0))
    with pytest.raises(ConfigError, match="period"):
        discretize(as_lti_plant(G4), 0.0)


def test_stack_discrete_requires_equal_state_counts():
    a = discretize(as_lti_plant(G4), 0.1)
    b = discretize(as_lti_plant(G4, delay=0.35), 0.1)
    st = stack_discrete([a, b])
    assert st["Phi"].shape == (2, 4, 4) and st["m"].tolist() == [0, 3]
    c = discretize(as_lti_plant(([1.0], [1.0, 1.0])), 0.1)
    with pytest.raises(ShapeError, match="same nx"):
        stack_discrete([a, c])
    assert isinstance(as_lti_plant(as_lti_plant(G4), delay=0.1), LTIPlant)
