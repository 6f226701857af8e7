"""RK4 step of the Delta plant and the disturbance sines at its stage times.

:func:`_rk4_row`, one allocation-free RK4 step of the rigid-body dynamics of one row (the
scalar row helpers of :mod:`pidgym.systems.delta.dynamics`; the row-block kernel's
:mod:`pidgym.systems.delta.block_rk4` performs the same arithmetic on blocks of rows, and the
step-by-step test drivers call it), and :func:`disturbance_table_k`, the unit disturbance
sines ``sin(ω (t − t0))`` at the RK4 stage times of every sub-step, tabulated once per call
because every row of a batch shares them.
"""

from __future__ import annotations

import math

import numpy as np

from pidgym.jit import kernel
from pidgym.systems.delta.dynamics import _accel_row


@kernel
def _disturbance_sine(t, omega, t_on, t_off, shifted):
    """Unit-amplitude disturbance ``sin(ω (t − t0))`` at time ``t`` (s) inside the window
    ``[t_on, t_off]``, 0 outside; ``t0 = t_on`` when ``shifted`` else 0."""
    if t >= t_on and t <= t_off:
        t0 = t_on if shifted else 0.0
        return math.sin(omega * (t - t0))
    return 0.0


@kernel
def disturbance_table_k(nt, ts, substeps, omega, t_on, t_off, shifted):
    """Unit disturbance sines ``(n_steps, 3, 3)`` at the RK4 stage times of every sub-step.

    Row ``m = k·substeps + s`` is the sub-step ``s`` of control period ``k`` starting at
    ``t = k·ts + s·h`` (``h = ts/substeps``); axis 1 holds the stage times ``t``, ``t + h/2``,
    ``t + h``; axis 2 the joints (frequencies ``omega (3,)`` rad/s). The sines are shared by
    every row of a batch, so they are evaluated once per call; a row multiplies them by its
    amplitudes (N·m).
    """
    n_steps = max(nt - 1, 0) * substeps
    out = np.empty((n_steps, 3, 3))
    h = ts / substeps
    for k in range(nt - 1):
        t = k * ts
        for s in range(substeps):
            tt = t + s * h
            m = k * substeps + s
            for j in range(3):
                out[m, 0, j] = _disturbance_sine(tt, omega[j], t_on, t_off, shifted)
                out[m, 1, j] = _disturbance_sine(tt + 0.5 * h, omega[j], t_on, t_off, shifted)
                out[m, 2, j] = _disturbance_sine(tt + h, omega[j], t_on, t_off, shifted)
    return out


@kernel
def _rk4_row(pv, q0, q1, q2, v0, v1, v2, f0, f1, f2, g0, g1, g2, h0, h1, h2, h):
    """One RK4 step of the rigid-body dynamics of row 0 of ``pv (1, N_PARAMS)``: returns the
    new ``(θ (3), θ̇ (3))``. The net joint torque (N·m) is ``f`` at the start of the step,
    ``g`` at its midpoint and ``h`` at its end (saturated motor torque held, plus the
    disturbance at the stage times). Allocation-free."""
    a10, a11, a12 = _accel_row(pv, 0, q0, q1, q2, v0, v1, v2, f0, f1, f2)
    x20 = v0 + 0.5 * h * a10
    x21 = v1 + 0.5 * h * a11
    x22 = v2 + 0.5 * h * a12
    a20, a21, a22 = _accel_row(
        pv,
        0,
        q0 + 0.5 * h * v0,
        q1 + 0.5 * h * v1,
        q2 + 0.5 * h * v2,
        x20,
        x21,
        x22,
        g0,
        g1,
        g2,
    )
    x30 = v0 + 0.5 * h * a20
    x31 = v1 + 0.5 * h * a21
    x32 = v2 + 0.5 * h * a22
    a30, a31, a32 = _accel_row(
        pv,
        0,
        q0 + 0.5 * h * x20,
        q1 + 0.5 * h * x21,
        q2 + 0.5 * h * x22,
        x30,
        x31,
        x32,
        g0,
        g1,
        g2,
    )
    x40 = v0 + h * a30
    x41 = v1 + h * a31
    x42 = v2 + h * a32
    a40, a41, a42 = _accel_row(
        pv, 0, q0 + h * x30, q1 + h * x31, q2 + h * x32, x40, x41, x42, h0, h1, h2
    )
    c = h / 6.0
    return (
        q0 + c * (v0 + 2.0 * x20 + 2.0 * x30 + x40),
        q1 + c * (v1 + 2.0 * x21 + 2.0 * x31 + x41),
        q2 + c * (v2 + 2.0 * x22 + 2.0 * x32 + x42),
        v0 + c * (a10 + 2.0 * a20 + 2.0 * a30 + a40),
        v1 + c * (a11 + 2.0 * a21 + 2.0 * a31 + a41),
        v2 + c * (a12 + 2.0 * a22 + 2.0 * a32 + a42),
    )
