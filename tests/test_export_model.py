"""DiscreteController: construction, independent check against python-control, JSON, errors."""

from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest

from pidgym.controllers.export import AntiWindup, DiscreteController, pid_controller
from pidgym.controllers.pid import PAPER_GAINS, REF2_PRINTED, PIDGains, discretize
from pidgym.errors import ConfigError, GainError, ShapeError

OMEGA = np.array([0.3, 3.0, 30.0, 76.6, 300.0, 1000.0])  # rad/s, below Nyquist (3141.6)


def _freq_resp(ctrl: DiscreteController, ch: int, omega: np.ndarray) -> np.ndarray:
    """``Cd (zI - Ad)^-1 Bd + Dd`` at ``z = exp(j w ts)`` for input 0 of channel ``ch``."""
    z = np.exp(1j * omega * ctrl.ts)
    a, b, c, d = ctrl.ad[ch], ctrl.bd[ch][:, 0], ctrl.cd[ch], ctrl.dd[ch][0]
    eye = np.eye(ctrl.n_states)
    return np.array([c @ np.linalg.solve(zk * eye - a, b) + d for zk in z])


@pytest.mark.parametrize("method,ctl_method", [("tustin", "tustin"), ("zoh", "zoh"),
                                               ("forward_euler", "euler")])  # fmt: skip
@pytest.mark.parametrize("gains", [PAPER_GAINS, REF2_PRINTED], ids=["paper", "ref2"])
def test_from_pid_matches_python_control_c2d(gains, method, ctl_method):
    """The matrices realise python-control c2d of C(s) = (Kd s² + Kp s + Ki)/(s (Tf s + 1))."""
    ts = 1e-3
    ctrl = pid_controller(gains, ts, method)
    g = gains.as_dict()
    cs = control.tf([g["kd"], g["kp"], g["ki"]], [g["tf"], 1.0, 0.0])
    cz = control.c2d(cs, ts, method=ctl_method)
    want = np.array([complex(cz(np.exp(1j * w * ts))) for w in OMEGA])
    for ch in range(3):
        np.testing.assert_allclose(_freq_resp(ctrl, ch, OMEGA), want, rtol=1e-8)


def test_from_pid_uses_pid_discretize_per_channel():
    gains = PIDGains.standard([1853.4, 900.0, 1200.0], [1073.7, 50.0, np.inf], 0.0413, 0.0041)
    ctrl = pid_controller(gains, 1e-3, "zoh", torque_limit=2.5)
    ad, bd, cd, dd = discretize(gains, 1e-3, "zoh").state_space()
    np.testing.assert_array_equal(ctrl.ad, ad)
    np.testing.assert_array_equal(ctrl.bd, bd)
    np.testing.assert_array_equal(ctrl.cd, cd[:, 0, :])
    np.testing.assert_array_equal(ctrl.dd, dd[:, 0, :])
    assert ctrl.n_channels == 3 and ctrl.n_states == 2 and ctrl.n_inputs == 1
    aw = ctrl.anti_windup
    assert aw.kind == "conditional" and aw.states == (1,) and aw.signal == "external"
    np.testing.assert_array_equal(aw.v_max, [2.5] * 3)
    np.testing.assert_array_equal(aw.v_min, [-2.5] * 3)
    np.testing.assert_array_equal(ctrl.x0, np.zeros((3, 2)))
    assert np.all(np.isinf(ctrl.u_max)) and ctrl.method == "zoh" and ctrl.ts == 1e-3


def test_scalar_gains_fill_n_channels():
    ctrl = pid_controller(PAPER_GAINS, 1e-3, n_channels=2)
    assert ctrl.n_channels == 2
    np.testing.assert_array_equal(ctrl.ad[0], ctrl.ad[1])


