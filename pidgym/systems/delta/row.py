"""The one-row Delta closed-loop kernels (the issue-5 path): one row's state in scalars.

:func:`simulate_row_k` runs one row through all samples (the loop of paper eqs. 18-22 stated
in :mod:`pidgym.systems.delta.simulate`), calling the scalar row helpers of :mod:`pidgym.systems.delta.dynamics`,
:func:`pidgym.controllers.pid.pid_joint_step_k` and the RK4 step of
:mod:`pidgym.systems.delta.rk4`; nothing is allocated inside the time loop. :func:`simulate_k` is a
thin loop over the rows, :func:`simulate_parallel_k` the same loop spread over the numba
threads (``prange``); both give identical results. They back
:func:`pidgym.systems.delta.simulate.simulate_delta_scalar`; :func:`pidgym.systems.delta.simulate.simulate_delta` runs the
row-block kernel of :mod:`pidgym.systems.delta.block` instead.
"""

from __future__ import annotations

import math

import numpy as np

from pidgym.controllers.pid import pid_joint_step_k
from pidgym.jit import kernel, parallel_kernel, prange
from pidgym.systems.delta.computed_torque import ctc_row
from pidgym.systems.delta.dynamics import _clip_row
from pidgym.systems.delta.params import I_TAU
from pidgym.systems.delta.rk4 import _rk4_row, disturbance_table_k


@kernel
def simulate_row_k(
    b,
    theta0,
    theta_dot0,
    ref_q,
    ref_qd,
    ref_qdd,
    coef,
    pv_plant,
    pv_model,
    noise,
    ff,
    amp,
    dist,
    ts,
    substeps,
    delay_steps,
    threshold,
    theta_log,
    tau_log,
    div_step,
):
    """Simulate row ``b`` of a batch over all ``T`` samples, writing ``theta_log[b]``,
    ``tau_log[b]`` (pre-filled with NaN) and ``div_step[b]``.

    Arguments are those of :func:`simulate_k` with the disturbance replaced by its sines
    ``dist`` (:func:`disturbance_table_k`). The row's state is held in scalars and the
    plant is evaluated by the scalar row helpers of :mod:`pidgym.systems.delta.dynamics`, so the time
    loop allocates nothing. A diverging row stops at the sample where it diverges (its
    remaining log entries stay NaN).
    """
    nt = ref_q.shape[0]
    pvp = pv_plant[b : b + 1]
    pvm = pv_model[b : b + 1]
    cf = coef[b : b + 1]
    st = np.zeros((1, 3, 2))  # PID state [e_f, I] per joint
    lim = pvp[0, I_TAU]
    h = ts / substeps
    a0 = amp[b, 0]
    a1 = amp[b, 1]
    a2 = amp[b, 2]
    ffb = ff[b]
    q0 = theta0[b, 0]
    q1 = theta0[b, 1]
    q2 = theta0[b, 2]
    v0 = theta_dot0[b, 0]
    v1 = theta_dot0[b, 1]
    v2 = theta_dot0[b, 2]
    fz0 = 0.0  # anti-windup flags of the previous sample
    fz1 = 0.0
    fz2 = 0.0
    p0 = 0.0  # torque computed at the previous sample (delay_steps = 1)
    p1 = 0.0
    p2 = 0.0
    for k in range(nt):
        # divergence check at the sample
        if not (
            abs(ref_q[k, 0] - q0) <= threshold
            and abs(ref_q[k, 1] - q1) <= threshold
            and abs(ref_q[k, 2] - q2) <= threshold
            and math.isfinite(v0)
            and math.isfinite(v1)
            and math.isfinite(v2)
        ):
            div_step[b] = k
            return
        # measurement, PID (eq. 22), CTC input (eq. 21) and computed torque (eq. 18)
        m0 = q0 + noise[b, k, 0]
        m1 = q1 + noise[b, k, 1]
        m2 = q2 + noise[b, k, 2]
        e0 = ref_q[k, 0] - m0
        e1 = ref_q[k, 1] - m1
        e2 = ref_q[k, 2] - m2
        u0 = ffb * ref_qdd[k, 0] + pid_joint_step_k(cf, st, 0, 0, e0, fz0)
        u1 = ffb * ref_qdd[k, 1] + pid_joint_step_k(cf, st, 0, 1, e1, fz1)
        u2 = ffb * ref_qdd[k, 2] + pid_joint_step_k(cf, st, 0, 2, e2, fz2)
        t0, t1, t2 = ctc_row(pvm, 0, m0, m1, m2, v0, v1, v2, u0, u1, u2)  # eq. 18
        if delay_steps > 0:
            if k == 0:
                p0 = t0
                p1 = t1
                p2 = t2
            t0, p0 = p0, t0
            t1, p1 = p1, t1
            t2, p2 = p2, t2
        # anti-windup flags for the next sample (clamping), logs
        fz0 = 1.0 if (abs(t0) >= lim and t0 * e0 > 0.0) else 0.0
        fz1 = 1.0 if (abs(t1) >= lim and t1 * e1 > 0.0) else 0.0
        fz2 = 1.0 if (abs(t2) >= lim and t2 * e2 > 0.0) else 0.0
        s0 = _clip_row(t0, lim)
        s1 = _clip_row(t1, lim)
        s2 = _clip_row(t2, lim)
        theta_log[b, k, 0] = q0
        theta_log[b, k, 1] = q1
        theta_log[b, k, 2] = q2
        tau_log[b, k, 0] = s0
        tau_log[b, k, 1] = s1
        tau_log[b, k, 2] = s2
        if k == nt - 1:
            break
        for s in range(substeps):
            d = dist[k * substeps + s]
            q0, q1, q2, v0, v1, v2 = _rk4_row(
                pvp, q0, q1, q2, v0, v1, v2,
                s0 + a0 * d[0, 0], s1 + a1 * d[0, 1], s2 + a2 * d[0, 2],
                s0 + a0 * d[1, 0], s1 + a1 * d[1, 1], s2 + a2 * d[1, 2],
                s0 + a0 * d[2, 0], s1 + a1 * d[2, 1], s2 + a2 * d[2, 2],
                h,
            )  # fmt: skip


