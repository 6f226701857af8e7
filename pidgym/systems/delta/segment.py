"""Segment-wise stepping of the Delta closed loop (gain scheduling, pick-and-place).

:class:`DeltaSegments` runs a batch of episodes segment by segment through the one row-block
kernel of :mod:`pidgym.systems.delta.block`: each :meth:`~DeltaSegments.advance` call runs the
samples ``k0 <= k < k1`` of the next segment with new controller coefficients (and a new plant,
e.g. a payload picked up), every variable of the loop carried in the kernel's work arrays from
one call to the next. The noise streams and the disturbance table are those of the whole
episode (indexed by the global sample), so with the same coefficients and plant in every
segment the logs are bit-identical to the one-call run of
:func:`pidgym.systems.delta.simulate.simulate_delta` (tests/test_schedule_sim.py).

The controller is the filtered PID (:func:`pidgym.systems.delta.simulate.pid_law`, state
:data:`PID_INTEGRATOR` of each joint's law is the integrator ``I``); gain changes are bumpless
in the integral action (:func:`bumpless_integrator`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from pidgym.controllers.pid import PIDGains
from pidgym.errors import ConfigError, ShapeError
from pidgym.systems.delta.batch import as_rows3, block_inputs, draw_noise
from pidgym.systems.delta.block import run_blocks_k, run_blocks_parallel_k
from pidgym.systems.delta.block_layout import BLK, OQ, OS, law_rows
from pidgym.systems.delta.dispatch import _run_maybe_parallel
from pidgym.systems.delta.metrics import METRIC_NAMES
from pidgym.systems.delta.run import DeltaRun
from pidgym.systems.delta.simulate import block_outputs, block_settings, block_state, pid_law

PID_INTEGRATOR = 1
"""Index of the integrator state in each joint's PID law (the ``I`` of
:mod:`pidgym.controllers.pid_discrete`)."""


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
        Measurement-noise seeds (each row's stream runs over the whole episode).
    boundaries : (K + 1,) ints
        Segment boundaries in samples, from 0 to ``T`` (:func:`move_boundaries`).
    parallel : bool, optional
        As :func:`pidgym.systems.delta.simulate.simulate_delta_law`.
    series : bool
        Keep the ``(B, T, 3)`` logs :attr:`theta`, :attr:`tau` (default). Without them a run
        so far carries the in-kernel metrics only (what a scheduling episode's cost needs).

    Gain changes are bumpless in the integral action: at a boundary the integrator state of
    every joint is rescaled by ``Ki_old / Ki_new`` so that the integral term ``Ki·I`` of the
    output is continuous; the filter state (a filtered error signal) is carried unchanged, also
    when ``Tf`` changes with the gains (eq. 23); the proportional and derivative terms act on
    the current error with the new gains at once (docs/scheduling.md).
    """

    def __init__(
        self,
        scenarios: Sequence,
        noise_seeds: Sequence[int] | np.ndarray,
        boundaries,
        parallel: bool | None = None,
        series: bool = True,
    ) -> None:
        scenarios = list(scenarios)
        B = len(scenarios)
        self.scenarios = scenarios
        ref, inp, numerical = block_inputs(scenarios, B, noise_seeds)
        T = len(ref)
        bnd = np.asarray(boundaries, dtype=np.int64)
        if bnd.ndim != 1 or bnd.size < 2 or bnd[0] != 0 or bnd[-1] != T or np.any(np.diff(bnd) < 1):
            raise ConfigError(
                f"boundaries must increase strictly from 0 to the {T} samples, got {bnd.tolist()}"
            )
        self.reference = ref
        self.boundaries = bnd
        self.n_rows = B
        self.pv_plant = inp.pv_plant
        self._inp = inp
        self._numerical = numerical
        self._parallel = parallel
        self.method = scenarios[0].pid_method
        seeds = np.broadcast_to(np.asarray(noise_seeds, dtype=np.int64), (B,))
        self._noise_at_boundaries = draw_noise(
            np.array([sc.noise_deg for sc in scenarios]), seeds, T
        )[:, np.minimum(bnd, T - 1)]
        self._state = None
        self.series = bool(series)
        self._out = block_outputs(B, T, self.series)
        self.segment = 0
        self._ki: np.ndarray | None = None

    @property
    def n_segments(self) -> int:
        """Number of segments ``K``."""
        return int(self.boundaries.size - 1)

    @property
    def done(self) -> bool:
        """Every segment has been simulated."""
        return self.segment >= self.n_segments

    @property
    def theta(self) -> np.ndarray | None:
        """Joint angles ``(B, T, 3)`` (rad) logged so far (NaN not yet simulated/diverged);
        ``None`` without series."""
        return self._out.theta_log if self.series else None

    @property
    def tau(self) -> np.ndarray | None:
        """Applied torques ``(B, T, 3)`` (N·m) logged so far; ``None`` without series."""
        return self._out.tau_log if self.series else None

    @property
    def div_step(self) -> np.ndarray:
        """``(B,)`` divergence samples, −1 for none."""
        return self._out.div_step

    def _rows(self, row: int) -> np.ndarray:
        """Work-array row ``row`` of every batch row ``(B,)`` (a view)."""
        w = self._state.work.reshape(self._state.work.shape[0], -1, BLK)
        return w[:, row, :].reshape(-1)[: self.n_rows]

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The plant's state at the next sample: ``θ (B, 3)`` rad and ``θ̇ (B, 3)`` rad/s
        (the initial state before the first segment)."""
        if self._state is None:
            return self._inp.theta0.copy(), self._inp.theta_dot0.copy()
        q = np.stack([self._rows(OQ + j) for j in range(3)], axis=1)
        v = np.stack([self._rows(OQ + 3 + j) for j in range(3)], axis=1)
        return q, v

    def last_torque(self) -> np.ndarray:
        """The torques ``(B, 3)`` (N·m) applied at the last simulated sample (0 before the
        first segment; for a diverged row, what its masked lane computed)."""
        if self._state is None:
            return np.zeros((self.n_rows, 3))
        return np.stack([self._rows(OS + j) for j in range(3)], axis=1)

    def integrator_state(self) -> np.ndarray:
        """The PID integrator states ``I (B, 3)`` (rad·s), zero before the first segment."""
        if self._state is None:
            return np.zeros((self.n_rows, 3))
        ox, ns = self._x_rows()
        return np.stack([self._rows(ox + j * ns + PID_INTEGRATOR) for j in range(3)], axis=1)

    def noise_at(self, boundary: int) -> np.ndarray:
        """The measurement noise ``(B, 3)`` (rad) at the sample of boundary ``boundary``
        (the last sample for the final boundary)."""
        return self._noise_at_boundaries[:, boundary]

    def _x_rows(self) -> tuple[int, int]:
        """Row of joint 0's first law state and the rows between joints."""
        nx, width = self._layout
        rows = law_rows(nx, width)
        return rows[1], rows[2]

    def advance(self, gains: PIDGains, pv_plant: np.ndarray | None = None) -> None:
        """Simulate the next segment with ``gains`` (``(B,)`` or ``(B, 3)`` PIDGains) and,
        optionally, this segment's plant parameters ``pv_plant (B, N_PARAMS)`` (e.g. with a
        payload picked up; default: the scenarios' plants)."""
        if self.done:
            raise RuntimeError("every segment has been simulated; start a new episode")
        B = self.n_rows
        ki = np.asarray(as_rows3(gains, B).ki, dtype=float)
        law = pid_law(gains, B, self._numerical["ts"], self.method)
        if self._state is None:
            self._state = block_state(B, law)
            self._layout = (law.layout.nx, law.layout.width)
            self._cfg = block_settings(self._numerical, self.series, law)
        if self._ki is not None:
            ox, ns = self._x_rows()
            for j in range(3):
                x_i = self._rows(ox + j * ns + PID_INTEGRATOR)
                x_i[:] = bumpless_integrator(x_i, self._ki[:, j], ki[:, j])
        self._ki = ki
        pv = self.pv_plant if pv_plant is None else np.ascontiguousarray(pv_plant, dtype=float)
        if pv.shape != self.pv_plant.shape:
            raise ShapeError(f"pv_plant must have shape {self.pv_plant.shape}, got {pv.shape}")
        k0, k1 = int(self.boundaries[self.segment]), int(self.boundaries[self.segment + 1])
        inp = self._inp._replace(pv_plant=pv)
        args = (k0, k1, law.coef, law.layout.nx, law.terms, inp, self._cfg, self._state, self._out)
        _run_maybe_parallel(run_blocks_k, run_blocks_parallel_k, args, B, self._parallel)
        self.segment += 1

    @property
    def sample(self) -> int:
        """First sample not simulated yet."""
        return int(self.boundaries[self.segment])

    def run_so_far(self) -> DeltaRun:
        """The simulated part as a :class:`~pidgym.systems.delta.run.DeltaRun` over samples
        ``[0, sample)`` (the whole run once :attr:`done`), with the in-kernel metrics of those
        samples and, with :attr:`series`, the logs."""
        n = self.sample
        ref = self.reference
        metrics = None
        if self.segment > 0:
            metrics = {
                name: self._out.metrics[:, i, :].copy() for i, name in enumerate(METRIC_NAMES)
            }
        if n < len(ref):
            ref = replace(
                ref,
                **{f: getattr(ref, f)[:n] for f in ("t", "X", "X_dot", "X_ddot", "theta")},
                theta_dot=ref.theta_dot[:n],
                theta_ddot=ref.theta_ddot[:n],
            )
        theta = tau = None
        if self.series:
            theta = np.ascontiguousarray(self._out.theta_log[:, :n])
            tau = np.ascontiguousarray(self._out.tau_log[:, :n])
        return DeltaRun(
            reference=ref, theta=theta, tau=tau, div_step=self.div_step.copy(), metrics=metrics
        )
