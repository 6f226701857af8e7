"""Closed-loop simulation of the Delta robot: computed-torque control plus a filtered PID.

One call simulates a whole batch of gain sets (and, per row, plant/model parameters, noise and
disturbance amplitudes) over one shared joint reference. The loop is a :func:`pidgym._jit.kernel`,
so it runs compiled; with ``PIDGYM_PURE_NUMPY=1`` the same source runs as plain numpy.

Loop, per control sample ``k`` (time ``t_k = k·ts``), paper eqs. 18-22:

1. measure ``θm = θ + n_k`` (noise ``n_k`` pre-drawn per row from a seeded Generator);
2. ``e = θd_k − θm``; PID output ``u_pid`` from the discretised eq. 22 (``pidgym.controllers.pid``);
3. ``u = ff·θ̈d_k + u_pid`` (eq. 21; ``ff`` = 0/1 per row);
4. ``τ = M̂(θm) u + Ĉ(θm, θ̇) θ̇ + N̂(θm)`` with the controller's model parameters (eq. 18);
   the velocity is the true plant velocity (notes §6.2 shortcut);
5. anti-windup: the integrator of joint ``j`` is held at sample ``k`` when the torque of joint
   ``j`` was saturated at sample ``k−1`` in the direction of its error (clamping);
6. the plant integrates ``M θ̈ + Cθ̇ + N = sat(τ) + τ_dist(t)`` over ``[t_k, t_k+ts]`` with
   ``substeps`` RK4 steps, torque held (ZOH), disturbance evaluated inside the sub-steps;
   with ``delay_steps = 1`` the torque computed at ``k`` is applied over ``[t_{k+1}, t_{k+2}]``.

Divergence: a row whose joint error exceeds ``threshold`` rad, or whose state is no longer
finite, is stopped at that sample: its logs after it are NaN, ``div_step`` records the sample,
and its state is parked on the reference so no NaN/overflow propagates in the batch.
"""

from __future__ import annotations

import numpy as np

from pidgym._jit import kernel
from pidgym.controllers.pid import pid_step_k
from pidgym.plants.delta import dynamics_terms_k, forward_dynamics_ext_k


@kernel
def _disturbance_k(t, amp, omega, t_on, t_off, shifted):
    """Torque disturbance ``(B,3)`` N·m at time ``t`` (absolute or shifted sine in a window)."""
    nb = amp.shape[0]
    out = np.zeros((nb, 3))
    if t >= t_on and t <= t_off:
        t0 = t_on if shifted else 0.0
        for j in range(3):
            out[:, j] = amp[:, j] * np.sin(omega[j] * (t - t0))
    return out


