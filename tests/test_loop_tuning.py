"""Acceptance: PSO-DE tunes user loops under an Ms limit to the independently found optimum.

For each case the batched loop problem (:func:`pidgym.systems.loop.evaluate.loop_fitness`) is
minimised with ``minimize(..., "psode", budget=3000, seed=0)`` over the default log box
``[1e-4, 1e4]`` per gain. The result is re-scored with an independent simulator: the
*continuous* loop in python-control (``forced_response`` of the load response on a 5 ms grid,
dead time by a 10th-order Padé approximant) and ``Ms`` from the exact ``P(jω)`` on a
40,000-point grid. The reference optimum is computed independently by scipy SLSQP on that
python-control model from a generic start. Checks: ``Ms <= 1.01 limit`` and load IAE within
5 % of the reference optimum.
"""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.optimize

from pidgym.optimizers import minimize
from pidgym.systems.loop.evaluate import loop_fitness, space
from pidgym.systems.loop.spec import loop_from_tf

G4 = control.tf([1.0], [1.0, 4.0, 6.0, 4.0, 1.0])
G1 = control.tf([1.0], [1.0, 1.0])
W = np.logspace(-3, 2, 40000)


def _c(x, tf):
    s = control.tf("s")
    kp, ki = x[0], x[1]
    kd = x[2] if len(x) > 2 else 0.0
    return kp + ki / s + kd * s / (1 + tf * s)


def _reference(G, delay, x, tf, horizon):
    """Independent (IAE, Ms) of the continuous loop: python-control and numpy."""
    Gd = G * control.tf(*control.pade(delay, 10)) if delay > 0 else G
    C = _c(x, tf)
    t = np.arange(0.0, horizon + 1e-9, 0.005)
    y = control.forced_response(control.feedback(Gd, C), t, np.ones_like(t)).outputs
    L = C(1j * W) * G(1j * W) * np.exp(-1j * W * delay)
    stable = bool(np.all(control.poles(control.feedback(Gd * C, 1)).real < 0))
    return float(np.trapezoid(np.abs(y), t)), float(np.abs(1 / (1 + L)).max()), stable


def _slsqp_optimum(G, delay, ms_max, tf, horizon, x0):
    cache: dict[tuple[float, ...], tuple[float, float, bool]] = {}

    def ref(x):
        key = tuple(np.round(x, 12))
        if key not in cache:
            cache[key] = _reference(G, delay, np.asarray(x), tf, horizon)
        return cache[key]

    def iae(x):
        v, _, stable = ref(x)
        return v if stable else 1e3

    cons = {"type": "ineq", "fun": lambda x: ms_max - ref(x)[1]}
    res = scipy.optimize.minimize(iae, x0, method="SLSQP", constraints=[cons],
                                  bounds=[(1e-3, 10.0)] * len(x0),
                                  options={"ftol": 1e-8, "maxiter": 200, "eps": 1e-6})  # fmt: skip
    assert res.success, res.message
    assert ref(res.x)[1] <= ms_max * (1 + 1e-6)
    return res.x, iae(res.x)


CASES = [
    # id, plant, delay, structure, tf, Ms limit, horizon (s), generic SLSQP start
    ("pi-4th-1.4", G4, 0.0, "pi", None, 1.4, 80.0, [0.3, 0.1]),
    ("pi-delay-1.4", G1, 1.0, "pi", None, 1.4, 40.0, [0.3, 0.3]),
    ("pid-4th-1.4", G4, 0.0, "pid", 0.1, 1.4, 80.0, [0.5, 0.2, 0.5]),
    ("pi-4th-2.0", G4, 0.0, "pi", None, 2.0, 80.0, [0.3, 0.1]),
]


@pytest.mark.slow
@pytest.mark.parametrize(("name", "G", "delay", "structure", "tf", "ms_max", "horizon", "x0"),
                         CASES, ids=[c[0] for c in CASES])  # fmt: skip
def test_psode_reaches_the_constrained_iae_optimum(
    name, G, delay, structure, tf, ms_max, horizon, x0
):
    spec = loop_from_tf(G, structure=structure, tf=tf, delay=delay, period=0.01,
                        horizon=horizon, ms_max=ms_max)  # fmt: skip
    res = minimize(loop_fitness(spec), space(spec), "psode", budget=3000, seed=0)
    iae, ms, stable = _reference(G, delay, res.best_x, tf or 0.0, horizon)
    x_ref, iae_ref = _slsqp_optimum(G, delay, ms_max, tf or 0.0, horizon, np.array(x0))
    print(f"{name}: psode x={np.round(res.best_x, 4)} IAE={iae:.4f} Ms={ms:.4f}; "
          f"SLSQP x={np.round(x_ref, 4)} IAE={iae_ref:.4f}")  # fmt: skip
    assert stable
    assert ms <= 1.01 * ms_max
    assert iae <= 1.05 * iae_ref
