"""Segment-wise stepping of the Delta closed loop (gain scheduling, pick-and-place).

The one-shot kernel :func:`pidgym.systems.delta.row.simulate_row_k` keeps a row's state in scalars
for the whole trajectory. :func:`segment_k` runs the *same* per-sample body over the samples
``k0 <= k < k1`` only, loading the row's full state from ``state (B, N_SEG_STATE)`` and
storing it back, so an episode can be advanced segment by segment with new controller
coefficients (and a new plant, e.g. a payload picked up) per segment. The noise ``(B, T, 3)``
and the disturbance table are those of the whole episode (indexed by the global sample), so
with the same coefficients and plant in every segment the logs are bit-identical to the
one-shot run (tests/test_schedule_delta.py).

State layout per row (:data:`N_SEG_STATE` = 18): ``θ`` (3, rad), ``θ̇`` (3, rad/s), PID
filter state ``e_f`` (3) and integrator state ``I`` (3) of the discrete realisation
(:mod:`pidgym.controllers.pid`), the anti-windup flags of the previous sample (3) and the
torque computed at the previous sample (3, N·m; used with ``delay_steps = 1``).
"""

from __future__ import annotations

import math

import numpy as np

from pidgym.controllers.pid import pid_joint_step_k
from pidgym.jit import kernel, parallel_kernel, prange
from pidgym.systems.delta.computed_torque import ctc_row
from pidgym.systems.delta.dynamics import _clip_row
from pidgym.systems.delta.params import I_TAU
from pidgym.systems.delta.rk4 import _rk4_row

N_SEG_STATE = 18
S_Q, S_V, S_EF, S_I, S_FZ, S_P = 0, 3, 6, 9, 12, 15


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
    :func:`pidgym.systems.delta.row.simulate_row_k`), reading and writing ``state[b]``; a row that has
    diverged (``div_step[b] >= 0``) is left alone."""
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


# =========================================================================================
# Python driver
# =========================================================================================
from collections.abc import Sequence  # noqa: E402
from dataclasses import replace  # noqa: E402

from pidgym.controllers.pid import PIDGains, discretize  # noqa: E402
from pidgym.errors import ConfigError, ShapeError  # noqa: E402
from pidgym.systems.delta.batch import _as_rows3, batch_arguments  # noqa: E402
from pidgym.systems.delta.dispatch import _arg  # noqa: E402
from pidgym.systems.delta.rk4 import disturbance_table_k  # noqa: E402
from pidgym.systems.delta.run import DeltaRun  # noqa: E402


def move_boundaries(scenario, ts: float | None = None) -> np.ndarray:
    """Sample indices ``(K + 1,)`` of the waypoint pass times of a scenario's path: segment
    ``s`` (the move from waypoint ``s`` to ``s + 1``) covers samples ``[b[s], b[s + 1])``; the
    last one also the final sample."""
    h = float(scenario.ts if ts is None else ts)
    idx = np.rint(np.asarray(scenario.path.times, dtype=float) / h).astype(np.int64)
    idx = idx - idx[0]
    idx[-1] += 1
    return idx


def period_boundaries(n_samples: int, period_samples: int) -> np.ndarray:
    """Sample indices ``(K + 1,)`` of fixed-length segments of ``period_samples`` over
    ``n_samples`` samples (the last segment takes the remainder)."""
    if period_samples < 1:
        raise ConfigError(f"segment period must be >= 1 sample, got {period_samples}")
    b = list(range(0, int(n_samples), int(period_samples)))
    return np.array(b + [int(n_samples)], dtype=np.int64)


def bumpless_integrator(I: np.ndarray, ki_old: np.ndarray, ki_new: np.ndarray) -> np.ndarray:
    """Integrator states after a gain change ``Ki_old -> Ki_new`` (any matching shapes):
    ``I·Ki_old/Ki_new``, so that the integral term ``Ki·I`` of the output is continuous (the
    classic rule for bumpless parameter changes, Åström & Hägglund, *Advanced PID Control*,
    2006); unchanged where either gain is 0. Exact for the ZOH and forward-Euler
    realisations; for Tustin's the state differs from ``∫e_f`` by ``O(ts·e)``."""
    I = np.asarray(I, dtype=float)
    ki_old = np.asarray(ki_old, dtype=float)
    ki_new = np.asarray(ki_new, dtype=float)
    ok = (ki_old > 0) & (ki_new > 0)
    return np.where(ok, I * (ki_old / np.where(ok, ki_new, 1.0)), I)


