"""Row-block kernel of the Delta closed loop: SIMD across rows, metrics and noise inside.

The PID closed loop of :mod:`pidgym.systems.delta.simulate` (same per-sample body: measurement, filtered PID,
computed torque, delay, anti-windup, saturation, RK4 with the torque held), run on a block of
up to :data:`BLOCK_ROWS` rows at once. Layout (docs/performance.md, "Round 2"):

* structure of arrays in one flat work array per block: variable ``m`` of row ``r`` at
  ``W[m * BLK + r]`` with compile-time offsets (``OQ``, ``OS``, ... below), state, torques,
  the rows' plant/model coefficients, PID coefficients and state, metric sums, flags;
* the time loop outside, and per sample short loops over the block's rows (the control
  step, the metrics, the RK4 stages) whose bodies are branch-free: divergence, NaN guards,
  saturation and the quadrant of sin/cos are selects, sin/cos the polynomial
  :func:`pidgym.sim.sincos.sincos`, the helpers inlined (:func:`pidgym.jit.inline_kernel`)
  and reading their parameters as scalars (the ``*_s`` cores of
  :mod:`pidgym.systems.delta.kinematics` and :mod:`pidgym.systems.delta.dynamics`).
  LLVM compiles the forward-dynamics loop (:func:`pidgym.systems.delta.block_rk4._accel_stage`,
  called by all four RK4 stages) and the control loop into packed ``<4 x double>`` code
  (docs/performance.md, "Round 2: SIMD row blocks (Delta)");
* a diverged row keeps being computed in its lane but is masked out of the logs and metrics;
  the block stops when all of its rows diverged;
* the tracking metrics (those of :func:`pidgym.systems.delta.metrics.tracking_metrics_k`) are
  accumulated in the time loop and the measurement noise is drawn in the loop from each row's
  PCG64 stream (:mod:`pidgym.systems.delta.noise`, the same numbers as numpy's
  ``default_rng(seed)``), so no ``(B, T, 3)`` array exists unless the time series are asked
  for (``want_log``).

The layout of the block work array is in :mod:`pidgym.systems.delta.block_layout`, the RK4
sub-step in :mod:`pidgym.systems.delta.block_rk4`, the control sample (with the metrics and the
noise) in :mod:`pidgym.systems.delta.block_control`; this module holds the time loop of a block.

Blocks are independent: :func:`simulate_blocks_parallel_k` spreads them over the numba threads
(``prange``), :func:`simulate_blocks_k` runs them on one; both give identical results.
"""

from __future__ import annotations

import math

import numpy as np

from pidgym.jit import kernel, parallel_kernel, prange
from pidgym.systems.delta.block_control import _control_block
from pidgym.systems.delta.block_layout import (
    _NAN,
    BLK,
    BLOCK_ROWS,
    N_COEF,
    NW,
    OA,
    OAL,
    OAM,
    OCF,
    ODV,
    OFF,
    OLIM,
    ONA,
    ONF,
    OPM,
    OPP,
    OQ,
)
from pidgym.systems.delta.block_rk4 import _rk4_block
from pidgym.systems.delta.dynamics import _dyn_coefficients
from pidgym.systems.delta.params import I_TAU

__all__ = ["BLOCK_ROWS", "simulate_blocks_k", "simulate_blocks_parallel_k"]


@kernel
def _block_k(b0, nr, theta0, theta_dot0, ref_q, ref_qdd, ref_X, coef, pv_plant, pv_model,
             noise_rad, rng, ff, amp, dist, ts, dt, substeps, delay_steps, threshold,
             want_log, theta_log, tau_log, div_step, metrics):  # fmt: skip
    """Simulate rows ``b0 .. b0 + nr − 1`` (one block, ``nr <= BLK``) over all samples;
    writes their ``div_step``, ``metrics (·, 8, 3)`` and, when ``want_log``, the logs."""
    nt = ref_q.shape[0]
    W = np.zeros(NW * BLK)
    rs = np.empty((8, nr), dtype=np.uint64)
    noisy = False
    for r in range(nr):
        b = b0 + r
        cp = _dyn_coefficients(pv_plant, b)
        cm = _dyn_coefficients(pv_model, b)
        for c in range(N_COEF):
            W[(OPP + c) * BLK + r] = cp[c]
            W[(OPM + c) * BLK + r] = cm[c]
        W[OLIM * BLK + r] = pv_plant[b, I_TAU]
        for j in range(3):
            for c in range(7):
                W[(OCF + 7 * j + c) * BLK + r] = coef[b, j, c]
            W[(OQ + j) * BLK + r] = theta0[b, j]
            W[(OQ + 3 + j) * BLK + r] = theta_dot0[b, j]
            W[(OAM + j) * BLK + r] = amp[b, j]
        for i in range(8):
            rs[i, r] = rng[i, b]
        W[OFF * BLK + r] = ff[b]
        W[ONA * BLK + r] = noise_rad[b]
        W[OAL * BLK + r] = 1.0
        W[ODV * BLK + r] = -1.0
        noisy = noisy or noise_rad[b] > 0.0
    h = ts / substeps
    for k in range(nt):
        _control_block(k, nr, W, rs, noisy, ref_q, ref_qdd, ref_X, delay_steps, threshold, b0,
                       want_log, theta_log, tau_log)  # fmt: skip
        alive = 0.0
        for r in range(nr):
            alive += W[OAL * BLK + r]
        if k == nt - 1 or alive == 0.0:
            break
        for s in range(substeps):
            _rk4_block(W, nr, dist[k * substeps + s], h)
    for r in range(nr):
        b = b0 + r
        dv = int(W[ODV * BLK + r])
        div_step[b] = dv
        n = nt if dv < 0 else dv
        for j in range(3):
            if n <= 0:
                for i in range(8):
                    metrics[b, i, j] = _NAN
                continue
            o = (OA + j) * BLK + r
            f = (ONF + j) * BLK + r
            metrics[b, 0, j] = math.sqrt(W[o] / n)
            metrics[b, 1, j] = _NAN if W[f] > 0.0 else W[o + 3 * BLK]
            metrics[b, 2, j] = math.sqrt(W[o + 6 * BLK] / n)
            metrics[b, 3, j] = _NAN if W[f + 3 * BLK] > 0.0 else W[o + 9 * BLK]
            metrics[b, 4, j] = W[o + 12 * BLK] * dt
            metrics[b, 5, j] = W[o] * dt
            metrics[b, 6, j] = _NAN if W[f + 6 * BLK] > 0.0 else W[o + 18 * BLK]
            metrics[b, 7, j] = math.sqrt(W[o + 21 * BLK] / n)


