"""Step metrics against closed-form responses and python-control's step_info; Z-N procedure."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pidgym.controllers.ziegler_nichols import find_ultimate_gain, lti_p_simulator, zn_gains
from pidgym.errors import ConfigError
from pidgym.jsonio import dumps
from pidgym.metrics import mae, max_error, rmse, step_metrics


def _second_order(t, zeta, wn):
    wd = wn * np.sqrt(1 - zeta**2)
    return 1 - np.exp(-zeta * wn * t) * (
        np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t)
    )


@pytest.mark.parametrize("zeta", [0.2, 0.5, 0.7])
def test_second_order_overshoot_closed_form(zeta):
    t = np.linspace(0, 10, 100001)
    y = _second_order(t, zeta, 3.0)
    sm = step_metrics(t, y[None, :, None], 0.0, 1.0)
    expect = 100 * np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2))
    assert sm.overshoot_pct[0, 0] == pytest.approx(expect, rel=1e-6)


@pytest.mark.parametrize("zeta,wn", [(0.3, 2.0), (0.6, 5.0), (1.5, 1.0)])
def test_against_python_control_step_info(zeta, wn):
    control = pytest.importorskip("control")
    sys_ = control.tf([wn**2], [1, 2 * zeta * wn, wn**2])
    t = np.linspace(0, 60 / wn, 60001)
    y = control.step_response(sys_, T=t).outputs
    info = control.step_info(y, T=t, SettlingTimeThreshold=0.02, RiseTimeLimits=(0.1, 0.9))
    sm = step_metrics(t, y[None, :, None], 0.0, 1.0)
    dt = t[1] - t[0]
    assert sm.overshoot_pct[0, 0] == pytest.approx(info["Overshoot"], abs=1e-3)
    assert sm.rise_time_s[0, 0] == pytest.approx(info["RiseTime"], abs=2 * dt)
    assert sm.settling_time_s[0, 0] == pytest.approx(info["SettlingTime"], abs=2 * dt)


def test_first_order_closed_form_and_offsets():
    tau = 0.2
    t = np.linspace(0, 3, 3001)
    # a downward step from 1.0 to 0.5 on axis 0, upward 0 -> 2 on axis 1, two batch rows
    y = np.stack([1.0 - 0.5 * (1 - np.exp(-t / tau)), 2.0 * (1 - np.exp(-t / tau))], axis=1)
    sm = step_metrics(t, np.stack([y, y]), [1.0, 0.0], [0.5, 2.0])
    np.testing.assert_allclose(sm.rise_time_s, tau * np.log(9), rtol=1e-5)
    np.testing.assert_allclose(sm.settling_time_s, tau * np.log(50), rtol=1e-5)
    np.testing.assert_allclose(sm.overshoot_pct, 0.0)
    assert sm.reasons == [{}, {}]


def test_undefined_metrics_have_reasons_and_become_null():
    t = np.linspace(0, 1, 101)
    y = np.stack([0.5 * (1 - np.exp(-5 * t)), np.zeros_like(t)], axis=1)[None]
    sm = step_metrics(t, y, 0.0, [1.0, 0.0])
    assert np.isnan(sm.rise_time_s).all() and np.isnan(sm.settling_time_s).all()
    assert "never reaches 90 %" in sm.reasons[0]["rise_time_s"]
    assert "zero step amplitude" in sm.reasons[0]["overshoot_pct"]
    assert "not within" in sm.reasons[0]["settling_time_s"]
    rec = {"rise_time_s": sm.rise_time_s[0], "rise_time_s_reason": sm.reasons[0]["rise_time_s"]}
    out = json.loads(dumps(rec))
    assert out["rise_time_s"] == [None, None] and "never" in out["rise_time_s_reason"]


def test_valid_mask_and_error_metrics():
    e = np.array([[[1.0, -2.0], [3.0, 2.0], [np.nan, 100.0]]])
    valid = np.array([[True, True, False]])
    np.testing.assert_allclose(mae(e, valid), [[2.0, 2.0]])
    np.testing.assert_allclose(rmse(e, valid), [[np.sqrt(5.0), 2.0]])
    np.testing.assert_allclose(max_error(e, valid), [[3.0, 2.0]])
    assert np.isnan(mae(e, np.zeros((1, 3), bool))).all()


def test_zn_on_third_order_lag():
    sim = lti_p_simulator([1.0], [1.0, 3.0, 3.0, 1.0], t_end=60.0, dt=0.01)
    u = find_ultimate_gain(sim, 1.0, 50.0)
    assert u.ku == pytest.approx(8.0, rel=5e-3)
    assert u.tu == pytest.approx(2 * np.pi / np.sqrt(3), rel=5e-3)
    kp, ki, kd = u.gains("pid")
    assert (kp, ki, kd) == pytest.approx((0.6 * u.ku, 1.2 * u.ku / u.tu, 0.075 * u.ku * u.tu))


def test_zn_second_order_has_no_ultimate_gain():
    sim = lti_p_simulator([1.0], [1.0, 2.0, 1.0], t_end=30.0, dt=0.01)
    with pytest.raises(ConfigError, match="no ultimate gain"):
        find_ultimate_gain(sim, 1.0, 1e3)


def test_zn_rules_and_bad_input():
    assert zn_gains(8.0, 2.0, "p") == (4.0, 0.0, 0.0)
    with pytest.raises(ConfigError):
        zn_gains(8.0, 2.0, "pidd")
    with pytest.raises(ConfigError):
        zn_gains(-1.0, 2.0)
