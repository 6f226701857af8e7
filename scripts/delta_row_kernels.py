"""The previous Delta closed loop: one row at a time, state in scalars (reference only).

The one-row kernels the package ran before every structure and every segment went through the
row-block kernel of :mod:`pidgym.systems.delta.block`, kept verbatim (commit 81a265a) as the
"previous version" that the benchmark and the equivalence tests compare against; the package
does not import this file.

* :func:`simulate_row_k` — the filtered PID (``pidgym.controllers.pid.pid_joint_step_k``),
  noise pre-drawn ``(B, T, 3)``; :func:`simulate_delta_scalar` wraps it;
* :func:`simulate_structure_row_k` — any structure's discrete realisation, one row at a time,
  with :func:`achieved_command_row` for ADRC's observer; :func:`simulate_structure_scalar`;
* :func:`segment_row_k` — the PID loop over samples ``k0 <= k < k1`` with the row's state in
  ``state (B, 18)``; :class:`SegmentsScalar` drives it with the bumpless integrator rule.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from pidgym.controllers.pid import PIDGains, discretize, pid_joint_step_k
from pidgym.jit import kernel, parallel_kernel, prange
from pidgym.systems.delta.batch import as_rows3, check_shared, draw_noise, reference_for
from pidgym.systems.delta.computed_torque import ctc_row
from pidgym.systems.delta.dispatch import _arg
from pidgym.systems.delta.dynamics import _clip_row, _dynamics_row
from pidgym.systems.delta.params import I_TAU
from pidgym.systems.delta.path import JointReference
from pidgym.systems.delta.rk4 import _rk4_row, disturbance_table_k
from pidgym.systems.delta.robot import stack_params
from pidgym.systems.delta.run import DeltaRun
from pidgym.systems.delta.segment import bumpless_integrator

N_SEG_STATE = 18
S_Q, S_V, S_EF, S_I, S_FZ, S_P = 0, 3, 6, 9, 12, 15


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
    plant is evaluated by the scalar row helpers of :mod:`pidgym.systems.delta.dynamics`, so
    the time loop allocates nothing. A diverging row stops at the sample where it diverges (its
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
    """Simulate ``B`` closed loops over ``T`` control samples (one thread).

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


@kernel
def _ctrl_output(ad, bd, bu, cd, dd, x, b, j, e, r, rd, y):
    """``u = Cd x + Dd v`` of joint ``j`` of row ``b`` (states first, then inputs)."""
    nx = x.shape[1]
    u = 0.0
    for i in range(nx):
        if i == 0:
            u = cd[b, j, 0] * x[j, 0]
        else:
            u += cd[b, j, i] * x[j, i]
    u += dd[b, j, 0] * e
    u += dd[b, j, 1] * r
    u += dd[b, j, 2] * rd
    u += dd[b, j, 3] * y
    return u


@kernel
def _ctrl_update(ad, bd, bu, integ, x, tmp, b, j, e, r, rd, y, ucmd, freeze):
    """Advance the states of joint ``j`` of row ``b`` one sample (``tmp (nx,)`` scratch)."""
    nx = x.shape[1]
    for i in range(nx):
        if freeze != 0.0 and integ[b, j, i] != 0.0:
            tmp[i] = x[j, i]
            continue
        acc = ad[b, j, i, 0] * x[j, 0]
        for m in range(1, nx):
            acc += ad[b, j, i, m] * x[j, m]
        acc += bd[b, j, i, 0] * e
        acc += bd[b, j, i, 1] * r
        acc += bd[b, j, i, 2] * rd
        acc += bd[b, j, i, 3] * y
        acc += bu[b, j, i] * ucmd
        tmp[i] = acc
    for i in range(nx):
        x[j, i] = tmp[i]


