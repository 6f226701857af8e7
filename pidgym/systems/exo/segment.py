"""Segment-wise stepping of the exoskeleton closed loop (gain scheduling, load changes).

:class:`ExoSegments` runs :func:`pidgym.systems.exo.block.advance_kernel` (the one per-sample
body of the simulation, also behind :func:`pidgym.systems.exo.simulate.simulate_exo`) over the
samples ``k0 <= k < k1`` of one segment at a time, with the rows' full state ``x (B, 14)`` (robot,
PID integrator, armature current, derivative filter, digital controller's held command and
previous error) read and written in place, and the accumulators/recordings of the whole
episode indexed by the global sample. At the start of a segment the closed-loop derivative
is re-evaluated with the segment's gains and plant; with the same gains and plant in every
segment the result is bit-identical to the one-shot :func:`pidgym.systems.exo.simulate.simulate_exo`
(tests/test_schedule_sim.py).

Gain changes need no state correction to be bumpless in the integral action: the
integrator ``z`` already holds the integral term ``∫ Ki e dt`` in amperes, so it is
continuous when ``Ki`` changes; the derivative filter holds a filtered signal and is carried
unchanged (docs/scheduling.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from pidgym.errors import ConfigError, ShapeError
from pidgym.systems.exo.block import advance_kernel
from pidgym.systems.exo.block_layout import N_ACC, REC_COLS, block_size
from pidgym.systems.exo.human_pack import HumanMotion, pack_motions
from pidgym.systems.exo.linear_law import empty_law
from pidgym.systems.exo.pid import ExoPIDConfig, check_gains
from pidgym.systems.exo.robot import ExoParams
from pidgym.systems.exo.simulate import ExoSimResult, _threads, initial_state


class ExoSegments:
    """``B`` exoskeleton episodes advanced segment by segment (module docstring).

    Parameters
    ----------
    params, controllers, motions : sequences of B
        Per-row plant parameters (those of the first segment), controller configurations and
        human motions (as for :func:`pidgym.systems.exo.simulate.simulate_exo`).
    boundaries : (K + 1,) ints
        Segment boundaries in integration samples, from 0 to ``n_steps + 1``.
    t_end, dt, record_dt, err_lim, vel_lim
        As for :func:`pidgym.systems.exo.simulate.simulate_exo`.
    """

    def __init__(
        self,
        params: Sequence[ExoParams],
        controllers: Sequence[ExoPIDConfig],
        motions: Sequence[HumanMotion],
        boundaries: Any,
        *,
        t_end: float,
        dt: float,
        record_dt: float | None = None,
        err_lim: float = np.pi,
        vel_lim: float = 1000.0,
    ) -> None:
        params, controllers, motions = list(params), list(controllers), list(motions)
        B = len(params)
        if len(controllers) != B or len(motions) != B:
            raise ShapeError(
                f"got {B} params, {len(controllers)} controllers, {len(motions)} motions"
            )
        n_steps = int(round(t_end / dt))
        if abs(n_steps * dt - t_end) > 1e-9 * max(1.0, t_end):
            raise ConfigError(f"t_end = {t_end} s is not a whole number of steps dt = {dt} s")
        rdt = dt if record_dt is None else float(record_dt)
        rec_every = int(round(rdt / dt))
        bnd = np.asarray(boundaries, dtype=np.int64)
        if bnd.ndim != 1 or bnd[0] != 0 or bnd[-1] != n_steps + 1 or np.any(np.diff(bnd) < 1):
            raise ConfigError(
                f"boundaries must increase strictly from 0 to {n_steps + 1} samples, "
                f"got {bnd.tolist()}"
            )
        self.boundaries = bnd
        self.n_rows = B
        self.segment = 0
        self.t_end, self.dt = float(t_end), float(dt)
        self.n_steps, self.rec_every = n_steps, rec_every
        self.limits = (float(err_lim), float(vel_lim))
        self.pv = np.ascontiguousarray(np.stack([p.as_array() for p in params]))
        self.cv = np.ascontiguousarray(np.stack([c.as_array() for c in controllers]))
        self.pack = pack_motions(motions).arrays()
        self.x = initial_state(params, controllers, motions)
        self.law = empty_law(B)  # the scheduling episodes run the exoskeleton's PID
        n_rec = n_steps // rec_every + 1
        self.rec = np.full((B, n_rec, REC_COLS), np.nan)
        self.acc = np.zeros((B, N_ACC))
        self.stop = np.full(B, -1, dtype=np.int64)

    @property
    def n_segments(self) -> int:
        """Number of segments ``K``."""
        return int(self.boundaries.size - 1)

    @property
    def done(self) -> bool:
        """Every segment has been simulated."""
        return self.segment >= self.n_segments

    @property
    def sample(self) -> int:
        """First sample not simulated yet."""
        return int(self.boundaries[self.segment])

    def advance(self, gains: Any, params: Sequence[ExoParams] | None = None) -> None:
        """Simulate the next segment with gain rows ``(B, 6)``/``(B, 3)`` and, optionally,
        this segment's plant parameters (e.g. a new load; default: the first segment's)."""
        if self.done:
            raise RuntimeError("every segment has been simulated; start a new episode")
        g = check_gains(gains)
        if g.shape[0] != self.n_rows:
            raise ShapeError(f"got {g.shape[0]} gain rows for {self.n_rows} episodes")
        pv = self.pv
        if params is not None:
            pv = np.ascontiguousarray(np.stack([p.as_array() for p in params]))
        k0, k1 = int(self.boundaries[self.segment]), int(self.boundaries[self.segment + 1])
        advance_kernel(
            k0, k1, self.x, np.ascontiguousarray(g, dtype=float), pv, self.cv, *self.law,
            *self.pack,
            self.dt, self.n_steps, self.rec_every, *self.limits, self.rec, self.acc, self.stop,
            block_size(self.n_rows, _threads()),
        )  # fmt: skip
        self.segment += 1

    def result(self) -> ExoSimResult:
        """The samples simulated so far as an :class:`~pidgym.systems.exo.simulate.ExoSimResult`
        (the one :func:`~pidgym.systems.exo.simulate.simulate_exo` returns once :attr:`done`;
        ``t_end`` is the episode's, so a divergence is penalised as in the whole episode)."""
        stop = self.stop
        diverged = stop >= 0
        n_samples = np.where(diverged, stop + 1, self.sample).astype(float)
        t_rec = np.arange(self.rec.shape[1]) * self.rec_every * self.dt
        return ExoSimResult(
            t=t_rec,
            q_m=self.rec[:, :, 0:2],
            q_h=self.rec[:, :, 2:4],
            current=self.rec[:, :, 4:6],
            sum_sq=self.acc[:, 0:2].copy(),
            sum_abs=self.acc[:, 2:4].copy(),
            max_abs=self.acc[:, 4:6].copy(),
            peak_current=self.acc[:, 6:8].copy(),
            n_samples=n_samples,
            diverged=diverged.copy(),
            t_diverged=np.where(diverged, stop * self.dt, np.nan),
            t_end=self.t_end,
            dt=self.dt,
        )
