"""Delta robot plant: kinematics and dynamics against independent facts.

Independent checks: FK∘IK round trips, finite-difference Jacobians, eq. 16 coded literally with
numpy.linalg, the Lagrangian energy identity θ̇ᵀCθ̇ = ½θ̇ᵀṀθ̇ and energy conservation of a free
RK4 run, numpy.linalg for the 3x3 helpers, and the pure-numpy reference vs the compiled kernels.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from pidgym.errors import ParameterError, ShapeError, UnreachablePoseError
from pidgym.systems.delta import robot as dp
from pidgym.systems.delta.robot import DeltaParams

P_I = DeltaParams.table_i()
P_V = DeltaParams.table_v()
FAST = settings(max_examples=60, deadline=None)

coord = st.floats(-0.35, 0.35, allow_nan=False)
depth = st.floats(-0.85, -0.45, allow_nan=False)
rate = st.floats(-4.0, 4.0, allow_nan=False)


def _pv(params: DeltaParams, n: int = 1) -> np.ndarray:
    return dp.stack_params(params, n)


def _ik1(P, params=P_I) -> np.ndarray:
    return dp.ik_k(np.array([P], dtype=float), _pv(params))[0]


def _reachable_theta(x: float, y: float, z: float, params=P_I) -> np.ndarray:
    th = _ik1((x, y, z), params)
    assume(np.all(np.isfinite(th)))
    # keep away from leg singularities where the finite-difference checks lose accuracy
    J = dp.jacobian_k(th[None], _pv(params))[0]
    assume(np.linalg.cond(J) < 50.0)
    return th


# ----------------------------------------------------------------------------- parameters


def test_table_values_and_packing():
    assert P_I.d == pytest.approx(0.11)
    assert (P_I.m1, P_I.m1j, P_I.m2, P_I.m3, P_I.m4) == (0.457, 0.05, 0.313, 0.406, 0.1)
    assert (P_V.m1, P_V.m1j, P_V.m2, P_V.m3, P_V.m4) == (0.357, 0.1, 0.353, 0.456, 0.3)
    assert (P_V.R, P_V.r, P_V.L1, P_V.L2, P_V.Im) == (P_I.R, P_I.r, P_I.L1, P_I.L2, P_I.Im)
    v = P_I.as_array()
    assert v.shape == (dp.N_PARAMS,) and v.dtype == np.float64
    assert v[dp.I_R] == 0.155 and v[dp.I_L2] == 0.65 and v[dp.I_M4] == 0.1 and v[dp.I_G] == 9.81
    assert np.isinf(v[dp.I_TAU]) and v[dp.I_LUMP] == 0.0
    lim = DeltaParams(torque_limit=5.0, gravity_lumping="consistent").as_array()
    assert lim[dp.I_TAU] == 5.0 and lim[dp.I_LUMP] == 1.0
    heavy = P_I.with_payload(0.5)
    assert heavy.m4 == 0.5 and P_I.m4 == 0.1 and heavy.L1 == P_I.L1
    assert dp.stack_params([P_I, heavy], 2)[:, dp.I_M4].tolist() == [0.1, 0.5]
    with pytest.raises(ShapeError):
        dp.stack_params([P_I], 2)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"m2": -0.1},
        {"m4": float("nan")},
        {"L1": 0.0},
        {"L2": -0.65},
        {"R": float("inf")},
        {"r": 0.2},  # R <= r
        {"R": 2.0, "r": 0.0},  # d >= L1 + L2: cannot close
        {"torque_limit": 0.0},
        {"torque_limit": float("nan")},
        {"gravity_lumping": "mine"},
        {"g": -9.81},
        {"Im": "big"},
    ],
)
def test_invalid_parameters_raise(kwargs):
    with pytest.raises(ParameterError):
        DeltaParams(**kwargs)


def test_lumping_choice_changes_inertia_not_gravity():
    cons = DeltaParams(gravity_lumping="consistent")
    th = np.array([[0.3, 0.5, 0.7]])
    assert P_I.arm_inertia == pytest.approx(1.8e-4 + 0.09 * (0.457 / 3 + 0.05 + 2 * 0.313 / 3))
    assert P_I.platform_mass_inertial == pytest.approx(0.406 + 0.1 + 0.313 / 3)
    assert cons.platform_mass_inertial == pytest.approx(0.406 + 0.1 + 1.5 * 0.313)
    M_p = dp.mass_matrix_k(th, _pv(P_I))
    M_c = dp.mass_matrix_k(th, _pv(cons))
    assert not np.allclose(M_p, M_c)
    np.testing.assert_allclose(dp.gravity_k(th, _pv(P_I)), dp.gravity_k(th, _pv(cons)), rtol=1e-14)
    J = dp.jacobian_k(th, _pv(cons))[0]
    expect = cons.arm_inertia * np.eye(3) + cons.platform_mass_inertial * J.T @ J
    np.testing.assert_allclose(M_c[0], expect, rtol=1e-13)


# ----------------------------------------------------------------------------- kinematics


def test_ik_check_values_notes_1_3():
    P = np.array([[0, 0, -0.508], [0.1, 0, -0.675], [0.2, 0, -0.75], [0.2, -0.2, -0.75]])
    deg = np.degrees(dp.inverse_kinematics(P, P_I))
    expect = [[0.688] * 3, [18.56, 35.38, 35.38], [24.85, 56.24, 56.24], [31.01, 76.21, 45.59]]
    np.testing.assert_allclose(deg[0], expect[0], atol=5e-4)
    np.testing.assert_allclose(deg[1:], expect[1:], atol=5e-3)


def test_symmetric_pose_equal_angles_and_leg_1_plane():
    th = dp.inverse_kinematics([0.0, 0.0, -0.6], P_I)
    assert np.ptp(th) < 1e-12
    # a move along +x in leg 1's plane: legs 2 and 3 stay mirror images
    th = dp.inverse_kinematics([0.15, 0.0, -0.6], P_I)
    assert th[1] == pytest.approx(th[2], abs=1e-12)


@FAST
@given(coord, coord, depth)
def test_fk_ik_round_trip(x, y, z):
    th = _ik1((x, y, z))
    assume(np.all(np.isfinite(th)))
    P = dp.fk_k(th[None], _pv(P_I))[0]
    np.testing.assert_allclose(P, [x, y, z], atol=1e-11)


angle = st.floats(-0.5, 1.5, allow_nan=False)


@FAST
@given(angle, angle, angle)
def test_ik_fk_round_trip_in_joint_space(t1, t2, t3):
    """FK is defined on the whole box and IK (elbow-out) recovers the same angles."""
    th = np.array([[t1, t2, t3]])
    P = dp.fk_k(th, _pv(P_I))
    assert np.all(np.isfinite(P)) and P[0, 2] < 0.0
    np.testing.assert_allclose(dp.ik_k(P, _pv(P_I)), th, atol=1e-11)


def test_round_trip_grid_batched_and_mostly_reachable():
    g = np.linspace(-0.3, 0.3, 7)
    P = np.array([[x, y, z] for x in g for y in g for z in np.linspace(-0.85, -0.5, 5)])
    th = dp.ik_k(P, _pv(P_I, len(P)))
    ok = np.isfinite(th[:, 0])
    assert ok.mean() > 0.9  # the whole Table III box is inside the workspace
    back = dp.fk_k(th[ok], _pv(P_I, int(ok.sum())))
    np.testing.assert_allclose(back, P[ok], atol=1e-11)
    # batch of one is not squeezed
    assert dp.ik_k(P[:1], _pv(P_I)).shape == (1, 3)
    good = P[ok][:20].reshape(4, 5, 3)
    np.testing.assert_allclose(dp.inverse_kinematics(good, P_I).reshape(-1, 3), th[ok][:20])


def test_ik_nan_rows_for_unreachable_and_above_base():
    P = np.array([[0.0, 0.0, -0.6], [2.0, 0.0, -0.6], [0.0, 0.0, 0.1], [np.nan, 0.0, -0.6]])
    th = dp.ik_k(P, _pv(P_I, 4))
    assert np.all(np.isfinite(th[0]))
    assert np.all(np.isnan(th[1:]))


def test_fk_nan_when_legs_cannot_close():
    short = DeltaParams(L2=0.2)
    P = dp.fk_k(np.array([[0.2, 0.2, 0.2], [1.4, 1.4, 1.4]]), _pv(short, 2))
    assert np.all(np.isnan(P[0])) and np.all(np.isfinite(P[1]))


@FAST
@given(coord, coord, depth)
def test_jacobian_equals_finite_difference_of_fk(x, y, z):
    th = _reachable_theta(x, y, z)
    J = dp.jacobian_k(th[None], _pv(P_I))[0]
    h = 1e-6
    fd = np.empty((3, 3))
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        fd[:, k] = (dp.fk_k((th + e)[None], _pv(P_I)) - dp.fk_k((th - e)[None], _pv(P_I)))[0] / (
            2 * h
        )
    np.testing.assert_allclose(J, fd, atol=1e-7 * max(1.0, np.abs(J).max()))


@FAST
@given(coord, coord, depth, rate, rate, rate)
def test_jdot_qdot_equals_finite_difference(x, y, z, w1, w2, w3):
    th = _reachable_theta(x, y, z)
    w = np.array([w1, w2, w3])
    jdqd = dp.jdot_qdot_k(th[None], w[None], _pv(P_I))[0]
    h = 1e-6
    Jp = dp.jacobian_k((th + h * w)[None], _pv(P_I))[0]
    Jm = dp.jacobian_k((th - h * w)[None], _pv(P_I))[0]
    fd = (Jp - Jm) @ w / (2 * h)
    np.testing.assert_allclose(jdqd, fd, atol=1e-6 * max(1.0, np.abs(fd).max()))


@FAST
@given(coord, coord, depth, rate, rate, rate)
def test_ik_rates_invert_the_jacobian(x, y, z, v1, v2, v3):
    th = _reachable_theta(x, y, z)
    P = np.array([[x, y, z]])
    Xd = np.array([[v1, v2, v3]]) * 0.3
    Xdd = np.array([[v3, v1, v2]])
    theta, qd, qdd = dp.ik_rates_k(P, Xd, Xdd, _pv(P_I))
    J = dp.jacobian_k(theta, _pv(P_I))[0]
    np.testing.assert_allclose(theta[0], th, atol=1e-14)
    np.testing.assert_allclose(J @ qd[0], Xd[0], atol=1e-10)
    jdqd = dp.jdot_qdot_k(theta, qd, _pv(P_I))[0]
    np.testing.assert_allclose(J @ qdd[0] + jdqd, Xdd[0], atol=1e-9)


# ----------------------------------------------------------------------------- dynamics


def _eq16_literal(th: np.ndarray, w: np.ndarray, p: DeltaParams) -> np.ndarray:
    """C(θ,θ̇)θ̇ from eq. 16 as printed (with the notes §7 sign convention), numpy.linalg."""
    mp = p.platform_mass_inertial
    P = dp.fk_k(th[None], _pv(p))[0]
    S = np.empty((3, 3))
    b = np.empty((3, 3))
    bdot = np.empty((3, 3))
    for i, phi in enumerate((0.0, 2 * np.pi / 3, 4 * np.pi / 3)):
        T = np.array([[np.cos(phi), -np.sin(phi), 0], [np.sin(phi), np.cos(phi), 0], [0, 0, 1]])
        c, s = np.cos(th[i]), np.sin(th[i])
        S[i] = P - T @ (np.array([p.d, 0, 0]) + p.L1 * np.array([c, 0, -s]))
        b[i] = T @ (p.L1 * np.array([s, 0, c]))
        bdot[i] = T @ (p.L1 * np.array([c, 0, -s])) * w[i]
    J = -np.linalg.inv(S) @ np.diag([S[i] @ b[i] for i in range(3)])
    Sdot = np.array([J @ w + b[i] * w[i] for i in range(3)])
    Msb = np.diag([Sdot[i] @ b[i] + S[i] @ bdot[i] for i in range(3)])
    C = -J.T * mp @ np.linalg.inv(S) @ (Sdot @ J + Msb)
    return C @ w


@FAST
@given(coord, coord, depth, rate, rate, rate)
def test_mass_matrix_symmetric_positive_definite(x, y, z, w1, w2, w3):
    th = _ik1((x, y, z))
    assume(np.all(np.isfinite(th)))
    for p in (P_I, P_V, DeltaParams(gravity_lumping="consistent")):
        M = dp.mass_matrix_k(th[None], _pv(p))[0]
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-15)
        eig = np.linalg.eigvalsh(M)
        assert eig.min() >= p.arm_inertia * (1 - 1e-12)  # I_bt + m_p JᵀJ >= I_bt
        w = np.array([w1, w2, w3])
        assert w @ M @ w >= 0.0


@FAST
@given(coord, coord, depth, rate, rate, rate)
def test_cheap_coriolis_equals_eq16(x, y, z, w1, w2, w3):
    th = _reachable_theta(x, y, z)
    w = np.array([w1, w2, w3])
    for p in (P_I, P_V):
        cheap = dp.coriolis_k(th[None], w[None], _pv(p))[0]
        np.testing.assert_allclose(cheap, _eq16_literal(th, w, p), rtol=1e-9, atol=1e-12)


@FAST
@given(coord, coord, depth, rate, rate, rate)
def test_energy_identity_qdot_C_qdot_is_half_qdot_Mdot_qdot(x, y, z, w1, w2, w3):
    """d/dt(½θ̇ᵀMθ̇) = θ̇ᵀ(τ - N) for θ̈ = FD(τ) needs θ̇ᵀCθ̇ = ½θ̇ᵀṀθ̇ (Lagrangian structure)."""
    th = _reachable_theta(x, y, z)
    w = np.array([w1, w2, w3])
    h = 1e-6
    Mdot = (
        dp.mass_matrix_k((th + h * w)[None], _pv(P_I))[0]
        - dp.mass_matrix_k((th - h * w)[None], _pv(P_I))[0]
    ) / (2 * h)
    cqd = dp.coriolis_k(th[None], w[None], _pv(P_I))[0]
    assert w @ cqd == pytest.approx(0.5 * w @ Mdot @ w, rel=1e-6, abs=1e-9)
    # and the instantaneous power balance with an arbitrary torque
    tau = np.array([0.7, -1.1, 0.4])
    acc = dp.forward_dynamics_k(th[None], w[None], tau[None], _pv(P_I))[0]
    M = dp.mass_matrix_k(th[None], _pv(P_I))[0]
    N = dp.gravity_k(th[None], _pv(P_I))[0]
    dT = w @ M @ acc + 0.5 * w @ Mdot @ w
    assert dT == pytest.approx(w @ (tau - N), rel=1e-6, abs=1e-9)


def _potential(th: np.ndarray, p: DeltaParams) -> np.ndarray:
    """V with ∂V/∂θ = N of eq. 17: platform m_pg g z and the arms -k_arm Σ sin θ_i."""
    z = dp.fk_k(th, _pv(p, th.shape[0]))[:, 2]
    mpg = p.m3 + p.m4 + 1.5 * p.m2
    karm = p.L1 * (0.5 * p.m1 + p.m1j + 0.5 * p.m2) * p.g
    return mpg * p.g * z - karm * np.sin(th).sum(axis=1)


def test_gravity_is_gradient_of_potential():
    th = dp.inverse_kinematics([[0.05, -0.1, -0.65], [0.2, 0.1, -0.7]], P_I)
    N = dp.gravity_k(th, _pv(P_I, 2))
    h = 1e-6
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        fd = (_potential(th + e, P_I) - _potential(th - e, P_I)) / (2 * h)
        np.testing.assert_allclose(N[:, k], fd, rtol=1e-7)


@pytest.mark.parametrize("g", [0.0, 9.81])
def test_free_motion_conserves_energy_rk4(g):
    p = P_I.replace(g=g)
    pv = _pv(p)
    th = dp.inverse_kinematics([[0.05, 0.02, -0.62]], p)
    w = np.array([[1.5, -2.0, 0.8]])
    zero = np.zeros((1, 3))

    def energy(th, w):
        M = dp.mass_matrix_k(th, pv)[0]
        return 0.5 * w[0] @ M @ w[0] + _potential(th, p)[0]

    def f(th, w):
        return w, dp.forward_dynamics_k(th, w, zero, pv)

    e0 = energy(th, w)
    dt = 2e-4
    for _ in range(500):  # 0.1 s
        k1 = f(th, w)
        k2 = f(th + 0.5 * dt * k1[0], w + 0.5 * dt * k1[1])
        k3 = f(th + 0.5 * dt * k2[0], w + 0.5 * dt * k2[1])
        k4 = f(th + dt * k3[0], w + dt * k3[1])
        th = th + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        w = w + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    assert np.all(np.isfinite(th))
    assert abs(energy(th, w) - e0) < 1e-8 * max(1.0, abs(e0))


def test_forward_dynamics_residual_and_terms():
    th = dp.inverse_kinematics([[0.1, -0.05, -0.7], [0.0, 0.0, -0.508]], P_V)
    w = np.array([[0.5, -1.0, 2.0], [0.0, 0.0, 0.0]])
    tau = np.array([[1.0, 2.0, -0.5], [0.0, 0.0, 0.0]])
    pv = _pv(P_V, 2)
    acc = dp.forward_dynamics_k(th, w, tau, pv)
    M, cqd, N = dp.dynamics_terms_k(th, w, pv)
    np.testing.assert_allclose(np.einsum("bij,bj->bi", M, acc) + cqd + N, tau, atol=1e-12)
    np.testing.assert_allclose(M, dp.mass_matrix_k(th, pv), rtol=1e-15)
    np.testing.assert_allclose(cqd, dp.coriolis_k(th, w, pv), rtol=1e-15)
    np.testing.assert_allclose(N, dp.gravity_k(th, pv), rtol=1e-15)
    assert np.all(cqd[1] == 0.0)
    # gravity pulls the arms down: at rest with zero torque θ̈ > 0 (θ positive downward)
    assert np.all(acc[1] > 0)
    # holding torque = N
    np.testing.assert_allclose(dp.forward_dynamics(th[1], w[1], N[1], P_V), 0.0, atol=1e-12)


def test_torque_limit_and_external_torque():
    lim = P_I.replace(torque_limit=1.0)
    th = dp.inverse_kinematics([[0.1, 0.0, -0.65]], lim)
    w = np.zeros((1, 3))
    big = np.array([[5.0, -5.0, 0.5]])
    pv = _pv(lim)
    np.testing.assert_array_equal(dp.clip_torque_k(big, pv), [[1.0, -1.0, 0.5]])
    a_big = dp.forward_dynamics_k(th, w, big, pv)
    a_clip = dp.forward_dynamics_k(th, w, np.array([[1.0, -1.0, 0.5]]), pv)
    np.testing.assert_allclose(a_big, a_clip, rtol=1e-15)
    ext = np.array([[0.3, 0.0, -0.2]])
    a_ext = dp.forward_dynamics_ext_k(th, w, big, ext, pv)
    a_ref = dp.forward_dynamics_k(th, w, np.array([[1.3, -1.0, 0.3]]), _pv(P_I))
    np.testing.assert_allclose(a_ext, a_ref, rtol=1e-13)


def test_per_row_parameters_in_one_batch():
    th = dp.inverse_kinematics([[0.1, 0.0, -0.65]] * 2, P_I)
    pv = dp.stack_params([P_I, P_I.with_payload(1.0)], 2)
    M = dp.mass_matrix_k(th, pv)
    assert M[1, 0, 0] > M[0, 0, 0]
    np.testing.assert_allclose(M[0], dp.mass_matrix(th[0], P_I), rtol=1e-15)
    np.testing.assert_allclose(M[1], dp.mass_matrix(th[0], P_I.with_payload(1.0)), rtol=1e-15)


def test_inv3_and_solve3_match_numpy():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(20, 3, 3)) + 3 * np.eye(3)
    b = rng.normal(size=(20, 3))
    np.testing.assert_allclose(dp.inv3_k(A), np.linalg.inv(A), rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(
        dp.solve3_k(A, b), np.linalg.solve(A, b[..., None])[..., 0], rtol=1e-11, atol=1e-13
    )
    assert dp.inv3 is dp.inv3_k and dp.solve3 is dp.solve3_k


# ----------------------------------------------------------------------------- wrappers, errors


def test_wrappers_shapes():
    th = dp.inverse_kinematics([0.0, 0.1, -0.6], P_I)
    assert th.shape == (3,)
    assert dp.forward_kinematics(th, P_I).shape == (3,)
    assert dp.jacobian(th, P_I).shape == (3, 3)
    assert dp.mass_matrix(np.tile(th, (2, 4, 1)), P_I).shape == (2, 4, 3, 3)
    assert dp.gravity(th, P_I).shape == (3,)
    assert dp.coriolis_times_velocity(th, [1.0, 0, 0], P_I).shape == (3,)
    assert dp.forward_dynamics(th, [0, 0, 0], [0, 0, 0], P_I).shape == (3,)


def test_unreachable_pose_error_names_the_pose():
    P = [[0.0, 0.0, -0.6], [0.9, 0.0, -0.6], [0.0, 0.0, 0.2]]
    with pytest.raises(UnreachablePoseError, match=r"2 pose\(s\).*#1 \(0\.9, 0, -0\.6\).*#2"):
        dp.inverse_kinematics(P, P_I)
    with pytest.raises(UnreachablePoseError, match="finite"):
        dp.inverse_kinematics([np.nan, 0.0, -0.6], P_I)


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ShapeError, match=r"shape \(2,\)"):
        dp.forward_kinematics([0.1, 0.2], P_I)
    with pytest.raises(ValueError, match="theta must be finite"):
        dp.mass_matrix([0.1, np.inf, 0.2], P_I)
    with pytest.raises(ShapeError):
        dp.forward_dynamics([0, 0, 0], [[0, 0, 0]] * 2, [0, 0, 0], P_I)
    with pytest.raises(TypeError, match="DeltaParams"):
        dp.gravity([0, 0, 0], {"L1": 0.3})
    with pytest.raises(UnreachablePoseError, match="cannot be assembled"):
        dp.forward_kinematics([-1.2, -1.2, -1.2], DeltaParams(L2=0.2))


# ----------------------------------------------------------------------------- pure == compiled

_REFERENCE_SCRIPT = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    from pidgym import jit
    from pidgym.systems.delta import robot as dp
    rng = np.random.default_rng(7)
    P = np.column_stack(
        [rng.uniform(-.25, .25, 8), rng.uniform(-.25, .25, 8), rng.uniform(-.8, -.5, 8)]
    )
    P[0] = [3.0, 0.0, -0.6]  # an unreachable row stays NaN in both
    w = rng.normal(size=(8, 3)); tau = rng.normal(size=(8, 3))
    pv = dp.stack_params([dp.DeltaParams.table_i(), dp.DeltaParams.table_v()] * 4, 8)
    th = dp.ik_k(P, pv)
    th[0] = [0.1, 0.2, 0.3]
    M, c, N = dp.dynamics_terms_k(th, w, pv)
    out = {
        "compiled": jit.is_compiled(),
        "ik": dp.ik_k(P, pv), "fk": dp.fk_k(th, pv), "J": dp.jacobian_k(th, pv),
        "jdqd": dp.jdot_qdot_k(th, w, pv), "M": M, "c": c, "N": N,
        "acc": dp.forward_dynamics_k(th, w, tau, pv),
        "acc_ext": dp.forward_dynamics_ext_k(th, w, tau, 0.5 * tau, pv),
        "rates": np.stack(dp.ik_rates_k(P, w, tau, pv)),
        "inv3": dp.inv3_k(M), "solve3": dp.solve3_k(M, tau),
    }
    json.dump({k: (np.asarray(v).tolist() if k != "compiled" else v) for k, v in out.items()},
              sys.stdout)
    """
)


def _run_reference(pure: bool) -> dict:
    env = dict(os.environ)
    env["PIDGYM_PURE_NUMPY"] = "1" if pure else "0"
    res = subprocess.run(
        [sys.executable, "-c", _REFERENCE_SCRIPT],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def test_pure_numpy_reference_equals_compiled_kernels():
    pure = _run_reference(pure=True)
    comp = _run_reference(pure=False)
    assert pure.pop("compiled") is False and comp.pop("compiled") is True
    assert set(pure) == set(comp)
    for key in pure:
        a = np.array(pure[key], dtype=float)
        b = np.array(comp[key], dtype=float)
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=key)
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12, equal_nan=True, err_msg=key)