@kernel
def achieved_command_row(pv_model, m0, m1, m2, v0, v1, v2, s0, s1, s2):
    """The linearised command that the torque ``s`` realises under the CTC model:
    ``a = M̂(θm)^-1 (s − Ĉθ̇ − N̂)`` (rad/s², 3 joints; the inverse of eq. 18), by Cramer's
    rule on the symmetric 3×3 ``M̂``. Used to feed an observer the saturated command."""
    M00, M01, M02, M11, M12, M22, c0, c1, c2, n0, n1, n2 = _dynamics_row(
        pv_model, 0, m0, m1, m2, v0, v1, v2
    )
    r0 = s0 - c0 - n0
    r1 = s1 - c1 - n1
    r2 = s2 - c2 - n2
    k00 = M11 * M22 - M12 * M12
    k01 = M02 * M12 - M01 * M22
    k02 = M01 * M12 - M02 * M11
    k11 = M00 * M22 - M02 * M02
    k12 = M01 * M02 - M00 * M12
    k22 = M00 * M11 - M01 * M01
    det = M00 * k00 + M01 * k01 + M02 * k02
    return (
        (k00 * r0 + k01 * r1 + k02 * r2) / det,
        (k01 * r0 + k11 * r1 + k12 * r2) / det,
        (k02 * r0 + k12 * r1 + k22 * r2) / det,
    )


@kernel
def _ctrl_init(init, x, b, j, e, r, rd, y):
    """``x[j] = init[b, j] @ v`` at the first sample (zero rows keep ``x = 0``)."""
    for i in range(x.shape[1]):
        x[j, i] = init[b, j, i, 0] * e + init[b, j, i, 1] * r + init[b, j, i, 2] * rd
        x[j, i] += init[b, j, i, 3] * y