@kernel
def simulate_blocks_k(theta0, theta_dot0, ref_q, ref_qdd, ref_X, coef, pv_plant, pv_model,
                      noise_rad, rng, ff, amp, dist, ts, dt, substeps, delay_steps, threshold,
                      want_log, block):  # fmt: skip
    """Simulate ``B`` closed loops in blocks of ``block`` rows on one thread.

    Parameters
    ----------
    theta0, theta_dot0 : (B, 3)
        Initial joint angles (rad) and rates (rad/s).
    ref_q, ref_qdd, ref_X : (T, 3)
        Joint reference (rad, rad/s²) and Cartesian reference (m) at the control samples.
    coef : (B, 3, 7)
        Discrete PID coefficients (:meth:`DiscretePIDCoefficients.as_array`).
    pv_plant, pv_model : (B, N_PARAMS)
        Packed plant parameters and the CTC model's parameters.
    noise_rad : (B,)
        Half-width ``a`` (rad) of the uniform measurement noise; 0 for none.
    rng : (8, B) uint64
        PCG64 states (:func:`pidgym.systems.delta.noise.pcg64_states`) of the rows' noise streams.
    ff : (B,); amp : (B, 3)
        Feed-forward switch (1.0/0.0) and disturbance amplitudes (N·m).
    dist : (n_steps, 3, 3)
        Unit disturbance sines (:func:`pidgym.systems.delta.rk4.disturbance_table_k`).
    ts, dt : float
        Control period (s) and the metrics' sample spacing (s). ``substeps``: RK4 steps per
        period; ``delay_steps``: 0 or 1; ``threshold``: divergence threshold (rad).
    want_log : bool
        Write the time series (else the returned logs have shape ``(0, 0, 3)``).
    block : int
        Rows per block (:data:`BLOCK_ROWS`).

    Returns
    -------
    metrics : (B, 8, 3)
        The metrics of :data:`pidgym.systems.delta.metrics.METRIC_NAMES` over the samples before
        divergence.
    div_step : (B,) int64
        Sample at which the row diverged, −1 if it did not.
    theta_log, tau_log : (B, T, 3) or (0, 0, 3)
        Joint angles (rad) and applied torques (N·m) at the samples, NaN from divergence on.
    """
    nb = theta0.shape[0]
    nt = ref_q.shape[0]
    nl = nb if want_log else 0
    theta_log = np.full((nl, nt if want_log else 0, 3), np.nan)  # NaN after divergence
    tau_log = np.full((nl, nt if want_log else 0, 3), np.nan)
    div_step = np.empty(nb, dtype=np.int64)
    metrics = np.empty((nb, 8, 3))
    for ib in range((nb + block - 1) // block):
        b0 = ib * block
        _block_k(b0, min(block, nb - b0), theta0, theta_dot0, ref_q, ref_qdd, ref_X, coef,
                 pv_plant, pv_model, noise_rad, rng, ff, amp, dist, ts, dt, substeps,
                 delay_steps, threshold, want_log, theta_log, tau_log, div_step,
                 metrics)  # fmt: skip
    return metrics, div_step, theta_log, tau_log


@parallel_kernel
def simulate_blocks_parallel_k(theta0, theta_dot0, ref_q, ref_qdd, ref_X, coef, pv_plant,
                               pv_model, noise_rad, rng, ff, amp, dist, ts, dt, substeps,
                               delay_steps, threshold, want_log, block):  # fmt: skip
    """:func:`simulate_blocks_k` with the blocks spread over the numba threads (``prange``);
    identical results."""
    nb = theta0.shape[0]
    nt = ref_q.shape[0]
    nl = nb if want_log else 0
    theta_log = np.full((nl, nt if want_log else 0, 3), np.nan)  # NaN after divergence
    tau_log = np.full((nl, nt if want_log else 0, 3), np.nan)
    div_step = np.empty(nb, dtype=np.int64)
    metrics = np.empty((nb, 8, 3))
    for ib in prange((nb + block - 1) // block):
        b0 = ib * block
        _block_k(b0, min(block, nb - b0), theta0, theta_dot0, ref_q, ref_qdd, ref_X, coef,
                 pv_plant, pv_model, noise_rad, rng, ff, amp, dist, ts, dt, substeps,
                 delay_steps, threshold, want_log, theta_log, tau_log, div_step,
                 metrics)  # fmt: skip
    return metrics, div_step, theta_log, tau_log