@kernel
def simulate_k(
    theta0,
    theta_dot0,
    ref_q,
    ref_qd,
    ref_qdd,
    coef,
    pv_plant,
    pv_model,
    noise,
    ff,
    amp,
    omega,
    t_on,
    t_off,
    shifted,
    ts,
    substeps,
    delay_steps,
    threshold,
):
    """Simulate ``B`` closed loops over ``T`` control samples (see :mod:`pidgym.systems.delta.simulate`).

    A thin loop over the rows calling :func:`simulate_row_k` (one thread). See
    :func:`simulate_parallel_k` for the multi-threaded twin (same arguments, same results).

    Parameters
    ----------
    theta0, theta_dot0 : (B, 3)
        Initial joint angles (rad) and rates (rad/s).
    ref_q, ref_qd, ref_qdd : (T, 3)
        Joint reference at the control samples (rad, rad/s, rad/s²), shared by all rows
        (``ref_qd`` is not needed by the loop any more; kept so the signature is stable).
    coef : (B, 3, 7)
        Discrete PID coefficients (:meth:`DiscretePIDCoefficients.as_array`).
    pv_plant, pv_model : (B, N_PARAMS)
        Packed plant parameters and the CTC model's parameters.
    noise : (B, T, 3)
        Measurement noise added to θ at each sample (rad).
    ff : (B,)
        1.0 to feed θ̈d forward (eq. 21), 0.0 for none.
    amp : (B, 3); omega : (3,)
        Disturbance amplitudes (N·m) and frequencies (rad/s).
    t_on, t_off : float
        Disturbance window (s). ``shifted``: 1 for ``sin(w (t − t_on))``, 0 for ``sin(w t)``.
    ts : float
        Control period (s). ``substeps``: RK4 steps per period. ``delay_steps``: 0 or 1.
    threshold : float
        Divergence threshold on ``|θd − θ|`` (rad).

    Returns
    -------
    theta_log, tau_log : (B, T, 3)
        Joint angle at each sample (rad) and the torque applied from it (N·m, after
        saturation); NaN after divergence.
    div_step : (B,) int64
        Sample at which the row diverged, −1 if it did not.
    """
    nb = theta0.shape[0]
    nt = ref_q.shape[0]
    theta_log = np.full((nb, nt, 3), np.nan)
    tau_log = np.full((nb, nt, 3), np.nan)
    div_step = np.full(nb, -1, dtype=np.int64)
    dist = disturbance_table_k(nt, ts, substeps, omega, t_on, t_off, shifted)
    for b in range(nb):
        simulate_row_k(
            b,
            theta0,
            theta_dot0,
            ref_q,
            ref_qd,
            ref_qdd,
            coef,
            pv_plant,
            pv_model,
            noise,
            ff,
            amp,
            dist,
            ts,
            substeps,
            delay_steps,
            threshold,
            theta_log,
            tau_log,
            div_step,
        )
    return theta_log, tau_log, div_step


@parallel_kernel
def simulate_parallel_k(
    theta0,
    theta_dot0,
    ref_q,
    ref_qd,
    ref_qdd,
    coef,
    pv_plant,
    pv_model,
    noise,
    ff,
    amp,
    omega,
    t_on,
    t_off,
    shifted,
    ts,
    substeps,
    delay_steps,
    threshold,
):
    """:func:`simulate_k` with the rows spread over the numba threads (``prange``).

    Rows are independent, so the result is identical to :func:`simulate_k`'s.
    """
    nb = theta0.shape[0]
    nt = ref_q.shape[0]
    theta_log = np.empty((nb, nt, 3))
    tau_log = np.empty((nb, nt, 3))
    div_step = np.empty(nb, dtype=np.int64)
    dist = disturbance_table_k(nt, ts, substeps, omega, t_on, t_off, shifted)
    for b in prange(nb):
        div_step[b] = -1
        for k in range(nt):
            for j in range(3):
                theta_log[b, k, j] = np.nan
                tau_log[b, k, j] = np.nan
        simulate_row_k(
            b,
            theta0,
            theta_dot0,
            ref_q,
            ref_qd,
            ref_qdd,
            coef,
            pv_plant,
            pv_model,
            noise,
            ff,
            amp,
            dist,
            ts,
            substeps,
            delay_steps,
            threshold,
            theta_log,
            tau_log,
            div_step,
        )
    return theta_log, tau_log, div_step