@kernel
def simulate_structure_row_k(
    b,
    theta0,
    theta_dot0,
    ref_q,
    ref_qd,
    ref_qdd,
    ad,
    bd,
    bu,
    cd,
    dd,
    integ,
    init,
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
    """Row ``b`` of :func:`simulate_structure_k` (the loop of
    :func:`simulate_row_k` with the generic controller)."""
    nt = ref_q.shape[0]
    nx = ad.shape[2]
    pvp = pv_plant[b : b + 1]
    pvm = pv_model[b : b + 1]
    x = np.zeros((3, nx))
    tmp = np.zeros(nx)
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
    fz0 = 0.0
    fz1 = 0.0
    fz2 = 0.0
    p0 = 0.0
    p1 = 0.0
    p2 = 0.0
    for k in range(nt):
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
        m0 = q0 + noise[b, k, 0]
        m1 = q1 + noise[b, k, 1]
        m2 = q2 + noise[b, k, 2]
        r0 = ref_q[k, 0]
        r1 = ref_q[k, 1]
        r2 = ref_q[k, 2]
        e0 = r0 - m0
        e1 = r1 - m1
        e2 = r2 - m2
        rd0 = ref_qd[k, 0]
        rd1 = ref_qd[k, 1]
        rd2 = ref_qd[k, 2]
        if k == 0:
            _ctrl_init(init, x, b, 0, e0, r0, rd0, m0)
            _ctrl_init(init, x, b, 1, e1, r1, rd1, m1)
            _ctrl_init(init, x, b, 2, e2, r2, rd2, m2)
        u0 = ffb * ref_qdd[k, 0] + _ctrl_output(ad, bd, bu, cd, dd, x, b, 0, e0, r0, rd0, m0)
        u1 = ffb * ref_qdd[k, 1] + _ctrl_output(ad, bd, bu, cd, dd, x, b, 1, e1, r1, rd1, m1)
        u2 = ffb * ref_qdd[k, 2] + _ctrl_output(ad, bd, bu, cd, dd, x, b, 2, e2, r2, rd2, m2)
        t0, t1, t2 = ctc_row(pvm, 0, m0, m1, m2, v0, v1, v2, u0, u1, u2)
        # observer input: the command, or (torque saturated, no delay) what the clipped
        # torque realises under the model
        w0 = u0
        w1 = u1
        w2 = u2
        if delay_steps == 0 and (abs(t0) > lim or abs(t1) > lim or abs(t2) > lim):
            w0, w1, w2 = achieved_command_row(
                pvm, m0, m1, m2, v0, v1, v2, _clip_row(t0, lim), _clip_row(t1, lim),
                _clip_row(t2, lim),
            )  # fmt: skip
        _ctrl_update(ad, bd, bu, integ, x, tmp, b, 0, e0, r0, rd0, m0, w0, fz0)
        _ctrl_update(ad, bd, bu, integ, x, tmp, b, 1, e1, r1, rd1, m1, w1, fz1)
        _ctrl_update(ad, bd, bu, integ, x, tmp, b, 2, e2, r2, rd2, m2, w2, fz2)
        if delay_steps > 0:
            if k == 0:
                p0 = t0
                p1 = t1
                p2 = t2
            t0, p0 = p0, t0
            t1, p1 = p1, t1
            t2, p2 = p2, t2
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
def simulate_structure_k(
    theta0, theta_dot0, ref_q, ref_qd, ref_qdd, ad, bd, bu, cd, dd, integ, init,
    pv_plant, pv_model, noise, ff, amp, omega, t_on, t_off, shifted, ts, substeps,
    delay_steps, threshold,
):  # fmt: skip
    """Simulate ``B`` closed loops with generic per-joint controllers (one thread).

    Arguments as :func:`simulate_k`, with the PID coefficients replaced by
    ``ad (B, 3, nx, nx)``, ``bd (B, 3, nx, 4)``, ``bu (B, 3, nx)``, ``cd (B, 3, nx)``,
    ``dd (B, 3, 4)``, ``integ (B, 3, nx)`` (anti-windup mask) and ``init (B, 3, nx, 4)``
    (initial state ``x[0] = init @ v[0]``). Returns
    ``theta_log, tau_log (B, T, 3)`` and ``div_step (B,)``.
    """
    nb = theta0.shape[0]
    nt = ref_q.shape[0]
    theta_log = np.full((nb, nt, 3), np.nan)
    tau_log = np.full((nb, nt, 3), np.nan)
    div_step = np.full(nb, -1, dtype=np.int64)
    dist = disturbance_table_k(nt, ts, substeps, omega, t_on, t_off, shifted)
    for b in range(nb):
        simulate_structure_row_k(
            b, theta0, theta_dot0, ref_q, ref_qd, ref_qdd, ad, bd, bu, cd, dd, integ, init,
            pv_plant, pv_model, noise, ff, amp, dist, ts, substeps, delay_steps, threshold,
            theta_log, tau_log, div_step,
        )  # fmt: skip
    return theta_log, tau_log, div_step


@kernel
def segment_row_k(
    b,
    k0,
    k1,
    state,
    ref_q,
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
    """Advance row ``b`` over the samples ``k0 <= k < k1`` (the loop body of
    :func:`simulate_row_k`), reading and writing ``state[b]``; a row that has diverged
    (``div_step[b] >= 0``) is left alone."""
    if div_step[b] >= 0:
        return
    nt = ref_q.shape[0]
    pvp = pv_plant[b : b + 1]
    pvm = pv_model[b : b + 1]
    cf = coef[b : b + 1]
    st = np.zeros((1, 3, 2))
    for j in range(3):
        st[0, j, 0] = state[b, S_EF + j]
        st[0, j, 1] = state[b, S_I + j]
    lim = pvp[0, I_TAU]
    h = ts / substeps
    a0 = amp[b, 0]
    a1 = amp[b, 1]
    a2 = amp[b, 2]
    ffb = ff[b]
    q0 = state[b, 0]
    q1 = state[b, 1]
    q2 = state[b, 2]
    v0 = state[b, 3]
    v1 = state[b, 4]
    v2 = state[b, 5]
    fz0 = state[b, S_FZ]
    fz1 = state[b, S_FZ + 1]
    fz2 = state[b, S_FZ + 2]
    p0 = state[b, S_P]
    p1 = state[b, S_P + 1]
    p2 = state[b, S_P + 2]
    for k in range(k0, k1):
        if not (
            abs(ref_q[k, 0] - q0) <= threshold
            and abs(ref_q[k, 1] - q1) <= threshold
            and abs(ref_q[k, 2] - q2) <= threshold
            and math.isfinite(v0)
            and math.isfinite(v1)
            and math.isfinite(v2)
        ):
            div_step[b] = k
            break
        m0 = q0 + noise[b, k, 0]
        m1 = q1 + noise[b, k, 1]
        m2 = q2 + noise[b, k, 2]
        e0 = ref_q[k, 0] - m0
        e1 = ref_q[k, 1] - m1
        e2 = ref_q[k, 2] - m2
        u0 = ffb * ref_qdd[k, 0] + pid_joint_step_k(cf, st, 0, 0, e0, fz0)
        u1 = ffb * ref_qdd[k, 1] + pid_joint_step_k(cf, st, 0, 1, e1, fz1)
        u2 = ffb * ref_qdd[k, 2] + pid_joint_step_k(cf, st, 0, 2, e2, fz2)
        t0, t1, t2 = ctc_row(pvm, 0, m0, m1, m2, v0, v1, v2, u0, u1, u2)
        if delay_steps > 0:
            if k == 0:
                p0 = t0
                p1 = t1
                p2 = t2
            t0, p0 = p0, t0
            t1, p1 = p1, t1
            t2, p2 = p2, t2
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
    state[b, 0] = q0
    state[b, 1] = q1
    state[b, 2] = q2
    state[b, 3] = v0
    state[b, 4] = v1
    state[b, 5] = v2
    for j in range(3):
        state[b, S_EF + j] = st[0, j, 0]
        state[b, S_I + j] = st[0, j, 1]
    state[b, S_FZ] = fz0
    state[b, S_FZ + 1] = fz1
    state[b, S_FZ + 2] = fz2
    state[b, S_P] = p0
    state[b, S_P + 1] = p1
    state[b, S_P + 2] = p2


@parallel_kernel
def segment_k(
    k0,
    k1,
    state,
    ref_q,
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
    """Advance every row over the samples ``k0 <= k < k1`` in place (rows over the numba
    threads). ``coef (B, 3, 7)`` and ``pv_plant (B, N_PARAMS)`` are this segment's; the other
    arrays are the episode's (:func:`pidgym.systems.delta.batch.batch_arguments`); ``theta_log``,
    ``tau_log (B, T, 3)`` (pre-filled with NaN) and ``div_step (B,)`` are written."""
    for b in prange(state.shape[0]):
        segment_row_k(
            b,
            k0,
            k1,
            state,
            ref_q,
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


def batch_arguments(
    scenarios: Sequence, B: int, noise_seeds: Sequence[int] | np.ndarray | int
) -> tuple[JointReference, tuple, tuple]:
    """Check that ``B`` scenarios can share one batch and pack the kernel arguments.

    Returns the shared reference and the simulation kernels' arguments before and after the
    controller slot: ``(theta0, theta_dot0, ref_q, ref_qd, ref_qdd)`` and ``(pv_plant,
    pv_model, noise, ff, amp, omega, t_on, t_off, shifted, ts, substeps, delay_steps,
    threshold)`` (see :func:`simulate_k`).

    Raises
    ------
    ConfigError
        When the rows do not share the path or the numerical settings (split the batch).
    """
    check_shared(scenarios)
    first = scenarios[0]
    ref = reference_for(first)
    T = len(ref)
    seeds = np.broadcast_to(np.asarray(noise_seeds, dtype=np.int64), (B,))
    pv_plant = stack_params([sc.plant for sc in scenarios], B)
    pv_model = stack_params([sc.model for sc in scenarios], B)
    noise = draw_noise(np.array([sc.noise_deg for sc in scenarios]), seeds, T)
    ff = np.array([1.0 if sc.feedforward else 0.0 for sc in scenarios])
    amp = np.array([sc.disturbance_amplitude for sc in scenarios], dtype=float)
    omega = np.asarray(first.disturbance_omega, dtype=float)
    t_on, t_off = (float(v) for v in first.disturbance_window)
    theta0 = np.ascontiguousarray(np.broadcast_to(ref.theta[0], (B, 3)))
    theta_dot0 = np.ascontiguousarray(np.broadcast_to(ref.theta_dot[0], (B, 3)))
    head = (
        _arg(theta0),
        _arg(theta_dot0),
        _arg(ref.theta),
        _arg(ref.theta_dot),
        _arg(ref.theta_ddot),
    )
    tail = (
        _arg(pv_plant),
        _arg(pv_model),
        _arg(noise),
        _arg(ff),
        _arg(amp),
        _arg(omega),
        t_on,
        t_off,
        first.disturbance_phase == "shifted",
        float(first.ts),
        int(first.substeps),
        int(first.delay_steps),
        float(first.divergence_threshold_rad),
    )
    return ref, head, tail


def simulate_delta_scalar(gains: PIDGains, scenarios, noise_seeds=0) -> DeltaRun:
    """The previous PID path: :func:`simulate_row_k` row by row, noise pre-drawn."""
    kp = np.asarray(gains.kp)
    B = kp.shape[0] if kp.ndim >= 1 else 1
    scenarios = list(scenarios) if isinstance(scenarios, list | tuple) else [scenarios] * B
    ref, head, tail = batch_arguments(scenarios, B, noise_seeds)
    first = scenarios[0]
    coef = discretize(as_rows3(gains, B), first.ts, first.pid_method).as_array(B, 3)
    theta, tau, div = simulate_k(*head, coef, *tail)
    return DeltaRun(reference=ref, theta=theta, tau=tau, div_step=div)


def _per_joint(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    return np.ascontiguousarray(np.broadcast_to(a[:, None], (a.shape[0], 3) + a.shape[1:]))


def simulate_structure_scalar(structure: Any, P: Any, scenarios, noise_seeds=0) -> DeltaRun:
    """The previous structure path: :func:`simulate_structure_k` (one thread)."""
    P = structure.check(P)
    B = P.shape[0]
    scenarios = list(scenarios) if isinstance(scenarios, list | tuple) else [scenarios] * B
    ref, head, tail = batch_arguments(scenarios, B, noise_seeds)
    dc = structure.discretize(P, float(scenarios[0].ts))
    ctrl = tuple(
        _per_joint(a) for a in (dc.ad, dc.bd, dc.bu, dc.cd, dc.dd, dc.integrator, dc.init_matrix)
    )
    theta, tau, div = simulate_structure_k(*(head + ctrl + tail))
    return DeltaRun(reference=ref, theta=theta, tau=tau, div_step=div)


class SegmentsScalar:
    """The previous segment stepping (:func:`segment_k`), PID gains per segment, bumpless."""

    def __init__(self, scenarios: Sequence, noise_seeds, boundaries) -> None:
        B = len(scenarios)
        ref, head, tail = batch_arguments(list(scenarios), B, noise_seeds)
        T = len(ref)
        self.reference, self.boundaries, self.n_rows = ref, np.asarray(boundaries), B
        theta0, theta_dot0, ref_q, _ref_qd, ref_qdd = head
        (pv_plant, pv_model, noise, ff, amp, omega, t_on, t_off, shifted, ts, sub, delay, thr) = (
            tail
        )
        self.pv_plant = pv_plant
        self._fixed = (ref_q, ref_qdd)
        self._mid = (pv_model, noise, ff, amp)
        self._num = (ts, sub, delay, thr)
        self._dist = disturbance_table_k(T, ts, sub, omega, t_on, t_off, shifted)
        self.state = np.zeros((B, N_SEG_STATE))
        self.state[:, S_Q : S_Q + 3] = theta0
        self.state[:, S_V : S_V + 3] = theta_dot0
        self.theta = np.full((B, T, 3), np.nan)
        self.tau = np.full((B, T, 3), np.nan)
        self.div_step = np.full(B, -1, dtype=np.int64)
        self.segment = 0
        self._ki = None
        self.method = scenarios[0].pid_method

    def advance(self, gains: PIDGains, pv_plant=None) -> None:
        B = self.n_rows
        g = as_rows3(gains, B)
        ki = np.asarray(g.ki, dtype=float)
        if self._ki is not None:
            self.state[:, S_I : S_I + 3] = bumpless_integrator(
                self.state[:, S_I : S_I + 3], self._ki, ki
            )
        self._ki = ki
        coef = discretize(g, self._num[0], self.method).as_array(B, 3)
        pv = self.pv_plant if pv_plant is None else np.ascontiguousarray(pv_plant, dtype=float)
        k0, k1 = int(self.boundaries[self.segment]), int(self.boundaries[self.segment + 1])
        segment_k(k0, k1, self.state, *self._fixed, coef, pv, *self._mid, self._dist,
                  *self._num, self.theta, self.tau, self.div_step)  # fmt: skip
        self.segment += 1