@kernel
def _rk4_k(theta, theta_dot, tau, t, h, pv, amp, omega, t_on, t_off, shifted):
    """One RK4 step of the rigid-body dynamics with the motor torque ``tau`` held."""
    d1 = _disturbance_k(t, amp, omega, t_on, t_off, shifted)
    a1 = forward_dynamics_ext_k(theta, theta_dot, tau, d1, pv)
    dm = _disturbance_k(t + 0.5 * h, amp, omega, t_on, t_off, shifted)
    q2 = theta + 0.5 * h * theta_dot
    v2 = theta_dot + 0.5 * h * a1
    a2 = forward_dynamics_ext_k(q2, v2, tau, dm, pv)
    q3 = theta + 0.5 * h * v2
    v3 = theta_dot + 0.5 * h * a2
    a3 = forward_dynamics_ext_k(q3, v3, tau, dm, pv)
    d4 = _disturbance_k(t + h, amp, omega, t_on, t_off, shifted)
    q4 = theta + h * v3
    v4 = theta_dot + h * a3
    a4 = forward_dynamics_ext_k(q4, v4, tau, d4, pv)
    theta_new = theta + (h / 6.0) * (theta_dot + 2.0 * v2 + 2.0 * v3 + v4)
    theta_dot_new = theta_dot + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return theta_new, theta_dot_new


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
    """Simulate ``B`` closed loops over ``T`` control samples (see the module docstring).

    Parameters
    ----------
    theta0, theta_dot0 : (B, 3)
        Initial joint angles (rad) and rates (rad/s).
    ref_q, ref_qd, ref_qdd : (T, 3)
        Joint reference at the control samples (rad, rad/s, rad/s²), shared by all rows.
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
    theta = theta0.copy()
    theta_dot = theta_dot0.copy()
    state = np.zeros((nb, 3, 2))
    freeze = np.zeros((nb, 3))
    theta_log = np.full((nb, nt, 3), np.nan)
    tau_log = np.full((nb, nt, 3), np.nan)
    div_step = np.full(nb, -1, dtype=np.int64)
    active = np.ones(nb, dtype=np.bool_)
    tau_prev = np.zeros((nb, 3))
    h = ts / substeps
    lim = pv_plant[:, 11]
    for k in range(nt):
        # divergence check at the sample
        for i in range(nb):
            if active[i]:
                bad = False
                for j in range(3):
                    err = ref_q[k, j] - theta[i, j]
                    if not (abs(err) <= threshold and np.isfinite(theta_dot[i, j])):
                        bad = True
                if bad:
                    active[i] = False
                    div_step[i] = k
            if not active[i]:  # park on the reference: finite, cheap, never logged
                for j in range(3):
                    theta[i, j] = ref_q[k, j]
                    theta_dot[i, j] = ref_qd[k, j]
        theta_m = theta + noise[:, k, :]
        e = np.empty((nb, 3))
        for j in range(3):
            e[:, j] = ref_q[k, j] - theta_m[:, j]
        u_pid = pid_step_k(coef, state, e, freeze)
        u = np.empty((nb, 3))
        for j in range(3):
            u[:, j] = ff * ref_qdd[k, j] + u_pid[:, j]
        M, cqd, N = dynamics_terms_k(theta_m, theta_dot, pv_model)
        tau = np.empty((nb, 3))
        for j in range(3):
            tau[:, j] = M[:, j, 0] * u[:, 0] + M[:, j, 1] * u[:, 1] + M[:, j, 2] * u[:, 2]
            tau[:, j] += cqd[:, j] + N[:, j]
        if delay_steps > 0:
            if k == 0:
                tau_prev[:, :] = tau
            applied = tau_prev.copy()
            tau_prev[:, :] = tau
        else:
            applied = tau
        for i in range(nb):
            for j in range(3):
                sat = abs(applied[i, j]) >= lim[i]
                same = applied[i, j] * e[i, j] > 0.0
                freeze[i, j] = 1.0 if (sat and same) else 0.0
                if active[i]:
                    theta_log[i, k, j] = theta[i, j]
                    tau_log[i, k, j] = min(max(applied[i, j], -lim[i]), lim[i])
        if k == nt - 1:
            break
        t = k * ts
        for s in range(substeps):
            theta, theta_dot = _rk4_k(
                theta, theta_dot, applied, t + s * h, h, pv_plant, amp, omega, t_on, t_off, shifted
            )
    return theta_log, tau_log, div_step


# =========================================================================================
# Python driver
# =========================================================================================
from collections.abc import Sequence  # noqa: E402
from dataclasses import dataclass  # noqa: E402

from pidgym.controllers.pid import PIDGains, discretize  # noqa: E402
from pidgym.errors import ConfigError, ShapeError  # noqa: E402
from pidgym.plants.delta import DeltaParams, stack_params  # noqa: E402
from pidgym.trajectories.delta_path import JointReference, Waypoints, joint_reference  # noqa: E402

_SHARED_FIELDS = (
    "ts",
    "substeps",
    "disturbance_omega",
    "disturbance_window",
    "disturbance_phase",
    "delay_steps",
    "divergence_threshold_rad",
    "pid_method",
)


@dataclass(frozen=True, eq=False)
class DeltaRun:
    """Raw result of :func:`simulate_delta` for a batch of ``B`` rows.

    Attributes
    ----------
    reference : JointReference
        The shared reference (``T`` samples).
    theta, tau : ndarray, shape (B, T, 3)
        Joint angles (rad) and applied torques (N·m) at the samples; NaN after divergence.
    div_step : ndarray, shape (B,)
        Sample index of divergence, −1 when the row did not diverge.
    """

    reference: JointReference
    theta: np.ndarray
    tau: np.ndarray
    div_step: np.ndarray

    @property
    def diverged(self) -> np.ndarray:
        """``(B,)`` bool."""
        return self.div_step >= 0

    @property
    def valid(self) -> np.ndarray:
        """``(B, T)`` bool: samples before divergence."""
        n = self.theta.shape[1]
        stop = np.where(self.div_step >= 0, self.div_step, n)
        return np.arange(n)[None, :] < stop[:, None]


def _geometry_key(p: DeltaParams) -> tuple[float, ...]:
    return (p.R, p.r, p.L1, p.L2)


_REF_CACHE: dict[tuple, JointReference] = {}


def reference_for(scenario) -> JointReference:
    """The joint reference of a scenario at its control samples (cached per path/geometry/ts)."""
    path: Waypoints = scenario.path
    key = (id(path) if scenario.waypoints is not None else "table_iii", scenario.ts,
           _geometry_key(scenario.model))
    ref = _REF_CACHE.get(key)
    if ref is None:
        t_end = float(path.times[-1])
        n = int(round(t_end / scenario.ts)) + 1
        t = np.arange(n) * scenario.ts
        ref = joint_reference(path, t, scenario.model)
        if len(_REF_CACHE) > 32:
            _REF_CACHE.clear()
        _REF_CACHE[key] = ref
    return ref


def draw_noise(noise_deg: np.ndarray, seeds: Sequence[int] | np.ndarray, n_samples: int) -> np.ndarray:
    """Uniform measurement noise ``(B, T, 3)`` in rad, row ``i`` from ``default_rng(seeds[i])``.

    Rows with zero amplitude get exact zeros (and consume no random numbers).
    """
    seeds = np.asarray(seeds, dtype=np.int64)
    amp = np.deg2rad(np.asarray(noise_deg, dtype=float))
    out = np.zeros((seeds.shape[0], n_samples, 3))
    for i, (a, s) in enumerate(zip(amp, seeds, strict=True)):
        if a > 0:
            out[i] = np.random.default_rng(int(s)).uniform(-a, a, size=(n_samples, 3))
    return out


def simulate_delta(
    gains: PIDGains,
    scenarios,
    noise_seeds: Sequence[int] | np.ndarray | int = 0,
) -> DeltaRun:
    """Simulate a batch of closed loops.

    Parameters
    ----------
    gains : PIDGains
        Shape ``(B, 3)`` (per joint) or ``(B, 1)``/``(B,)`` (one gain set for all joints).
    scenarios : DeltaScenario or sequence of B of them
        Per-row scenarios. Rows may differ in plant/model parameters, noise, disturbance
        amplitude and feed-forward; the path and numerical settings must be shared.
    noise_seeds : int or (B,) ints
        Seeds of the per-row measurement noise.

    Returns
    -------
    DeltaRun
    """
    kp = np.asarray(gains.kp)
    B = kp.shape[0] if kp.ndim >= 1 else 1
    if not isinstance(scenarios, list | tuple):
        scenarios = [scenarios] * B
    if len(scenarios) != B:
        raise ShapeError(f"got {len(scenarios)} scenarios for {B} gain rows")
    first = scenarios[0]
    for sc in scenarios[1:]:
        for f in _SHARED_FIELDS:
            if getattr(sc, f) != getattr(first, f):
                raise ConfigError(
                    f"rows of one batch must share {f!r} (got {getattr(first, f)!r} and "
                    f"{getattr(sc, f)!r}); split the batch"
                )
        if sc.waypoints is not first.waypoints:
            raise ConfigError("rows of one batch must share the same waypoints; split the batch")
    ref = reference_for(first)
    T = len(ref)
    seeds = np.broadcast_to(np.asarray(noise_seeds, dtype=np.int64), (B,))
    coef = discretize(_as_rows3(gains, B), first.ts, first.pid_method).as_array(B, 3)
    pv_plant = stack_params([sc.plant for sc in scenarios], B)
    pv_model = stack_params([sc.model for sc in scenarios], B)
    noise = draw_noise(np.array([sc.noise_deg for sc in scenarios]), seeds, T)
    ff = np.array([1.0 if sc.feedforward else 0.0 for sc in scenarios])
    amp = np.array([sc.disturbance_amplitude for sc in scenarios], dtype=float)
    omega = np.asarray(first.disturbance_omega, dtype=float)
    t_on, t_off = (float(v) for v in first.disturbance_window)
    theta0 = np.ascontiguousarray(np.broadcast_to(ref.theta[0], (B, 3)))
    theta_dot0 = np.ascontiguousarray(np.broadcast_to(ref.theta_dot[0], (B, 3)))
    theta, tau, div = simulate_k(
        theta0,
        theta_dot0,
        np.ascontiguousarray(ref.theta),
        np.ascontiguousarray(ref.theta_dot),
        np.ascontiguousarray(ref.theta_ddot),
        coef,
        pv_plant,
        pv_model,
        noise,
        ff,
        amp,
        omega,
        t_on,
        t_off,
        first.disturbance_phase == "shifted",
        float(first.ts),
        int(first.substeps),
        int(first.delay_steps),
        float(first.divergence_threshold_rad),
    )
    return DeltaRun(reference=ref, theta=theta, tau=tau, div_step=div)


def _as_rows3(gains: PIDGains, B: int) -> PIDGains:
    """Broadcast gains to ``(B, 3)`` (one gain set per row applied to all three joints)."""
    def b(x):
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            x = x[:, None]
        return np.ascontiguousarray(np.broadcast_to(x, (B, 3)))

    return PIDGains.parallel(b(gains.kp), b(gains.ki), b(gains.kd), b(gains.tf))
