"""Segment-wise stepping of the compiled closed loops (issue 15): same gains in every
segment == the one-shot kernels bit for bit; the bumpless rule; payload changes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pidgym.controllers.pid import PIDGains, discretize, pid_joint_output_k
from pidgym.systems.delta.path import Waypoints
from pidgym.systems.delta.robot import stack_params
from pidgym.systems.delta.scenarios import PickPlace, draw_pick_place, make_scenario
from pidgym.systems.delta.segment import (
    DeltaSegments,
    bumpless_integrator,
    move_boundaries,
    period_boundaries,
)
from pidgym.systems.delta.simulate import simulate_delta
from pidgym.systems.exo.human import MinimumJerkMotion, SmoothStepMotion
from pidgym.systems.exo.pid import ExoPIDConfig
from pidgym.systems.exo.scenarios import get_preset
from pidgym.systems.exo.segment import ExoSegments
from pidgym.systems.exo.simulate import simulate_exo

PATH = Waypoints.from_array(
    [[0.0, 0.0, 0.0, -0.508], [0.4, 0.1, 0.0, -0.60], [0.8, 0.0, 0.1, -0.55], [1.2, 0, 0, -0.52]]
)


def _gains(n):
    kp = np.array([2500.0, 900.0, 9000.0])[:n]
    return PIDGains.standard(kp, np.array([0.5, 2.0, 0.01])[:n], np.array([0.02, 0.05, 0.8])[:n])


@pytest.mark.parametrize("delay", [0, 1])
def test_delta_segments_equal_one_shot_bitwise(delay):
    sc = make_scenario("robust", waypoints=PATH, delay_steps=delay, substeps=2)
    g = _gains(3)
    seeds = np.array([4, 5, 6])
    one = simulate_delta(g, [sc] * 3, seeds)
    assert one.diverged.any() and not one.diverged.all()  # a diverging row is covered
    T = one.theta.shape[1]
    for bnd in (move_boundaries(sc), period_boundaries(T, 97), np.array([0, 1, 2, T])):
        seg = DeltaSegments([sc] * 3, seeds, bnd)
        while not seg.done:
            seg.advance(g)
        run = seg.run_so_far()
        assert np.array_equal(run.theta, one.theta, equal_nan=True)
        assert np.array_equal(run.tau, one.tau, equal_nan=True)
        assert np.array_equal(run.div_step, one.div_step)


def test_move_boundaries_are_the_waypoint_samples():
    sc = make_scenario("nominal", waypoints=PATH)
    assert move_boundaries(sc).tolist() == [0, 400, 800, 1201]  # 1 ms samples, last included


def test_bumpless_rule_keeps_the_integral_term():
    # independent check through the discrete controller's own output: with e = e_f = 0 the
    # output is Cd[1]·I = Ki·I, which must not jump when Ki changes
    old = PIDGains.standard(np.array([[400.0]]), np.array([[0.5]]), np.array([[0.01]]))
    new = PIDGains.standard(np.array([[900.0]]), np.array([[0.2]]), np.array([[0.03]]))
    st = np.array([[[0.0, 0.37]]])
    u_old = pid_joint_output_k(discretize(old).as_array(1, 1), st, 0, 0, 0.0)
    st2 = st.copy()
    st2[0, 0, 1] = bumpless_integrator(st[0, 0, 1], old.ki[0, 0], new.ki[0, 0])
    u_new = pid_joint_output_k(discretize(new).as_array(1, 1), st2, 0, 0, 0.0)
    assert u_new == pytest.approx(u_old, rel=1e-12)
    assert u_old == pytest.approx(400.0 / 0.5 * 0.37)
    assert bumpless_integrator(0.37, 0.0, 2.0) == 0.37


def test_pick_place_changes_the_trajectory_only_after_the_pick():
    sc = make_scenario("nominal", waypoints=PATH)
    bnd = move_boundaries(sc)
    pp = PickPlace(picks=((1, 3, 0.5),))
    assert pp.carried(3).tolist() == [0.0, 0.5, 0.5]
    g = _gains(1)
    plain = DeltaSegments([sc], [0], bnd)
    picked = DeltaSegments([sc], [0], bnd)
    for kg in pp.carried(3):
        plain.advance(g)
        picked.advance(g, stack_params([sc.plant.with_payload(sc.plant.m4 + kg)], 1))
    a, b = plain.run_so_far().theta, picked.run_so_far().theta
    k = int(bnd[1])
    assert np.array_equal(a[:, : k + 1], b[:, : k + 1])  # the pick acts from the next sample
    assert np.abs(a[:, k + 2 :] - b[:, k + 2 :]).max() > 1e-7


def test_draw_pick_place_is_ordered_and_seeded():
    for seed in range(20):
        pp = draw_pick_place(np.random.default_rng(seed), 17, (0.1, 0.6), 4)
        flat = [w for p in pp.picks for w in p[:2]]
        assert flat == sorted(flat) and len(set(flat)) == len(flat)
        assert all(0.1 <= p[2] <= 0.6 for p in pp.picks)
        assert pp == draw_pick_place(np.random.default_rng(seed), 17, (0.1, 0.6), 4)
    with pytest.raises(ValueError, match="pick < place"):
        PickPlace(picks=((3, 2, 0.1),))


@pytest.mark.parametrize("digital", [False, True])
def test_exo_segments_equal_one_shot_bitwise(digital):
    pre = get_preset("default")
    ctrl = replace(pre.controller, control_period=1e-3) if digital else pre.controller
    assert isinstance(ctrl, ExoPIDConfig)
    gains = np.array([[2.0, 1.0, 0.05, 3.0, 0.5, 0.1], [40.0, 8.0, 4.0, 60.0, 9.0, 4.5]])
    motion = SmoothStepMotion((0.3, 0.8), (0.5, 0.5), 0.3)
    kw = dict(t_end=0.5, dt=pre.dt, record_dt=pre.record_dt)
    one = simulate_exo(gains, pre.params, ctrl, motion, **kw)
    n = int(round(0.5 / pre.dt)) + 1
    for bnd in ([0, 1000, 2500, n], [0, 1, 3, 7, n]):
        seg = ExoSegments([pre.params] * 2, [ctrl] * 2, [motion] * 2, bnd, **kw)
        while not seg.done:
            seg.advance(gains)
        res = seg.result()
        for f in ("q_m", "q_h", "current", "sum_sq", "max_abs", "peak_current", "n_samples"):
            assert np.array_equal(getattr(res, f), getattr(one, f), equal_nan=True), f
        assert np.array_equal(res.diverged, one.diverged)


def test_exo_load_change_acts_from_its_segment_on():
    from pidgym.systems.exo.robot import with_payload

    pre = get_preset("default")
    motion = MinimumJerkMotion([[0.3, 0.8], [0.8, 1.2], [0.5, 0.9]], [0.2, 0.2], [0.0, 0.05])
    kw = dict(t_end=0.5, dt=pre.dt, record_dt=pre.dt)
    g = np.array([[5.0, 2.0, 0.1, 5.0, 2.0, 0.1]])
    bnd = [0, 2500, 5001]
    a = ExoSegments([pre.params], [pre.controller], [motion], bnd, **kw)
    b = ExoSegments([pre.params], [pre.controller], [motion], bnd, **kw)
    a.advance(g), b.advance(g)
    a.advance(g), b.advance(g, [with_payload(pre.params, 2.0)])
    qa, qb = a.result().q_m, b.result().q_m
    assert np.array_equal(qa[:, :2501], qb[:, :2501])
    assert np.abs(qa[:, 2502:] - qb[:, 2502:]).max() > 1e-6
