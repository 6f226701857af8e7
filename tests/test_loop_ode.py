"""Nonlinear user plants: operating point, linearisation, RK4 loop, numba = numpy, two tanks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pidgym.analysis.lti import discretize, stack_discrete
from pidgym.controllers.loop_pid import LoopPIDConfig, parallel_gains
from pidgym.errors import ConfigError, ShapeError
from pidgym.systems.loop.ode_examples import ORIFICE_AREA, PUMP_GAIN, TANK_AREA, G, two_tank
from pidgym.systems.loop.ode_plant import ODEPlant, linearize, operating_point
from pidgym.systems.loop.ode_simulate import last_backend, simulate_ode_loop
from pidgym.systems.loop.simulate import simulate_loop

A2 = np.array([[-0.5, 1.0], [-1.0, -0.7]])
B2 = np.array([0.0, 2.0])


def _lin_f(t, x, u, p):
    return x @ A2.T + u[:, None] * B2[None, :]


def _lin_h(x, p):
    return x[:, 0] + 0.5 * x[:, 1]


def test_two_tank_operating_point_and_linearisation_are_the_analytic_ones():
    p = two_tank(10.0)
    x, y = operating_point(p)
    hss = (PUMP_GAIN * 10.0 / ORIFICE_AREA) ** 2 / (2 * G)
    np.testing.assert_allclose(x, [hss, hss], rtol=1e-10)
    assert y == pytest.approx(hss) and hss == pytest.approx(0.1749, abs=1e-4)
    lin = linearize(p)
    k = ORIFICE_AREA * math.sqrt(2 * G) / (2 * math.sqrt(hss)) / TANK_AREA  # 1/T, 1/s
    np.testing.assert_allclose(lin.A, [[-k, 0.0], [k, -k]], rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(lin.B, [PUMP_GAIN / TANK_AREA, 0.0], rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(lin.C, [0.0, 1.0], atol=1e-9)
    assert 1 / k == pytest.approx(16.4, abs=0.05)


def test_rk4_loop_of_a_linear_ode_equals_the_exact_zoh_loop():
    plant = ODEPlant(_lin_f, _lin_h, np.zeros(2))
    cfg = LoopPIDConfig("pid", tf=0.2, period=0.1, b=0.8, c=0.2)
    G_ = parallel_gains(cfg, np.array([[1.0, 0.6, 0.3], [0.5, 0.2, 0.1]]))
    r = simulate_ode_loop(plant, G_, cfg, 20.0, setpoint=1.0, load=0.5, substeps=8,
                          backend="numpy", record=True)  # fmt: skip
    lin = linearize(plant)
    np.testing.assert_allclose(lin.A, A2, atol=1e-8)
    ref = simulate_loop(stack_discrete([discretize(lin, 0.1)]), G_, cfg, 20.0, setpoint=1.0,
                        load=0.5, record=True)  # fmt: skip
    np.testing.assert_allclose(r.y, ref.y, atol=1e-6)  # RK4 error, 8 steps per period
    np.testing.assert_allclose(r.metrics["iae"], ref.metrics["iae"], rtol=1e-5)


def test_small_steps_on_the_two_tanks_follow_the_linearised_loop():
    p = two_tank(10.0)
    cfg = LoopPIDConfig("pi", period=0.5)
    G_ = parallel_gains(cfg, np.array([[60.0, 2.0]]))
    nl = simulate_ode_loop(p, G_, cfg, 300.0, setpoint=1e-4, load=0.0, backend="numpy")
    lin = simulate_loop(stack_discrete([discretize(linearize(p), 0.5)]), G_, cfg, 300.0,
                        setpoint=1e-4, load=0.0)  # fmt: skip
    assert nl.metrics["iae"][0] == pytest.approx(lin.metrics["iae"][0], rel=1e-2)
    assert nl.metrics["overshoot_pct"][0] == pytest.approx(lin.metrics["overshoot_pct"][0],
                                                           abs=0.5)  # fmt: skip
    # a large step shows the nonlinearity (slower drain at a lower level)
    big = simulate_ode_loop(p, G_, cfg, 300.0, setpoint=0.08, load=0.0, backend="numpy")
    assert abs(big.metrics["iae"][0] / 0.08 - lin.metrics["iae"][0] / 1e-4) > 0.02 * (
        lin.metrics["iae"][0] / 1e-4
    )


def test_bad_user_functions_are_reported():
    with pytest.raises(ShapeError, match="f must return"):
        ODEPlant(lambda t, x, u, p: x[:, :1], _lin_h, np.zeros(2))
    with pytest.raises(ShapeError, match="h must return"):
        ODEPlant(_lin_f, lambda x, p: x, np.zeros(2))
    with pytest.raises(ConfigError, match="steady state"):
        operating_point(ODEPlant(lambda t, x, u, p: np.ones_like(x), _lin_h, np.zeros(2)))


def _numba_hostile_f(t, x, u, p):
    out = _lin_f(t, x, u, p)
    return np.asarray(out.tolist())  # .tolist() on 2-D arrays is not numba-compilable


@pytest.mark.slow
def test_compiled_backend_equals_numpy_and_falls_back_for_plain_python():
    p = two_tank(10.0)
    cfg = LoopPIDConfig("pid", tf=1.0, period=0.5, u_min=-10.0, u_max=12.0)
    G_ = parallel_gains(cfg, np.array([[60.0, 2.0, 20.0], [5000.0, 3000.0, 0.0]]))
    a = simulate_ode_loop(p, G_, cfg, 200.0, setpoint=0.01, load=0.3, backend="numba")
    assert last_backend() == "numba"
    b = simulate_ode_loop(p, G_, cfg, 200.0, setpoint=0.01, load=0.3, backend="numpy")
    assert last_backend() == "numpy"
    for k in a.metrics:
        np.testing.assert_allclose(a.metrics[k], b.metrics[k], rtol=1e-10, equal_nan=True)
    hostile = ODEPlant(_numba_hostile_f, _lin_h, np.zeros(2))
    cfg2 = LoopPIDConfig("pi", period=0.1)
    G2 = parallel_gains(cfg2, np.array([[1.0, 0.5]]))
    c = simulate_ode_loop(hostile, G2, cfg2, 5.0)
    assert last_backend() == "numpy"
    d = simulate_ode_loop(ODEPlant(_lin_f, _lin_h, np.zeros(2)), G2, cfg2, 5.0, backend="numpy")
    np.testing.assert_allclose(c.metrics["iae"], d.metrics["iae"], rtol=1e-12)