class DeltaSegments:
    """A batch of ``B`` Delta episodes advanced segment by segment (module docstring).

    Parameters
    ----------
    scenarios : sequence of B DeltaScenario
        Per-row scenarios (sharing path and numerical settings, as for
        :func:`pidgym.systems.delta.simulate.simulate_delta`).
    noise_seeds : (B,) ints
        Measurement-noise seeds (the whole episode's noise is drawn up front).
    boundaries : (K + 1,) ints
        Segment boundaries in samples, from 0 to ``T`` (:func:`move_boundaries`).

    Gain changes are bumpless in the integral action: at a boundary the integrator state of
    every joint is rescaled by ``Ki_old / Ki_new`` so that the integral term ``Ki·I`` of the
    output is continuous; the filter state (a filtered error signal) is carried unchanged, also
    when ``Tf`` changes with the gains (eq. 23); the proportional and derivative terms act on
    the current error with the new gains at once (docs/scheduling.md).
    """

    def __init__(
        self, scenarios: Sequence, noise_seeds: Sequence[int] | np.ndarray, boundaries
    ) -> None:
        scenarios = list(scenarios)
        B = len(scenarios)
        self.scenarios = scenarios
        ref, head, tail = batch_arguments(scenarios, B, noise_seeds)
        T = len(ref)
        bnd = np.asarray(boundaries, dtype=np.int64)
        if bnd.ndim != 1 or bnd.size < 2 or bnd[0] != 0 or bnd[-1] != T or np.any(np.diff(bnd) < 1):
            raise ConfigError(
                f"boundaries must increase strictly from 0 to the {T} samples, got {bnd.tolist()}"
            )
        self.reference = ref
        self.boundaries = bnd
        self.n_rows = B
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
        self._ki: np.ndarray | None = None
        self.method = scenarios[0].pid_method

    @property
    def n_segments(self) -> int:
        """Number of segments ``K``."""
        return int(self.boundaries.size - 1)

    @property
    def done(self) -> bool:
        """Every segment has been simulated."""
        return self.segment >= self.n_segments

    def advance(self, gains: PIDGains, pv_plant: np.ndarray | None = None) -> None:
        """Simulate the next segment with ``gains`` (``(B,)`` or ``(B, 3)`` PIDGains) and,
        optionally, this segment's plant parameters ``pv_plant (B, N_PARAMS)`` (e.g. with a
        payload picked up; default: the scenarios' plants)."""
        if self.done:
            raise RuntimeError("every segment has been simulated; start a new episode")
        B = self.n_rows
        g = _as_rows3(gains, B)
        ki = np.asarray(g.ki, dtype=float)
        if self._ki is not None:
            self.state[:, S_I : S_I + 3] = bumpless_integrator(
                self.state[:, S_I : S_I + 3], self._ki, ki
            )
        self._ki = ki
        coef = _arg(discretize(g, self._num[0], self.method).as_array(B, 3))
        pv = self.pv_plant if pv_plant is None else _arg(pv_plant)
        if pv.shape != self.pv_plant.shape:
            raise ShapeError(f"pv_plant must have shape {self.pv_plant.shape}, got {pv.shape}")
        k0, k1 = int(self.boundaries[self.segment]), int(self.boundaries[self.segment + 1])
        segment_k(
            k0,
            k1,
            self.state,
            *self._fixed,
            coef,
            pv,
            *self._mid,
            self._dist,
            *self._num,
            self.theta,
            self.tau,
            self.div_step,
        )
        self.segment += 1

    @property
    def sample(self) -> int:
        """First sample not simulated yet."""
        return int(self.boundaries[self.segment])

    def run_so_far(self) -> DeltaRun:
        """The simulated part as a :class:`~pidgym.systems.delta.run.DeltaRun` over samples
        ``[0, sample)`` (the whole run once :attr:`done`)."""
        n = self.sample
        ref = self.reference
        if n == len(ref):
            return DeltaRun(reference=ref, theta=self.theta, tau=self.tau, div_step=self.div_step)
        cut = replace(
            ref,
            **{f: getattr(ref, f)[:n] for f in ("t", "X", "X_dot", "X_ddot", "theta")},
            theta_dot=ref.theta_dot[:n],
            theta_ddot=ref.theta_ddot[:n],
        )
        theta = np.ascontiguousarray(self.theta[:, :n])
        tau = np.ascontiguousarray(self.tau[:, :n])
        return DeltaRun(reference=cut, theta=theta, tau=tau, div_step=self.div_step.copy())
