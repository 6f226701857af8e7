"""Exoskeleton plant: the reconstruction's Appendix A, energy, Jacobians, interaction, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pidgym.errors import ParameterError, ShapeError
from pidgym.systems.exo import robot as ex
from pidgym.systems.exo.robot import ExoParams

P = ExoParams()
angles = st.floats(-2.5, 2.5, allow_nan=False)


def test_appendix_a_symbolic():
    sp = pytest.importorskip("sympy")
    m1, m2, L1, L2, Lg1, Lg2, I1, I2, q2 = sp.symbols("m1 m2 L1 L2 Lg1 Lg2 I1 I2 q2", positive=True)
    c2 = sp.cos(q2)
    M = sp.Matrix(
        [
            [
                m1 * Lg1**2 + m2 * (L1**2 + Lg2**2) + 2 * m2 * Lg2 * L1 * c2 + I1 + I2,
                m2 * Lg2**2 + m2 * Lg2 * L1 * c2 + I2,
            ],
            [m2 * Lg2**2 + m2 * Lg2 * L1 * c2 + I2, m2 * Lg2**2 + I2],
        ]
    )
    Hn = (
        4 * I1 * m2 * L2**2
        + 16 * I1 * I2
        + 4 * m2**2 * L1**2 * L2**2
        + 16 * m2 * L1**2 * I2
        + m1 * L1**2 * m2 * L2**2
        + 4 * m1 * L1**2 * I2
        - 4 * m2**2 * L1**2 * L2**2 * c2**2
    )
    H = (
        sp.Matrix(
            [
                [4 * (m2 * L2**2 + 4 * I2), -4 * (4 * I2 + 2 * m2 * L1 * L2 * c2 + m2 * L2**2)],
                [
                    -4 * (4 * I2 + 2 * m2 * L1 * L2 * c2 + m2 * L2**2),
                    4 * (4 * I1 + 4 * m2 * L1**2 + 4 * m2 * L1 * L2 * c2)
                    + 4 * (m2 * L2**2 + m1 * L1**2 + 4 * I2),
                ],
            ]
        )
        / Hn
    )
    Mh = M.subs({Lg1: L1 / 2, Lg2: L2 / 2})
    assert sp.simplify(Mh * H - sp.eye(2)) == sp.zeros(2, 2)
    assert sp.simplify(sp.expand(16 * Mh.det()) - Hn) == 0
    # and the implementation's M is the corrected (11'): numerically equal to the sympy matrix
    vals = {
        m1: P.m1,
        m2: P.m2,
        L1: P.l1,
        L2: P.l2,
        Lg1: P.lg1,
        Lg2: P.lg2,
        I1: P.i1,
        I2: P.i2,
        q2: 0.7,
    }
    ref = np.array(M.subs(vals).evalf(), dtype=float)
    np.testing.assert_allclose(ex.mass_matrix([0.3, 0.7], P), ref, rtol=1e-13)


@settings(max_examples=30, deadline=None)
@given(angles)
def test_paper_inverse_is_inverse_at_midlink(q2):
    m = ex.mass_matrix([0.1, q2], P)
    np.testing.assert_allclose(m @ ex.paper_inverse_mass_matrix(q2, P), np.eye(2), atol=1e-12)


def test_printed_m11_is_not_inverted_by_paper_formula():
    # the printed (11) with m2 (L1^2 + Lg1^2) differs by m2 (L1^2 - L2^2)/4 at Lg = L/2
    m = ex.mass_matrix([0.0, 0.4], P)
    m[0, 0] += P.m2 * (P.lg1**2 - P.lg2**2)
    assert np.abs(m @ ex.paper_inverse_mass_matrix(0.4, P) - np.eye(2)).max() > 1e-3


def _rk4_free(p: ExoParams, q, w, dt, n):
    def f(q, w):
        return w, ex.arm_acceleration(q, w, np.zeros(2), p)

    for _ in range(n):
        k1q, k1w = f(q, w)
        k2q, k2w = f(q + 0.5 * dt * k1q, w + 0.5 * dt * k1w)
        k3q, k3w = f(q + 0.5 * dt * k2q, w + 0.5 * dt * k2w)
        k4q, k4w = f(q + dt * k3q, w + dt * k3w)
        q = q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        w = w + dt / 6 * (k1w + 2 * k2w + 2 * k3w + k4w)
    return q, w


@pytest.mark.parametrize("g", [0.0, 9.81])
def test_energy_conserved_free_undamped_arm(g):
    p = ExoParams(g=g, rotor_damping=0.0, gear_ratio=3.0, lg1=0.12, lg2=0.11)
    q0, w0 = np.array([0.4, 1.1]), np.array([2.0, -3.0])
    e0 = ex.kinetic_energy(q0, w0, p) + ex.potential_energy(q0, p)
    q, w = _rk4_free(p, q0, w0, 1e-3, 3000)
    e1 = ex.kinetic_energy(q, w, p) + ex.potential_energy(q, p)
    assert abs(e1 - e0) / e0 < 1e-8


def test_gravity_is_gradient_of_potential():
    q = np.array([0.7, -0.4])
    h = 1e-6
    grad = [
        (ex.potential_energy(q + h * e, P) - ex.potential_energy(q - h * e, P)) / (2 * h)
        for e in np.eye(2)
    ]
    np.testing.assert_allclose(ex.gravity(q, P), grad, rtol=1e-7)
    np.testing.assert_allclose(ex.gravity([0.0, 0.0], P), 0.0, atol=1e-15)


@settings(max_examples=40, deadline=None)
@given(angles, angles)
def test_jacobian_is_dp_dq(q1, q2):
    q = np.array([q1, q2])
    h = 1e-6
    num = np.stack(
        [
            (ex.forward_kinematics(q + h * e, P) - ex.forward_kinematics(q - h * e, P)) / (2 * h)
            for e in np.eye(2)
        ],
        axis=1,
    )
    np.testing.assert_allclose(ex.jacobian(q, P), num, atol=1e-8)


def test_hanging_arm_points_down():
    np.testing.assert_allclose(
        ex.forward_kinematics([0.0, 0.0], P), [0.0, -(P.l1 + P.l2)], atol=1e-15
    )


@pytest.mark.parametrize("where", ["human", "robot"])
def test_interaction_rate_is_exact_time_derivative(where):
    p = P.replace(jacobian_at=where)

    def qh(t):
        return np.array([0.3 + 0.4 * np.sin(3 * t), 0.8 + 0.2 * t]), np.array(
            [1.2 * np.cos(3 * t), 0.2]
        )

    def qm(t):
        return np.array([0.35 + 0.1 * t**2, 0.7 - 0.3 * t]), np.array([0.2 * t, -0.3])

    t, h = 0.4, 1e-6
    tq = [ex.interaction_torque(qh(s)[0], qm(s)[0], p)[0] for s in (t - h, t + h)]
    num = (tq[1] - tq[0]) / (2 * h)
    _, rate = ex.interaction_torque(qh(t)[0], qm(t)[0], p, qd_h=qh(t)[1], qd_m=qm(t)[1])
    np.testing.assert_allclose(rate, num, rtol=1e-6, atol=1e-6)


@settings(max_examples=30, deadline=None)
@given(angles, st.floats(0.2, 2.8))
def test_interaction_stiffness_symmetric_psd(q1, q2):
    q = np.array([q1, q2])
    h = 1e-6
    k = np.stack(
        [
            (ex.interaction_torque(q + h * e, q, P)[0] - ex.interaction_torque(q - h * e, q, P)[0])
            / (2 * h)
            for e in np.eye(2)
        ],
        axis=1,
    )
    np.testing.assert_allclose(k, k.T, atol=1e-6 * np.abs(k).max())
    j = ex.jacobian(q, P)
    np.testing.assert_allclose(k, P.kf * j.T @ j, rtol=1e-6, atol=1e-6)
    assert np.linalg.eigvalsh(0.5 * (k + k.T)).min() > -1e-6


def test_horizontal_reference_fk_would_be_skew():
    # the finding of reconstruction §1.2: eq. (6)'s horizontal FK with eq. (3)'s J is skew
    q = np.array([0.5, 1.0])

    def p_h(q):
        return np.array(
            [
                P.l1 * np.cos(q[0]) + P.l2 * np.cos(q.sum()),
                P.l1 * np.sin(q[0]) + P.l2 * np.sin(q.sum()),
            ]
        )

    h = 1e-6
    dp = np.stack([(p_h(q + h * e) - p_h(q - h * e)) / (2 * h) for e in np.eye(2)], axis=1)
    k = P.kf * ex.jacobian(q, P).T @ dp
    np.testing.assert_allclose(k + k.T, 0.0, atol=1e-6)


def test_motor_reflection_and_packing():
    p = ExoParams(gear_ratio=50.0, back_emf=True)
    pv = p.as_array()
    assert pv.shape == (ex.PV_SIZE,)
    assert pv[ex.PV_KT] == pytest.approx(50 * 0.0404)
    assert pv[ex.PV_JM] == pytest.approx(2500 * 1.81e-5)
    assert pv[ex.PV_BM] == pytest.approx(2500 * 1.86e-5)
    assert pv[ex.PV_KE] == pytest.approx(50 * 0.0404)
    assert ExoParams().as_array()[ex.PV_KE] == 0.0
    assert math.isinf(ExoParams().as_array()[ex.PV_IMAX])


def test_payload_adds_wrist_load():
    q = np.array([0.6, 0.9])
    pp = ex.with_payload(P, 1.5)
    dg = ex.gravity(q, pp) - ex.gravity(q, P)
    expect = (
        1.5 * P.g * np.array([P.l1 * np.sin(q[0]) + P.l2 * np.sin(q.sum()), P.l2 * np.sin(q.sum())])
    )
    np.testing.assert_allclose(dg, expect, rtol=1e-12)
    assert ex.with_payload(P, 0.0) is P
    with pytest.raises(ParameterError):
        ex.with_payload(P, -1.0)


def test_current_bounds_from_voltage():
    p = ExoParams(voltage_limit=24.0, back_emf=True, current_limit=10.0)
    b = ex.current_bounds_kernel(np.array([[0.0, 3.0]]), np.atleast_2d(p.as_array()))
    assert b[0, 0] == -10.0 and b[0, 2] == 10.0  # at rest the current limit binds (24/0.573 = 42 A)
    emf = p.ke * 3.0
    assert b[0, 1] == pytest.approx(max(-10.0, (-24.0 - emf) / p.r_a))
    assert b[0, 3] == pytest.approx(min(10.0, (24.0 - emf) / p.r_a))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"m1": -1.0},
        {"m2": 0.0},
        {"l1": 0.0},
        {"l2": float("nan")},
        {"kf": -5.0},
        {"lg2": 0.3},
        {"i1": -0.1},
        {"gear_ratio": 0.0},
        {"current_limit": 0.0},
        {"r_a": float("inf")},
    ],
)
def test_unphysical_parameters_raise(kwargs):
    with pytest.raises(ParameterError):
        ExoParams(**kwargs)


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="NaN"):
        ex.gravity([np.nan, 0.0], P)
    with pytest.raises(ShapeError):
        ex.mass_matrix([0.1, 0.2, 0.3], P)
    with pytest.raises(Exception, match="jacobian_at"):
        ExoParams(jacobian_at="elbow")  # type: ignore[arg-type]
    with pytest.raises(Exception, match="unknown"):
        P.replace(mass=3.0)


def test_leaf_kernels_equal_their_python_source():
    rng = np.random.default_rng(1)
    q = rng.uniform(-2, 2, (5, 2))
    w = rng.uniform(-3, 3, (5, 2))
    tau = rng.uniform(-10, 10, (5, 2))
    pv = np.tile(ExoParams(jacobian_at="robot").as_array(), (5, 1))
    for name, args in [
        ("forward_kinematics_kernel", (q, pv)),
        ("jacobian_kernel", (q, w, pv)),
        ("mass_matrix_kernel", (q, pv)),
        ("coriolis_kernel", (q, w, pv)),
        ("gravity_kernel", (q, pv)),
        ("arm_acceleration_kernel", (q, w, tau, pv)),
        ("interaction_kernel", (q, w, q[::-1].copy(), w[::-1].copy(), pv)),
    ]:
        fn = getattr(ex, name)
        if not hasattr(fn, "py_func"):
            pytest.skip("kernels are not compiled in this process")
        np.testing.assert_allclose(fn(*args), fn.py_func(*args), rtol=1e-12, atol=1e-14)