def test_json_round_trip_is_exact():
    gains = PIDGains.standard([1853.4, 10.0, 7.0], [1073.7, np.inf, 3.0], 0.0413, 0.0041)
    ctrl = pid_controller(gains, 1e-3, "tustin", torque_limit=5.0)
    text = ctrl.to_json()
    d = json.loads(text)  # strict JSON: no Infinity/NaN tokens
    assert d["u_max"] == [None, None, None] and d["anti_windup"]["v_max"] == [5.0] * 3
    back = DiscreteController.from_json(text)
    for name in ("ad", "bd", "cd", "dd", "x0", "u_min", "u_max"):
        np.testing.assert_array_equal(getattr(back, name), getattr(ctrl, name))
    np.testing.assert_array_equal(back.anti_windup.v_min, ctrl.anti_windup.v_min)
    assert back.to_json() == text
    assert back.notes == ctrl.notes and back.source == ctrl.source


def test_from_state_space_with_python_control_two_input_controller():
    """A 2-DOF PI ``u = Kp (b r - y) + Ki/s (r - y)`` with inputs [r, y], from python-control."""
    kp, ki, bw, ts = 2.0, 5.0, 0.5, 0.01
    sys_c = control.ss([[0.0]], [[1.0, -1.0]], [[ki]], [[kp * bw, -kp]])
    sys_d = control.c2d(sys_c, ts, "zoh")
    ctrl = DiscreteController.from_state_space(
        sys_d.A, sys_d.B, sys_d.C, sys_d.D, ts, n_channels=3, method="zoh",
        input_names=("r", "y"), state_names=("I",),
        u_min=-1.0, u_max=1.0,
        anti_windup=AntiWindup("conditional", (0,), "output", direction=[1.0, -1.0]),
    )  # fmt: skip
    assert (ctrl.n_channels, ctrl.n_states, ctrl.n_inputs) == (3, 1, 2)
    np.testing.assert_allclose(ctrl.bd[2], [[ts, -ts]], rtol=1e-12)
    np.testing.assert_allclose(ctrl.dd[1], [kp * bw, -kp])
    np.testing.assert_array_equal(ctrl.anti_windup.direction, [[1.0, -1.0]] * 3)
    assert DiscreteController.from_json(ctrl.to_json()).to_json() == ctrl.to_json()


@pytest.mark.parametrize(
    "kwargs,exc,match",
    [
        ({"ad": [[[1.0]]] * 2, "bd": [[[1.0]]] * 3}, ShapeError, "bd"),
        ({"ad": [1.0, 2.0]}, ShapeError, "ad must be"),
        ({"cd": [1.0, 2.0]}, ShapeError, "cd"),
        ({"dd": [[math.nan]]}, GainError, "dd contains NaN"),
        ({"ts": 0.0}, ConfigError, "ts must be"),
        ({"u_min": 2.0, "u_max": 1.0}, ConfigError, "u_min"),
        ({"name": "my-ctrl"}, ConfigError, "name must be"),
        ({"input_names": ("a", "b")}, ShapeError, "input_names"),
        ({"anti_windup": AntiWindup("conditional", (3,))}, ConfigError, "anti_windup.states"),
        ({"anti_windup": AntiWindup("conditional", ())}, ConfigError, "integrator state"),
        ({"anti_windup": AntiWindup("clamp", (0,))}, ConfigError, "anti_windup.kind"),
        ({"anti_windup": AntiWindup("conditional", (0,), "torque")}, ConfigError, "signal"),
    ],
)
def test_bad_input_gives_a_clear_error(kwargs, exc, match):
    base = {"ad": [[0.5]], "bd": [[1.0]], "cd": [2.0], "dd": [0.1], "ts": 1e-3}
    with pytest.raises(exc, match=match):
        DiscreteController(**{**base, **kwargs})


def test_from_pid_rejects_a_batch_and_bad_limits():
    with pytest.raises(ShapeError, match="one row"):
        pid_controller(PAPER_GAINS.broadcast(2, 3))
    with pytest.raises(ConfigError, match="torque_limit"):
        pid_controller(PAPER_GAINS, torque_limit=-1.0)
    with pytest.raises(ConfigError, match="method"):
        pid_controller(PAPER_GAINS, method="bilinear")


def test_from_json_rejects_other_documents():
    with pytest.raises(ConfigError, match="not a pidgym.discrete_controller"):
        DiscreteController.from_json('{"format": "something else"}')
    with pytest.raises(ConfigError, match="not valid JSON"):
        DiscreteController.from_json("{")
