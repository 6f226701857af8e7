"""The numpy sampled-data margins against a python-control implementation of the same loop.

The reference builds the loop with python-control (``ss`` of the simulation's controller,
``c2d`` ZOH of 1/s², series, ``feedback`` + ``poles``) and evaluates it with python-control's
frequency response; :func:`pidgym.systems.delta.monje.sampled_margins` uses the closed-form
ZOH plant and numpy. Every figure must agree (crossings to 1e-9 relative, margins to 1e-8,
poles to 1e-9) for the three discretisations, several gains and 0-2 samples of delay.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from scipy import optimize

from pidgym.controllers.pid import PAPER_GAINS, REF2_PRINTED, PIDGains, discretize
from pidgym.systems.delta.monje import sampled_margins
from pidgym.systems.delta.monje_reference import _scalar_gains


def reference(gains, ts, method, delay_samples):
    kp, ki, kd, tf = _scalar_gains(gains)
    ad, bd, cd, dd = discretize(PIDGains.parallel(kp, ki, kd, tf), ts, method).state_space()
    Cz = control.ss(ad, bd, cd, dd, ts)
    Gz = control.c2d(control.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]], 0.0), ts)
    Lz = Gz * Cz
    if delay_samples:
        d = delay_samples
        Bd = np.zeros((d, 1))
        Bd[0, 0] = 1.0
        Cdl = np.zeros((1, d))
        Cdl[0, -1] = 1.0
        Lz = control.ss(np.eye(d, k=-1), Bd, Cdl, 0.0, ts) * Lz

    def resp(w):
        return np.asarray(Lz(np.exp(1j * np.asarray(w) * ts)), dtype=complex).reshape(-1)

    om = np.logspace(-3, math.log10(math.pi / ts * (1 - 1e-9)), 4000)
    Lw = resp(om)
    wcs = [
        optimize.brentq(
            lambda w: float(np.log(np.abs(resp([w])[0]))), om[i], om[i + 1], xtol=1e-14, rtol=1e-14
        )  # fmt: skip
        for i in np.nonzero(np.diff(np.sign(np.log(np.abs(Lw)))))[0]
    ]
    pms = [float(np.remainder(np.angle(resp([w])[0], deg=True), 360.0) - 180.0) for w in wcs]
    a = np.angle(-Lw)
    idx = np.nonzero((np.diff(np.sign(a)) != 0) & (np.abs(np.diff(a)) < np.pi))[0]
    w180 = [
        optimize.brentq(
            lambda w: float(np.angle(-resp([w])[0])), om[i], om[i + 1], xtol=1e-14, rtol=1e-14
        )  # fmt: skip
        for i in idx
    ]
    gdb = [float(-20 * np.log10(np.abs(resp([w])[0]))) for w in w180]
    poles = control.poles(control.feedback(Lz, 1))
    return wcs, pms, w180, gdb, poles


CASES = [
    (PAPER_GAINS, 1e-3, "tustin", 0),
    (PAPER_GAINS, 1e-3, "zoh", 1),
    (PAPER_GAINS, 1e-3, "forward_euler", 2),
    (REF2_PRINTED, 1e-3, "tustin", 1),
    (REF2_PRINTED, 1e-4, "zoh", 0),
    (PIDGains.standard(806.5, 414.0, 0.0617), 1e-3, "tustin", 0),
    (PIDGains.standard(3000.0, 0.05, 0.004), 1e-3, "tustin", 0),  # unstable at 1 kHz
]


@pytest.mark.parametrize(("gains", "ts", "method", "delay"), CASES)
def test_sampled_margins_equal_python_control(gains, ts, method, delay):
    s = sampled_margins(gains, ts, method, delay_samples=delay)
    wcs, pms, w180, gdb, poles = reference(gains, ts, method, delay)
    if wcs:
        k = int(np.argmin(np.abs(pms)))
        assert s["crossover_rad_s"] == pytest.approx(wcs[k], rel=1e-9)
        assert s["phase_margin_deg"] == pytest.approx(pms[k], abs=1e-8)
    else:
        assert s["phase_margin_deg"] == math.inf
    if gdb:
        k = int(np.argmin(np.abs(gdb)))
        assert s["phase_crossover_rad_s"] == pytest.approx(w180[k], rel=1e-9)
        assert s["gain_margin_db"] == pytest.approx(gdb[k], abs=1e-8)
    else:
        assert s["gain_margin_db"] == math.inf and s["phase_crossover_rad_s"] == 0.0
    ours = np.sort_complex(s["closed_loop_poles"])
    ref = np.sort_complex(poles)
    assert ours.shape == ref.shape
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-9)
    assert s["stable"] == bool(np.all(np.abs(ref) < 1.0))


def test_an_unstable_case_is_reported_unstable():
    assert not sampled_margins(PIDGains.standard(3000.0, 0.05, 0.004), 1e-3)["stable"]
