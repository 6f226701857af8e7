"""Motion laws, Table III chaining and joint references (notes §1.2-1.3 check values)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pidgym.errors import ShapeError, TrajectoryError, UnknownNameError, UnreachablePoseError
from pidgym.systems.delta import robot as dp
from pidgym.systems.delta.motion_laws import (
    MTA_PEAK_ACCEL,
    MTA_PEAK_JERK,
    get_motion_law,
    min_jerk,
    mta,
)
from pidgym.systems.delta.path import (
    JointReference,
    Waypoints,
    cartesian_jerk,
    cartesian_reference,
    joint_reference,
)
from pidgym.systems.delta.robot import DeltaParams

P_I = DeltaParams.table_i()
WP = Waypoints.table_iii()
T_FINE = np.round(np.arange(0.0, 12.0 + 1e-9, 1e-4), 10)

# ----------------------------------------------------------------------------- motion laws

MTA_TABLE = [  # notes §1.2: tau, s, v, a (printed to 6 decimals)
    (1 / 8, 0.017669, 0.388985, 4.888124),
    (1 / 4, 0.104480, 1.0, 4.888124),
    (3 / 8, 0.267669, 1.611015, 4.888124),
    (1 / 2, 0.500000, 2.0, 0.0),
    (3 / 4, 0.895520, 1.0, -4.888124),
    (1.0, 1.0, 0.0, 0.0),
]


@pytest.mark.parametrize(("tau", "s", "v", "a"), MTA_TABLE)
def test_mta_check_values(tau, s, v, a):
    got = mta(np.array([tau]))
    assert got[0][0] == pytest.approx(s, abs=5e-7)
    assert got[1][0] == pytest.approx(v, abs=5e-7)
    assert got[2][0] == pytest.approx(a, abs=5e-7)


def test_mta_constants_and_peaks():
    assert MTA_PEAK_ACCEL == pytest.approx(8 * np.pi / (np.pi + 2))
    assert (
        MTA_PEAK_JERK == pytest.approx(32 * np.pi**2 / (np.pi + 2))
        and round(MTA_PEAK_JERK, 3) == 61.426
    )
    tau = np.linspace(0, 1, 100001)
    s, v, a, j = mta(tau, jerk=True)
    assert s[0] == 0.0 and s[-1] == pytest.approx(1.0, abs=1e-15)
    assert v[0] == 0.0 and v[-1] == pytest.approx(0.0, abs=1e-15) and a[0] == 0.0
    assert v.max() == pytest.approx(2.0, abs=1e-12) and np.all(v >= -1e-15)
    assert np.abs(a).max() == pytest.approx(MTA_PEAK_ACCEL, rel=1e-12)
    assert np.abs(j).max() == pytest.approx(MTA_PEAK_JERK, rel=1e-9)
    # antisymmetry about tau = 1/2
    s2, v2, a2, j2 = mta(1 - tau, jerk=True)
    np.testing.assert_allclose(s + s2, 1.0, atol=1e-14)
    np.testing.assert_allclose(v, v2, atol=1e-13)
    np.testing.assert_allclose(a, -a2, atol=1e-12)
    np.testing.assert_allclose(j, j2, atol=1e-10)
    # velocity is linear on 1/8..3/8 and 5/8..7/8 (constant acceleration)
    mid = (tau > 0.13) & (tau < 0.37)
    np.testing.assert_allclose(a[mid], MTA_PEAK_ACCEL, rtol=1e-14)


@pytest.mark.parametrize("law", [mta, min_jerk])
def test_law_derivatives_match_finite_differences(law):
    tau = np.linspace(0.003, 0.997, 400)
    h = 1e-6
    s, v, a, j = law(tau, jerk=True)
    sp, vp, ap, _ = law(tau + h, jerk=True)
    sm, vm, am, _ = law(tau - h, jerk=True)
    np.testing.assert_allclose((sp - sm) / (2 * h), v, atol=1e-8)
    np.testing.assert_allclose((vp - vm) / (2 * h), a, atol=1e-7)
    np.testing.assert_allclose((ap - am) / (2 * h), j, atol=1e-5)


def test_laws_rest_outside_the_move_and_shapes():
    for law in (mta, min_jerk):
        s, v, a, j = law(np.array([[-0.5, 0.0], [1.0, 1.5]]), jerk=True)
        assert s.shape == (2, 2)
        np.testing.assert_array_equal(s, [[0, 0], [1, 1]])
        np.testing.assert_allclose(v, 0.0, atol=1e-15)
        np.testing.assert_allclose(a, 0.0, atol=1e-12)
        assert j[0, 0] == 0.0 and j[1, 1] == 0.0
        assert len(law(0.3)) == 3
    s, v, a = min_jerk(np.array([0.5]))
    assert (s[0], v[0], a[0]) == pytest.approx((0.5, 1.875, 0.0))
    assert get_motion_law("mta") is mta
    with pytest.raises(UnknownNameError, match="min_jerk"):
        get_motion_law("trapezoid")
    with pytest.raises(TrajectoryError):
        mta([0.1, np.nan])


# ----------------------------------------------------------------------------- waypoints


def test_table_iii_waypoints():
    assert len(WP) == 18
    assert WP.times[0] == 0.0 and WP.times[-1] == 12.0 and WP.times[-2] == 11.2
    np.testing.assert_allclose(np.diff(WP.times)[:-1], 0.7, atol=1e-12)
    np.testing.assert_array_equal(WP.points[0], [0, 0, -0.508])
    np.testing.assert_array_equal(WP.points[14], [0.2, 0.2, -0.75])
    np.testing.assert_array_equal(WP.points[-1], [0.2, -0.2, -0.75])
    assert not WP.points.flags.writeable
    assert np.abs(np.diff(WP.points, axis=0)).max() == pytest.approx(0.4)  # wp 15 -> 16 in x


def test_from_array_and_csv_round_trip(tmp_path):
    arr = np.column_stack([WP.times, WP.points])
    again = Waypoints.from_array(arr)
    np.testing.assert_array_equal(again.points, WP.points)
    f = tmp_path / "wp.csv"
    f.write_text("t, x, y, z\n0,0,0,-0.6\n\n1.5,0.1,0,-0.7\n")
    wp = Waypoints.from_csv(f)
    np.testing.assert_array_equal(wp.times, [0.0, 1.5])
    assert str(f) in wp.source


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("time,x,y,z\n0,0,0,-0.6\n1,0,0,-0.7\n", "header must be exactly 't,x,y,z'"),
        ("t,x,y\n0,0,0\n1,0,0\n", "header"),
        ("t,x,y,z\n0,0,0,-0.6\n1,0,abc,-0.7\n", r"line 3: y='abc' is not a number"),
        ("t,x,y,z\n0,0,0,-0.6\n1,0,nan,-0.7\n", "line 3: y='nan' is not finite"),
        ("t,x,y,z\n0,0,0,-0.6\n1,0,0\n", "line 3: expected 4 cells"),
        ("t,x,y,z\n0,0,0,-0.6\n0,0,0,-0.7\n", "strictly increase"),
        ("t,x,y,z\n1,0,0,-0.6\n0.5,0,0,-0.7\n", "strictly increase"),
        ("t,x,y,z\n0,0,0,-0.6\n", "at least 2 waypoints"),
        ("", "empty file"),
    ],
)
def test_malformed_csv_raises(tmp_path, text, match):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(TrajectoryError, match=match):
        Waypoints.from_csv(f)


def test_bad_waypoint_arrays_raise(tmp_path):
    with pytest.raises(TrajectoryError, match=r"\(n, 4\)"):
        Waypoints.from_array(np.zeros((3, 3)))
    with pytest.raises(TrajectoryError, match="not finite"):
        Waypoints.from_array([[0, 0, 0, -0.6], [1, np.nan, 0, -0.6]])
    with pytest.raises(TrajectoryError, match="at least 2"):
        Waypoints([0.0], [[0, 0, -0.6]])
    with pytest.raises(TrajectoryError, match="cannot read"):
        Waypoints.from_csv(tmp_path / "missing.csv")
    with pytest.raises(TrajectoryError):
        cartesian_reference(WP, [0.0, np.nan])
    with pytest.raises(ShapeError):
        cartesian_reference(WP, np.zeros((2, 2)))


# ----------------------------------------------------------------------------- chaining


def test_chained_path_peaks_notes_1_3():
    X, Xd, Xdd = cartesian_reference(WP, T_FINE)
    jerk = cartesian_jerk(WP, T_FINE)
    np.testing.assert_allclose(np.abs(Xd).max(axis=0), [1.143, 0.571, 0.429], atol=5e-4)
    np.testing.assert_allclose(np.abs(Xdd).max(axis=0), [3.99, 2.00, 1.50], atol=5e-3)
    np.testing.assert_allclose(np.abs(jerk).max(axis=0), [71.6, 35.8, 26.9], atol=5e-2)


def test_chained_path_passes_waypoints_at_rest_and_holds():
    X, Xd, Xdd = cartesian_reference(WP, WP.times)
    np.testing.assert_allclose(X, WP.points, atol=1e-15)
    np.testing.assert_allclose(Xd, 0.0, atol=1e-14)
    np.testing.assert_allclose(Xdd, 0.0, atol=1e-12)
    X, Xd, Xdd = cartesian_reference(WP, [-1.0, 12.5, 100.0])
    np.testing.assert_array_equal(X, [WP.points[0], WP.points[-1], WP.points[-1]])
    assert np.all(Xd == 0) and np.all(Xdd == 0)
    # midpoint of every segment: half way, peak speed 2h/T along the segment
    mids = 0.5 * (WP.times[1:] + WP.times[:-1])
    X, Xd, _ = cartesian_reference(WP, mids)
    np.testing.assert_allclose(X, 0.5 * (WP.points[1:] + WP.points[:-1]), atol=1e-14)
    np.testing.assert_allclose(
        Xd, 2 * np.diff(WP.points, axis=0) / np.diff(WP.times)[:, None], atol=1e-13
    )


def test_min_jerk_law_option():
    X, Xd, Xdd = cartesian_reference(WP, T_FINE, law="min_jerk")
    assert np.abs(Xd).max(axis=0)[0] == pytest.approx(1.875 * 0.4 / 0.7, rel=1e-6)
    ref = joint_reference(WP, T_FINE[::50], P_I, law="min_jerk")
    assert np.all(np.isfinite(ref.theta_ddot))


@settings(max_examples=30, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(0.1, 2.0), st.floats(-0.2, 0.2), st.floats(-0.2, 0.2), st.floats(-0.75, -0.55)
        ),
        min_size=2,
        max_size=6,
    )
)
def test_random_paths_velocity_matches_finite_difference(rows):
    arr = np.array(rows)
    arr[:, 0] = np.cumsum(arr[:, 0])
    wp = Waypoints.from_array(arr)
    t = np.linspace(wp.t_start - 0.1, wp.t_end + 0.1, 257)
    h = 1e-6
    X, Xd, Xdd = cartesian_reference(wp, t)
    Xp, Xdp, _ = cartesian_reference(wp, t + h)
    Xm, Xdm, _ = cartesian_reference(wp, t - h)
    np.testing.assert_allclose((Xp - Xm) / (2 * h), Xd, atol=1e-6)
    np.testing.assert_allclose((Xdp - Xdm) / (2 * h), Xdd, atol=2e-4 * max(1.0, np.abs(Xdd).max()))
    lo = wp.points.min(axis=0) - 1e-12
    hi = wp.points.max(axis=0) + 1e-12
    assert np.all((X >= lo) & (X <= hi))


# ----------------------------------------------------------------------------- joint reference


def test_joint_reference_check_values_notes_1_3():
    ref = joint_reference(WP, np.array([0.0, 0.35, 1.05, 1.4, 12.0]), P_I)
    assert isinstance(ref, JointReference) and len(ref) == 5
    np.testing.assert_allclose(ref.X[1], [0, 0, -0.554], atol=5e-4)
    np.testing.assert_allclose(ref.X[2], [0.1, 0, -0.675], atol=5e-4)
    deg = np.degrees(ref.theta)
    np.testing.assert_allclose(deg[0], [0.688] * 3, atol=5e-4)
    np.testing.assert_allclose(deg[1], [8.95] * 3, atol=5e-3)
    np.testing.assert_allclose(deg[2], [18.56, 35.38, 35.38], atol=5e-3)
    np.testing.assert_allclose(deg[3], [24.85, 56.24, 56.24], atol=5e-3)
    np.testing.assert_allclose(deg[4], [31.01, 76.21, 45.59], atol=5e-3)
    assert np.all(ref.theta_dot[[0, 3, 4]] == pytest.approx(0.0, abs=1e-12))


def test_joint_reference_peaks_notes_1_3():
    ref = joint_reference(WP, T_FINE[::2], P_I)
    assert ref.theta.shape == ref.theta_dot.shape == ref.theta_ddot.shape == (60001, 3)
    assert np.abs(ref.theta_dot).max() == pytest.approx(2.9, abs=0.05)
    assert np.abs(ref.theta_ddot).max() == pytest.approx(11.6, abs=0.05)
    assert np.degrees(ref.theta.min()) == pytest.approx(-2.9, abs=0.05)
    assert np.degrees(ref.theta.max()) == pytest.approx(76.2, abs=0.05)
    np.testing.assert_allclose(
        dp.inverse_kinematics(ref.X[::997], P_I), ref.theta[::997], atol=1e-14
    )


def test_joint_rates_equal_finite_differences_of_theta():
    rng = np.random.default_rng(11)
    k = rng.integers(0, 17, 200)
    t = WP.times[k] + rng.uniform(0.01, 0.99, 200) * np.diff(WP.times)[k]
    h = 1e-6
    ref = joint_reference(WP, t, P_I)
    plus = joint_reference(WP, t + h, P_I)
    minus = joint_reference(WP, t - h, P_I)
    np.testing.assert_allclose((plus.theta - minus.theta) / (2 * h), ref.theta_dot, atol=1e-7)
    np.testing.assert_allclose(
        (plus.theta_dot - minus.theta_dot) / (2 * h), ref.theta_ddot, atol=1e-5
    )


def test_joint_reference_unreachable_path_names_time_and_pose():
    wp = Waypoints.from_array([[0, 0, 0, -0.6], [1, 0.9, 0, -0.6], [2, 0, 0, -0.6]], source="test")
    with pytest.raises(UnreachablePoseError, match=r"leaves the Delta workspace: t=0\.\d+ s at \("):
        joint_reference(wp, np.linspace(0, 2, 201), P_I)
    above = Waypoints.from_array([[0, 0, 0, -0.6], [1, 0, 0, 0.05]])
    with pytest.raises(UnreachablePoseError, match="t="):
        joint_reference(above, np.linspace(0, 1, 11), P_I)
    with pytest.raises(TypeError):
        joint_reference(WP, [0.0], {"L1": 0.3})
