"""The compiled Delta CTC loop driven by any controller structure."""

from __future__ import annotations

import numpy as np
import pytest

from pidgym.controllers.pid import PAPER_GAINS, PIDGains
from pidgym.errors import ConfigError
from pidgym.systems.delta.robot import stack_params
from pidgym.systems.delta.scenarios import make_scenario
from pidgym.systems.delta.simulate import simulate_delta, simulate_delta_structure

KP, KI, KD = (float(np.ravel(a)[0]) for a in (PAPER_GAINS.kp, PAPER_GAINS.ki, PAPER_GAINS.kd))
UNSTABLE = [1e4, 1e4 / 0.01, 1.0, 1e4 * 1e-4, 1.0]  # Routh-unstable PID as a FOPID row


def _rms(run):
    err = np.rad2deg(run.reference.theta[None] - run.theta)
    return np.sqrt(np.nanmean(err**2, axis=1))


def test_integer_fopid_and_pid_structure_equal_simulate_delta_bit_for_bit(short_path):
    sc = make_scenario("robust", waypoints=short_path)
    rows = np.array([[KP, KI, 1.0, KD, 1.0], UNSTABLE, [KP, KI, 0.9, KD, 1.1]])
    gains = PIDGains.parallel(rows[:2, 0], rows[:2, 1], rows[:2, 3], 0.0041)
    ref = simulate_delta(gains, [sc, sc], [3, 4])
    run = simulate_delta_structure("fopid", rows, [sc] * 3, [3, 4, 5], tf=0.0041)
    assert ref.div_step.tolist()[1] >= 0 and run.div_step.tolist()[:2] == ref.div_step.tolist()
    np.testing.assert_array_equal(run.theta[:2], ref.theta)  # includes the padded row 0
    np.testing.assert_array_equal(run.tau[:2], ref.tau)
    pid = simulate_delta_structure("pid", [[1853.4, 1073.7, 0.0413]], sc, 3, tf=0.0041)
    np.testing.assert_array_equal(pid.theta[0], ref.theta[0])
    pv = stack_params([sc.plant] * 2, 2)
    m_ref = ref.tracking_metrics(pv)
    m_run = simulate_delta_structure("fopid", rows[:2], [sc] * 2, [3, 4]).tracking_metrics(pv)
    for k, v in m_ref.items():
        np.testing.assert_array_equal(m_run[k], v, err_msg=k)


def test_rows_are_independent_and_parallel_equals_serial(short_path):
    sc = make_scenario("robust", waypoints=short_path)
    rows = np.array([[KP, KI, 0.9, KD, 1.1], [KP, KI, 1.1, KD, 0.9]])
    both = simulate_delta_structure("fopid", rows, sc, [1, 2], parallel=True)
    serial = simulate_delta_structure("fopid", rows, sc, [1, 2], parallel=False)
    np.testing.assert_array_equal(both.theta, serial.theta)
    one = simulate_delta_structure("fopid", rows[1:], sc, [2])
    np.testing.assert_array_equal(one.theta[0], both.theta[1])


def test_fractional_pid_and_adrc_track_the_robust_short_path(short_path):
    sc = make_scenario("robust", waypoints=short_path)
    pid = _rms(simulate_delta(PAPER_GAINS, sc, 0))
    fo = simulate_delta_structure("fopid", [[KP, KI, 0.9, KD, 1.1]], sc, 0)
    ad = simulate_delta_structure("adrc", [[1.0, 60.0, 240.0]], sc, 0, reference_rate=True)
    assert not fo.diverged.any() and not ad.diverged.any()
    # same order of error as the paper's PID (the fractional orders are a mild change) ...
    assert np.all(np.abs(_rms(fo) / pid - 1) < 0.2)
    # ... and the ADRC, whose ESO cancels the Table V/Table I model mismatch, beats it
    assert np.all(_rms(ad) < pid)


def test_adrc_setpoint_form_lags_a_moving_reference(short_path):
    # Gao's set-point law -kd z2 lags a ramp by 2 ṙ/ω_c; the reference-rate form does not
    sc = make_scenario("nominal", waypoints=short_path)
    lag = _rms(simulate_delta_structure("adrc", [[1.0, 60.0, 240.0]], sc, 0))
    rate = _rms(simulate_delta_structure("adrc", [[1.0, 60.0, 240.0]], sc, 0, reference_rate=True))
    qd = simulate_delta(PAPER_GAINS, sc, 0).reference.theta_dot
    predicted = np.rad2deg(2.0 / 60.0 * np.sqrt(np.mean(qd**2, axis=0)))
    np.testing.assert_allclose(lag[0], predicted, rtol=0.25)
    assert np.all(rate < 0.1 * lag)


