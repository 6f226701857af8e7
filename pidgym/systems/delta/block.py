"""The Delta closed loop: one row-block kernel for every controller structure and segment.

The loop of :mod:`pidgym.systems.delta.simulate` (measurement, controller, computed torque,
delay, anti-windup, saturation, RK4 with the torque held) run on blocks of up to
:data:`BLOCK_ROWS` rows at once, the controller being any per-row discrete linear law
(:mod:`pidgym.sim.linear_law`; the filtered PID is its two-state realisation). Layout
(docs/performance.md, "Round 2"):

* structure of arrays in one flat work array per block: variable ``m`` of row ``r`` at
  ``W[m * BLK + r]`` (:mod:`pidgym.systems.delta.block_layout`): state, torques, the rows'
  plant/model coefficients, metric sums, flags, the laws' inputs, commands and outputs (all
  at compile-time offsets), then the laws' coefficients and states (offsets set by ``nx``);
* the time loop outside, and per sample short loops over the block's rows whose bodies are
  branch-free (the control sample :func:`~pidgym.systems.delta.block_control.control_block`,
  the RK4 sub-step :func:`~pidgym.systems.delta.block_rk4.rk4_block`), compiled into packed
  ``<4 x double>`` code;
* a diverged row keeps being computed in its lane but is masked out of the logs and metrics;
  the block stops when all of its rows diverged;
* the tracking metrics are accumulated in the time loop and the measurement noise is drawn in
  the loop from each row's PCG64 stream (the numbers of numpy's ``default_rng(seed)``), so no
  ``(B, T, 3)`` array exists unless the time series are asked for.

**Segments.** The kernel advances samples ``k0 <= k < k1``; every variable of a block lives in
its row of :attr:`DeltaBlockState.work` (and its noise streams in :attr:`~DeltaBlockState.rng`)
between calls, and the laws' coefficients and the plant's are loaded at the start of each call.
So an episode can be run in one call (``0, T``) or segment by segment with new controller
coefficients or plant parameters per segment (gain scheduling, a payload picked up): with the
same coefficients in every segment the result is the one-call run's, bit for bit.

**Arguments** are named: :class:`DeltaBlockInputs` (the batch: references, parameters, noise,
disturbance), :class:`DeltaBlockSettings` (numerical settings), :class:`DeltaBlockState` (the
work arrays), :class:`DeltaBlockOutputs` (metrics, divergence, logs) and the packed laws
``coef (B, 3, width)`` with their ``nx`` and non-zero products ``terms``.

Blocks are independent: :func:`run_blocks_parallel_k` spreads them over the numba threads
(``prange``), :func:`run_blocks_k` runs them on one; both give identical results.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from pidgym.jit import kernel, parallel_kernel, prange
from pidgym.sim.linear_law import law_load_block
from pidgym.systems.delta.block_control import control_block
from pidgym.systems.delta.block_layout import (
    BLK,
    BLOCK_ROWS,
    N_COEF,
    NAN,
    OA,
    OAL,
    OAM,
    ODV,
    OFF,
    OLIM,
    ONA,
    ONF,
    OPM,
    OPP,
    OQ,
    law_rows,
)
from pidgym.systems.delta.block_rk4 import rk4_block
from pidgym.systems.delta.dynamics import _dyn_coefficients
from pidgym.systems.delta.params import I_TAU

__all__ = [
    "BLOCK_ROWS",
    "DeltaBlockInputs",
    "DeltaBlockOutputs",
    "DeltaBlockSettings",
    "DeltaBlockState",
    "run_blocks_k",
    "run_blocks_parallel_k",
]


class DeltaBlockInputs(NamedTuple):
    """The batch of ``B`` rows over ``T`` samples (all float64 unless noted).

    Attributes
    ----------
    theta0, theta_dot0 : (B, 3)
        Initial joint angles (rad) and rates (rad/s).
    ref_q, ref_qd, ref_qdd, ref_x : (T, 3)
        Joint reference (rad, rad/s, rad/s²) and Cartesian reference (m) at the samples.
    pv_plant, pv_model : (B, N_PARAMS)
        Packed plant parameters (this segment's) and the CTC model's.
    noise_rad : (B,)
        Half-width ``a`` (rad) of the uniform measurement noise; 0 for none.
    rng : (8, B) uint64
        Initial PCG64 states of the rows' noise streams
        (:func:`pidgym.systems.delta.noise.pcg64_states`).
    ff : (B,)
        Feed-forward switch (1.0/0.0).
    amp : (B, 3)
        Disturbance amplitudes (N·m).
    dist : (T · substeps, 3, 3)
        Unit disturbance sines (:func:`pidgym.systems.delta.rk4.disturbance_table_k`).
    """

    theta0: np.ndarray
    theta_dot0: np.ndarray
    ref_q: np.ndarray
    ref_qd: np.ndarray
    ref_qdd: np.ndarray
    ref_x: np.ndarray
    pv_plant: np.ndarray
    pv_model: np.ndarray
    noise_rad: np.ndarray
    rng: np.ndarray
    ff: np.ndarray
    amp: np.ndarray
    dist: np.ndarray


class DeltaBlockSettings(NamedTuple):
    """Numerical settings shared by the rows.

    Attributes
    ----------
    ts : float
        Control period (s).
    dt : float
        The metrics' sample spacing (s).
    substeps : int
        RK4 steps per control period.
    delay_steps : int
        0, or 1 (the torque computed at ``k`` is applied from ``k + 1``).
    threshold : float
        Divergence threshold on ``|θd − θ|`` (rad).
    want_log : bool
        Write the time series into :attr:`DeltaBlockOutputs.theta_log` / ``tau_log``.
    observer : bool
        Some law has an ``u_cmd`` input (``Bu != 0``, e.g. ADRC's ESO).
    """

    ts: float
    dt: float
    substeps: int
    delay_steps: int
    threshold: float
    want_log: bool
    observer: bool


class DeltaBlockState(NamedTuple):
    """Every variable of every block between calls.

    Attributes
    ----------
    work : (n_blocks, nw * BLK) float64
        The blocks' work arrays (:mod:`pidgym.systems.delta.block_layout`), zero before the
        first sample.
    rng : (n_blocks, 8, BLK) uint64
        The blocks' PCG64 states (copied from :attr:`DeltaBlockInputs.rng` at sample 0).
    """

    work: np.ndarray
    rng: np.ndarray


class DeltaBlockOutputs(NamedTuple):
    """What a call writes.

    Attributes
    ----------
    metrics : (B, 8, 3)
        The metrics of :data:`pidgym.systems.delta.metrics.METRIC_NAMES` over the samples
        simulated so far before divergence (NaN for a row that diverged at sample 0).
    div_step : (B,) int64
        Sample at which the row diverged, −1 if it did not.
    theta_log, tau_log : (B, T, 3), or (0, 0, 3) without logs
        Joint angles (rad) and applied torques (N·m) at the samples (NaN from divergence
        on; pre-filled with NaN).
    """

    metrics: np.ndarray
    div_step: np.ndarray
    theta_log: np.ndarray
    tau_log: np.ndarray


@kernel
def _block_k(ib, k0, k1, coef, nx, terms, inp, cfg, state, out):
    """Advance block ``ib`` over the samples ``k0 <= k < k1`` (module docstring)."""
    nb = inp.theta0.shape[0]
    nt = inp.ref_q.shape[0]
    b0 = ib * BLK
    nr = min(BLK, nb - b0)
    width = coef.shape[2]
    W = state.work[ib]
    rs = state.rng[ib]
    oc = law_rows(nx, width)[0]
    noisy = False
    for r in range(nr):
        b = b0 + r
        if k0 == 0:
            for j in range(3):
                W[(OQ + j) * BLK + r] = inp.theta0[b, j]
                W[(OQ + 3 + j) * BLK + r] = inp.theta_dot0[b, j]
            for i in range(8):
                rs[i, r] = inp.rng[i, b]
            W[OAL * BLK + r] = 1.0
            W[ODV * BLK + r] = -1.0
        cp = _dyn_coefficients(inp.pv_plant, b)
        cm = _dyn_coefficients(inp.pv_model, b)
        for c in range(N_COEF):
            W[(OPP + c) * BLK + r] = cp[c]
            W[(OPM + c) * BLK + r] = cm[c]
        W[OLIM * BLK + r] = inp.pv_plant[b, I_TAU]
        for j in range(3):
            W[(OAM + j) * BLK + r] = inp.amp[b, j]
        W[OFF * BLK + r] = inp.ff[b]
        W[ONA * BLK + r] = inp.noise_rad[b]
        noisy = noisy or inp.noise_rad[b] > 0.0
    for j in range(3):
        law_load_block(W, coef, b0, nr, j, oc + j * width)
    alive = 0.0
    for r in range(nr):
        alive += W[OAL * BLK + r]
    h = cfg.ts / cfg.substeps
    if alive > 0.0:
        for k in range(k0, k1):
            control_block(k, nr, W, rs, noisy, nx, width, terms, cfg.observer, inp, cfg, b0, out)
            alive = 0.0
            for r in range(nr):
                alive += W[OAL * BLK + r]
            if k == nt - 1 or alive == 0.0:
                break
            for s in range(cfg.substeps):
                rk4_block(W, nr, inp.dist[k * cfg.substeps + s], h)
    for r in range(nr):
        b = b0 + r
        dv = int(W[ODV * BLK + r])
        out.div_step[b] = dv
        n = k1 if dv < 0 else dv
        for j in range(3):
            if n <= 0:
                for i in range(8):
                    out.metrics[b, i, j] = NAN
                continue
            o = (OA + j) * BLK + r
            f = (ONF + j) * BLK + r
            out.metrics[b, 0, j] = math.sqrt(W[o] / n)
            out.metrics[b, 1, j] = NAN if W[f] > 0.0 else W[o + 3 * BLK]
            out.metrics[b, 2, j] = math.sqrt(W[o + 6 * BLK] / n)
            out.metrics[b, 3, j] = NAN if W[f + 3 * BLK] > 0.0 else W[o + 9 * BLK]
            out.metrics[b, 4, j] = W[o + 12 * BLK] * cfg.dt
            out.metrics[b, 5, j] = W[o] * cfg.dt
            out.metrics[b, 6, j] = NAN if W[f + 6 * BLK] > 0.0 else W[o + 18 * BLK]
            out.metrics[b, 7, j] = math.sqrt(W[o + 21 * BLK] / n)


@kernel
def run_blocks_k(k0, k1, coef, nx, terms, inp, cfg, state, out):
    """Advance every block over the samples ``k0 <= k < k1`` on one thread.

    Parameters
    ----------
    k0, k1 : int
        First and one-past-last sample (``0, T`` for a whole episode).
    coef : (B, 3, width) float64
        Each row's packed per-joint laws (:attr:`pidgym.sim.linear_law.LinearLaw.coef`).
    nx : int
        States per law.
    terms : LawTerms
        The laws' non-zero products (:attr:`pidgym.sim.linear_law.LinearLaw.terms`).
    inp : DeltaBlockInputs
    cfg : DeltaBlockSettings
    state : DeltaBlockState
        Read and written.
    out : DeltaBlockOutputs
        Written (module docstring).
    """
    for ib in range(state.work.shape[0]):
        _block_k(ib, k0, k1, coef, nx, terms, inp, cfg, state, out)


@parallel_kernel
def run_blocks_parallel_k(k0, k1, coef, nx, terms, inp, cfg, state, out):
    """:func:`run_blocks_k` with the blocks spread over the numba threads; identical results."""
    for ib in prange(state.work.shape[0]):
        _block_k(ib, k0, k1, coef, nx, terms, inp, cfg, state, out)
