"""Computed torque linearises the Delta robot exactly when the model is exact (eq. 20)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pidgym.systems.delta.computed_torque import computed_torque
from pidgym.systems.delta.robot import DeltaParams, forward_dynamics


@settings(max_examples=30, deadline=None)
@given(
    theta=st.lists(st.floats(-0.3, 1.2), min_size=3, max_size=3),
    qd=st.lists(st.floats(-3, 3), min_size=3, max_size=3),
    u=st.lists(st.floats(-20, 20), min_size=3, max_size=3),
)
def test_exact_model_gives_a_double_integrator(theta, qd, u):
    p = DeltaParams.table_i()
    tau = computed_torque(theta, qd, u, p)
    np.testing.assert_allclose(forward_dynamics(theta, qd, tau, p), u, atol=1e-9, rtol=1e-9)


def test_model_mismatch_breaks_the_linearisation():
    theta, qd, u = np.array([0.3, 0.5, 0.4]), np.zeros(3), np.array([1.0, -2.0, 0.5])
    tau = computed_torque(theta, qd, u, DeltaParams.table_i())
    qdd = forward_dynamics(theta, qd, tau, DeltaParams.table_v())
    assert np.max(np.abs(qdd - u)) > 0.1
