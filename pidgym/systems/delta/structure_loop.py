"""The compiled Delta CTC loop with any controller structure (a generic discrete linear law).

Same loop, plant, noise, disturbance, saturation, delay and divergence handling as
:func:`pidgym.systems.delta.simulate.simulate_delta` (whose PID path is untouched); only step 2 differs: the
outer-loop command of joint ``j`` comes from a per-joint discrete linear controller
(:class:`pidgym.controllers.structure_base.DiscreteController`) with ``nx`` states::

    v      = [e, r, ṙ, y]  = [θd_k − θm, θd_k, θ̇d_k, θm]        (rad, rad, rad/s, rad)
    u      = Cd x + Dd v                                           (rad/s²)
    u_cmd  = ff·θ̈d_k + u                                           (to the computed torque)
    x[k+1] = Ad x + Bd v + Bu u_cmd

**Controller state.** The row keeps ``x (3, nx)`` (one column block per joint) from sample
to sample, nothing else; it starts at ``x[0] = init @ v[0]`` (zero for the PID family, the
first measurement in ADRC's ``z1``). For ``pid``/``fopid`` ``x[1]`` is the integrator
``I``, for ``pid2dof`` ``x[2]``; ADRC's ``x = [z1, z2, z3]`` is its ESO.

**Anti-windup** (conditional integration, as the PID path): the states flagged by the
controller's ``integrator`` mask are held at sample ``k`` when joint ``j``'s torque was
saturated at ``k − 1`` in the direction of its error. ADRC has no flagged state; its ESO
is fed ``u_cmd``, and while a torque saturates (``delay_steps = 0``) the command the clipped
torques actually realise under the CTC model, ``M̂⁻¹(sat(τ) − Ĉθ̇ − N̂)``
(:func:`achieved_command_row`), so the observer is not wound up by a command the motors
cannot deliver. (With ``delay_steps = 1`` it sees ``u_cmd``.)

The sums are evaluated state by state, then input by input, so that the two-state PID
realisation (:func:`pidgym.controllers.fopid.pid_discrete_controller`) reproduces the PID
kernel's arithmetic: a ``pid`` structure (or a FOPID with ``λ = μ = 1``) gives the same
episode as :func:`~pidgym.systems.delta.simulate.simulate_delta`, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from pidgym.jit import kernel, parallel_kernel, prange
from pidgym.systems.delta.computed_torque import ctc_row
from pidgym.systems.delta.dynamics import _clip_row, _dynamics_row
from pidgym.systems.delta.params import I_TAU
from pidgym.systems.delta.rk4 import _rk4_row, disturbance_table_k

__all__ = [
    "achieved_command_row",
    "simulate_delta_structure",
    "simulate_structure_k",
    "simulate_structure_parallel_k",
]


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
    :func:`pidgym.systems.delta.row.simulate_row_k` with the generic controller)."""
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

    Arguments as :func:`pidgym.systems.delta.row.simulate_k`, with the PID coefficients replaced by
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


@parallel_kernel
def simulate_structure_parallel_k(
    theta0, theta_dot0, ref_q, ref_qd, ref_qdd, ad, bd, bu, cd, dd, integ, init,
    pv_plant, pv_model, noise, ff, amp, omega, t_on, t_off, shifted, ts, substeps,
    delay_steps, threshold,
):  # fmt: skip
    """:func:`simulate_structure_k` with the rows spread over the numba threads."""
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
        simulate_structure_row_k(
            b, theta0, theta_dot0, ref_q, ref_qd, ref_qdd, ad, bd, bu, cd, dd, integ, init,
            pv_plant, pv_model, noise, ff, amp, dist, ts, substeps, delay_steps, threshold,
            theta_log, tau_log, div_step,
        )  # fmt: skip
    return theta_log, tau_log, div_step


def _per_joint(a: np.ndarray) -> np.ndarray:
    """``(B, ...)`` per-row controller arrays broadcast to ``(B, 3, ...)`` (contiguous)."""
    a = np.asarray(a, dtype=np.float64)
    return np.ascontiguousarray(np.broadcast_to(a[:, None], (a.shape[0], 3) + a.shape[1:]))


def simulate_delta_structure(
    structure: Any,
    P: Any,
    scenarios: Any,
    noise_seeds: Sequence[int] | np.ndarray | int = 0,
    parallel: bool | None = None,
    **structure_options: Any,
) -> Any:
    """Simulate a batch of Delta closed loops whose outer loop is any controller structure.

    Parameters
    ----------
    structure : str or ControllerStructure
        A registered name (``"pid"``, ``"pid2dof"``, ``"fopid"``, ``"adrc"``, plug-ins) or an
        instance; a name is built with ``structure_options``.
    P : array_like, shape (B, k)
        One parameter row per closed loop (columns ``structure.names``), applied to all three
        joints.
    scenarios : DeltaScenario or sequence of B of them
        As :func:`pidgym.systems.delta.simulate.simulate_delta` (the control period is the scenarios' ``ts``).
    noise_seeds : int or (B,) ints
        Seeds of the per-row measurement noise.
    parallel : bool, optional
        As :func:`pidgym.systems.delta.simulate.simulate_delta`.

    Returns
    -------
    DeltaRun
        The same type as :func:`~pidgym.systems.delta.simulate.simulate_delta` returns.
    """
    from pidgym.controllers.structure_base import ControllerStructure
    from pidgym.controllers.structures import get_structure
    from pidgym.errors import ConfigError, ShapeError
    from pidgym.systems.delta.batch import batch_arguments
    from pidgym.systems.delta.dispatch import _run_maybe_parallel
    from pidgym.systems.delta.run import DeltaRun

    if isinstance(structure, str):
        st = get_structure(structure, **structure_options)
    elif isinstance(structure, ControllerStructure):
        if structure_options:
            raise ConfigError("pass structure options only together with a structure name")
        st = structure
    else:
        raise ConfigError(f"structure must be a name or a ControllerStructure, got {structure!r}")
    P = st.check(P)
    B = P.shape[0]
    if not isinstance(scenarios, list | tuple):
        scenarios = [scenarios] * B
    if len(scenarios) != B:
        raise ShapeError(f"got {len(scenarios)} scenarios for {B} parameter rows")
    ref, head, tail = batch_arguments(scenarios, B, noise_seeds)
    dc = st.discretize(P, float(scenarios[0].ts))
    ctrl = tuple(
        _per_joint(a) for a in (dc.ad, dc.bd, dc.bu, dc.cd, dc.dd, dc.integrator, dc.init_matrix)
    )
    args = head + ctrl + tail
    theta, tau, div = _run_maybe_parallel(
        simulate_structure_k, simulate_structure_parallel_k, args, B, parallel
    )
    return DeltaRun(reference=ref, theta=theta, tau=tau, div_step=div)
