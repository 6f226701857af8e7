"""One Delta closed loop: the row-block kernel runs every structure and every segment.

Compared with the previous one-row kernels, kept verbatim in ``scripts/delta_row_kernels.py``
(the package no longer has them):

* the PID (``simulate_delta``, the PID's two-state linear law) and the ``pid`` structure equal
  the previous PID kernel bit for bit;
* FOPID, 2-DOF PID and ADRC (set-point and reference-rate forms) equal the previous structure
  kernel bit for bit (θ/τ logs, divergence; the laws' sums are the same, in the same order),
  with saturation (anti-windup, ADRC's realised-command feedback), a one-sample delay and
  noise; the in-kernel metrics equal those computed from the previous logs to 1e-10;
* segment-by-segment episodes with gains changing at every boundary (bumpless integrator) and a
  payload picked up equal the previous segment kernel bit for bit; the same gains in every
  segment give the one-call run.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from pidgym.controllers.pid import PIDGains
from pidgym.controllers.structures import get_structure
from pidgym.errors import ConfigError, ShapeError
from pidgym.sim.linear_law import pack_linear_law
from pidgym.systems.delta.path import Waypoints
from pidgym.systems.delta.robot import stack_params
from pidgym.systems.delta.scenarios import make_scenario
from pidgym.systems.delta.segment import DeltaSegments, move_boundaries, period_boundaries
from pidgym.systems.delta.simulate import (
    simulate_delta,
    simulate_delta_law,
    simulate_delta_structure,
)

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))
import delta_row_kernels as previous  # noqa: E402

PATH = Waypoints.from_array(
    np.array([[0.0, 0.0, 0.0, -0.508], [0.15, 0.05, 0.0, -0.56], [0.3, 0.0, 0.05, -0.52]])
)
KP, KI, KD = 1853.4, 1853.4 / 1073.7, 1853.4 * 0.0413


def _scenario(**over):
    base = make_scenario("robust", waypoints=PATH)
    lim = over.pop("torque_limit", None)
    plant = base.plant if lim is None else base.plant.replace(torque_limit=lim)
    return make_scenario(
        "robust", waypoints=PATH, disturbance_window=(0.05, 0.2), plant=plant, **over
    )


VARIANTS = {
    "plain": {},
    "saturated": {"torque_limit": 4.0},
    "delay_substeps": {"delay_steps": 1, "substeps": 2, "torque_limit": 4.0},
}


def _pid_gains():
    # the paper's gains, a saturating/aggressive set and a Routh-unstable one (diverges)
    kp = np.array([1853.4, 9000.0, 1e4, 900.0])
    ti = np.array([1073.7, 0.5, 0.01, 2.0])
    td = np.array([0.0413, 0.01, 1e-4, 0.05])
    return PIDGains.standard(kp, ti, td)


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_pid_equals_the_previous_row_kernel_bit_for_bit(variant):
    sc = _scenario(**VARIANTS[variant])
    g = _pid_gains()
    seeds = np.arange(4) + 7
    old = previous.simulate_delta_scalar(g, sc, seeds)
    if variant == "plain":
        assert old.diverged[2] and not old.diverged[0]  # a diverging row is covered
    for parallel in (False, True):
        new = simulate_delta(g, sc, seeds, parallel=parallel)
        np.testing.assert_array_equal(new.div_step, old.div_step)
        np.testing.assert_array_equal(new.theta, old.theta)
        np.testing.assert_array_equal(new.tau, old.tau)
    P = np.column_stack([np.asarray(g.kp), np.asarray(g.ti), np.asarray(g.td)])
    st = simulate_delta_structure("pid", P, sc, seeds, tf="eq23")
    np.testing.assert_array_equal(st.theta, old.theta)


STRUCTURES = {
    "fopid": ({}, [[KP, KI, 0.9, KD, 1.1], [KP, KI, 1.2, KD, 0.8]]),
    "pid2dof": ({}, [[KP, KI, KD, 0.7, 0.3], [2 * KP, KI, KD, 1.0, 0.0]]),
    "adrc": ({}, [[1.0, 60.0, 240.0], [0.8, 40.0, 300.0]]),
    "adrc_rate": ({"reference_rate": True}, [[1.0, 60.0, 240.0], [1.2, 80.0, 400.0]]),
}


@pytest.mark.parametrize("variant", sorted(VARIANTS))
@pytest.mark.parametrize("case", sorted(STRUCTURES))
def test_structures_equal_the_previous_structure_kernel(case, variant):
    opts, rows = STRUCTURES[case]
    st = get_structure(case.removesuffix("_rate"), **opts)
    sc = _scenario(**VARIANTS[variant])
    seeds = np.array([3, 4])
    old = previous.simulate_structure_scalar(st, rows, sc, seeds)
    new = simulate_delta_structure(st, rows, sc, seeds, parallel=False)
    np.testing.assert_array_equal(new.div_step, old.div_step)
    np.testing.assert_array_equal(new.theta, old.theta)
    np.testing.assert_array_equal(new.tau, old.tau)
    if "torque_limit" in VARIANTS[variant]:
        assert np.nanmax(np.abs(old.tau)) == 4.0  # the saturation branch is exercised
    lean = simulate_delta_structure(st, rows, sc, seeds, series=False)
    pv = stack_params([sc.plant] * 2, 2)
    for k, v in old.tracking_metrics(pv).items():
        np.testing.assert_allclose(lean.metrics[k], v, rtol=1e-10, err_msg=k)


def test_segments_with_changing_gains_and_payload_equal_the_previous_segment_kernel():
    sc = _scenario(torque_limit=5.0)
    T = len(simulate_delta(_pid_gains(), sc, np.arange(4), series=False).reference)
    bnd = period_boundaries(T, 61)
    seeds = np.arange(4) + 11
    rng = np.random.default_rng(0)
    old = previous.SegmentsScalar([sc] * 4, seeds, bnd)
    new = DeltaSegments([sc] * 4, seeds, bnd)
    base = _pid_gains()
    while not new.done:
        f = np.exp(rng.uniform(-0.2, 0.2, size=(3, 4)))
        g = PIDGains.standard(base.kp * f[0], base.ti * f[1], base.td * f[2])
        pv = stack_params([sc.plant.with_payload(rng.uniform(0, 0.4)) for _ in range(4)], 4)
        old.advance(g, pv)
        new.advance(g, pv)
        np.testing.assert_array_equal(new.integrator_state(), old.state[:, 9:12])
        q, v = new.joint_state()
        alive = new.div_step < 0
        np.testing.assert_array_equal(q[alive], old.state[alive, 0:3])
        np.testing.assert_array_equal(v[alive], old.state[alive, 3:6])
    run = new.run_so_far()
    assert np.array_equal(run.theta, old.theta, equal_nan=True)
    assert np.array_equal(run.tau, old.tau, equal_nan=True)
    assert np.array_equal(run.div_step, old.div_step)


def test_same_gains_in_every_segment_give_the_one_call_run():
    sc = _scenario(delay_steps=1, substeps=2)
    g = _pid_gains()
    seeds = np.arange(4)
    one = simulate_delta(g, sc, seeds)
    T = one.theta.shape[1]
    for bnd in (move_boundaries(sc), np.array([0, 1, 2, T])):
        seg = DeltaSegments([sc] * 4, seeds, bnd)
        while not seg.done:
            seg.advance(g)
        run = seg.run_so_far()
        assert np.array_equal(run.theta, one.theta, equal_nan=True)
        assert np.array_equal(run.tau, one.tau, equal_nan=True)
        assert np.array_equal(run.div_step, one.div_step)


def test_segments_without_series_carry_the_metrics_of_the_logs():
    sc = _scenario(torque_limit=5.0)
    g = _pid_gains()
    seeds = np.arange(4) + 3
    T = len(simulate_delta(g, sc, seeds, series=False).reference)
    bnd = period_boundaries(T, 97)
    logs = DeltaSegments([sc] * 4, seeds, bnd)
    lean = DeltaSegments([sc] * 4, seeds, bnd, series=False)
    pv = stack_params([sc.plant] * 4, 4)
    while not logs.done:
        logs.advance(g)
        lean.advance(g)
        np.testing.assert_array_equal(lean.last_torque()[lean.div_step < 0],
                                      logs.tau[logs.div_step < 0, logs.sample - 1])  # fmt: skip
        ref, run = logs.run_so_far(), lean.run_so_far()
        assert run.theta is None
        ok = run.div_step < 0
        for k, v in ref.tracking_metrics(pv).items():
            np.testing.assert_array_equal(run.metrics[k][ok], v[ok], err_msg=k)


def test_law_interface_checks_its_input():
    sc = _scenario()
    dc = get_structure("adrc").discretize([[1.0, 60.0, 240.0]], 1e-3)
    with pytest.raises(ShapeError, match="3 channels"):
        simulate_delta_law(pack_linear_law(dc), sc)
    slow = get_structure("adrc").discretize([[1.0, 60.0, 240.0]], 2e-3)
    with pytest.raises(ConfigError, match="discretise at the scenarios' period"):
        simulate_delta_law(pack_linear_law(slow, channels=3), sc)