def test_anti_windup_matches_the_pid_path_under_saturation(short_path):
    base = make_scenario("robust", waypoints=short_path)
    sc = make_scenario("robust", waypoints=short_path, plant=base.plant.replace(torque_limit=6.0))
    ref = simulate_delta(PAPER_GAINS, sc, 0)
    assert np.nanmax(np.abs(ref.tau)) == 6.0  # the limit is reached
    # the generic integrator mask reproduces the PID kernel's conditional integration
    pid = simulate_delta_structure("fopid", [[KP, KI, 1.0, KD, 1.0]], sc, 0)
    np.testing.assert_array_equal(pid.theta, ref.theta)
    fo = simulate_delta_structure("fopid", [[KP, KI, 0.9, KD, 1.1]], sc, 0)
    assert np.nanmax(np.abs(fo.tau)) == 6.0 and not fo.diverged.any()


def test_bad_calls_raise_clearly(short_path):
    sc = make_scenario("robust", waypoints=short_path)
    with pytest.raises(ConfigError, match="structure"):
        simulate_delta_structure(3, [[1.0]], sc)
    with pytest.raises(ConfigError, match="split the batch"):
        other = make_scenario("robust", waypoints=short_path, ts=2e-3)
        simulate_delta_structure("adrc", [[1.0, 50, 200]] * 2, [sc, other])


_PURE_SCRIPT = """
import json, sys
import numpy as np
from pidgym import jit
from pidgym.systems.delta.scenarios import make_scenario
from pidgym.systems.delta.simulate import simulate_delta_structure
from pidgym.systems.delta.path import Waypoints

wp = Waypoints.from_array(np.array([[0.0, 0.0, 0.0, -0.508], [0.15, 0.05, 0.0, -0.56]]))
base = make_scenario("robust", waypoints=wp, disturbance_window=(0.0, 1.0), delay_steps=1)
sc = make_scenario(
    "robust", waypoints=wp, disturbance_window=(0.0, 1.0), delay_steps=1,
    plant=base.plant.replace(torque_limit=4.0),
)
out = {"compiled": jit.is_compiled()}
rows = [[1853.4, 1.7262, 0.9, 76.55, 1.1], [1853.4, 1.7262, 1.0, 76.55, 1.0]]
r = simulate_delta_structure("fopid", rows, [sc, base], [1, 2], parallel=False)
out["fopid"] = np.nan_to_num(r.theta, nan=-99.0).tolist()
out["saturated"] = bool(np.nanmax(np.abs(r.tau[0])) == 4.0)
r = simulate_delta_structure("adrc", [[1.0, 60.0, 240.0]], base, 3, reference_rate=True)
out["adrc"] = np.nan_to_num(r.tau, nan=-99.0).tolist()
lim0 = make_scenario("robust", waypoints=wp, plant=base.plant.replace(torque_limit=3.0))
r = simulate_delta_structure("adrc", [[1.0, 60.0, 240.0]], lim0, 3, reference_rate=True)
out["adrc_sat"] = np.nan_to_num(r.tau, nan=-99.0).tolist()
out["saturated"] &= bool(np.nanmax(np.abs(r.tau)) == 3.0)
json.dump(out, sys.stdout)
"""


def _pure_run(pure: bool) -> dict:
    import json
    import os
    import subprocess
    import sys

    env = dict(os.environ, PIDGYM_PURE_NUMPY="1" if pure else "0")
    res = subprocess.run(
        [sys.executable, "-c", _PURE_SCRIPT], env=env, capture_output=True, text=True, timeout=600
    )
    assert res.returncode == 0, res.stderr[-4000:]
    return json.loads(res.stdout)


def test_compiled_structure_loop_equals_the_plain_numpy_reference():
    pure, comp = _pure_run(True), _pure_run(False)
    assert not pure["compiled"] and comp["compiled"]
    assert pure["saturated"] and comp["saturated"]  # the anti-windup branch is exercised
    for key in ("fopid", "adrc", "adrc_sat"):
        a, b = np.array(comp[key]), np.array(pure[key])
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12 * np.abs(b).max(), err_msg=key)


def test_achieved_command_inverts_the_computed_torque():
    from pidgym.systems.delta.block_control import achieved_command_s
    from pidgym.systems.delta.computed_torque import ctc_row
    from pidgym.systems.delta.robot import DeltaParams, dynamics_terms_k

    pv = stack_params([DeltaParams.table_i()], 1)
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(-0.2, 0.6, 3)
        v = rng.uniform(-2, 2, 3)
        u = rng.uniform(-300, 300, 3)
        tau = ctc_row(pv, 0, *q, *v, *u)
        M, c, N = dynamics_terms_k(q[None], v[None], pv)
        terms = (M[0, 0, 0], M[0, 0, 1], M[0, 0, 2], M[0, 1, 1], M[0, 1, 2], M[0, 2, 2])
        got = achieved_command_s(*terms, *c[0], *N[0], *tau)
        np.testing.assert_allclose(got, u, rtol=1e-9, atol=1e-9)


def test_adrc_under_torque_saturation_stays_bounded(short_path):
    base = make_scenario("robust", waypoints=short_path)
    sc = make_scenario("robust", waypoints=short_path, plant=base.plant.replace(torque_limit=6.0))
    run = simulate_delta_structure("adrc", [[1.0, 60.0, 240.0]], sc, 0, reference_rate=True)
    assert np.nanmax(np.abs(run.tau)) == 6.0 and not run.diverged.any()
    assert np.all(_rms(run) < 1.0)
