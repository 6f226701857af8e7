"""Closed-loop simulation of the Delta robot: computed-torque control plus a filtered PID.

The public face of the Delta simulation: :func:`simulate_delta` and
:func:`simulate_delta_scalar` live here, and the names users import from
``pidgym.systems.delta.simulate`` are re-exported from the modules that hold them
(:mod:`~pidgym.systems.delta.rk4` the RK4 step and disturbance table, :mod:`~pidgym.systems.delta.row`
the one-row kernels, :mod:`~pidgym.systems.delta.metrics` the tracking-metric kernels,
:mod:`~pidgym.systems.delta.run` the :class:`DeltaRun` result, :mod:`~pidgym.systems.delta.batch` the
argument packing and caches, :mod:`~pidgym.systems.delta.dispatch` the serial/threaded dispatch).

One call simulates a whole batch of gain sets (and, per row, plant/model parameters, noise and
disturbance amplitudes) over one shared joint reference. The loop is a :func:`pidgym.jit.kernel`,
so it runs compiled; with ``PIDGYM_PURE_NUMPY=1`` the same source runs as plain numpy.

Structure (issue 5): :func:`simulate_row_k` runs one row through all samples with its state in
scalars, calling the scalar row helpers of :mod:`pidgym.systems.delta.dynamics` (the one
implementation of the physics, also behind the batched plant kernels) and
:func:`pidgym.controllers.pid.pid_joint_step_k`; nothing is allocated inside the time loop.
:func:`simulate_k` is a thin loop over the rows, :func:`simulate_parallel_k` the same loop
spread over the numba threads (``prange``); both give identical results. The disturbance
sines, shared by all rows, are tabulated once per call (:func:`disturbance_table_k`).
:func:`tracking_metrics_k` computes every tracking metric of a batch in one compiled pass.

Issue 17: :func:`simulate_delta` runs the row-block kernel of :mod:`pidgym.systems.delta.block`
(same per-sample arithmetic on blocks of rows, metrics accumulated and the noise drawn inside
the kernel, time series only when ``series=True``); the one-row kernels above stay for the
controller-structure and segment paths and as :func:`simulate_delta_scalar`.

Loop, per control sample ``k`` (time ``t_k = k·ts``), paper eqs. 18-22:

1. measure ``θm = θ + n_k`` (noise ``n_k``: the stream of ``default_rng(seed)`` per row);
2. ``e = θd_k − θm``; PID output ``u_pid`` from the discretised eq. 22 (``pidgym.controllers.pid``);
3. ``u = ff·θ̈d_k + u_pid`` (eq. 21; ``ff`` = 0/1 per row);
4. ``τ = M̂(θm) u + Ĉ(θm, θ̇) θ̇ + N̂(θm)`` with the controller's model parameters (eq. 18);
   the velocity is the true plant velocity (docs/notes/delta.md §6.2 shortcut);
5. anti-windup: the integrator of joint ``j`` is held at sample ``k`` when the torque of joint
   ``j`` was saturated at sample ``k−1`` in the direction of its error (clamping);
6. the plant integrates ``M θ̈ + Cθ̇ + N = sat(τ) + τ_dist(t)`` over ``[t_k, t_k+ts]`` with
   ``substeps`` RK4 steps, torque held (ZOH), disturbance evaluated inside the sub-steps;
   with ``delay_steps = 1`` the torque computed at ``k`` is applied over ``[t_{k+1}, t_{k+2}]``.

Divergence: a row whose joint error exceeds ``threshold`` rad, or whose state is no longer
finite, is stopped at that sample: its logs from that sample on are NaN and ``div_step``
records the sample. Rows are independent, so a diverging row never affects the others.

Other controller structures (FOPID, 2-DOF PID, ADRC, plug-ins) run through the same loop in
:mod:`pidgym.systems.delta.structure_loop` (:func:`~pidgym.systems.delta.structure_loop.simulate_delta_structure`),
which returns the same :class:`DeltaRun`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pidgym.controllers.pid import PIDGains, discretize
from pidgym.errors import ShapeError
from pidgym.systems.delta.batch import (
    _as_rows3,
    batch_arguments,
    block_arguments,
    draw_noise,
    reference_for,
)
from pidgym.systems.delta.dispatch import PARALLEL_MIN_ROWS, _arg, _run_maybe_parallel
from pidgym.systems.delta.metrics import (
    METRIC_NAMES,
    tracking_metrics_k,
    tracking_metrics_parallel_k,
)
from pidgym.systems.delta.rk4 import disturbance_table_k
from pidgym.systems.delta.row import simulate_k, simulate_parallel_k, simulate_row_k
from pidgym.systems.delta.run import DeltaRun

__all__ = [
    "METRIC_NAMES",
    "PARALLEL_MIN_ROWS",
    "DeltaRun",
    "batch_arguments",
    "block_arguments",
    "disturbance_table_k",
    "draw_noise",
    "reference_for",
    "simulate_delta",
    "simulate_delta_scalar",
    "simulate_k",
    "simulate_parallel_k",
    "simulate_row_k",
    "tracking_metrics_k",
    "tracking_metrics_parallel_k",
]


def _rows_and_scenarios(gains: PIDGains, scenarios) -> tuple[int, list]:
    """Number of gain rows ``B`` and one scenario per row (one scenario is repeated)."""
    kp = np.asarray(gains.kp)
    B = kp.shape[0] if kp.ndim >= 1 else 1
    if not isinstance(scenarios, list | tuple):
        scenarios = [scenarios] * B
    if len(scenarios) != B:
        raise ShapeError(f"got {len(scenarios)} scenarios for {B} gain rows")
    return B, list(scenarios)


def simulate_delta(
    gains: PIDGains,
    scenarios,
    noise_seeds: Sequence[int] | np.ndarray | int = 0,
    parallel: bool | None = None,
    series: bool = True,
) -> DeltaRun:
    """Simulate a batch of closed loops (the row-block kernel of :mod:`pidgym.systems.delta.block`).

    Parameters
    ----------
    gains : PIDGains
        Shape ``(B, 3)`` (per joint) or ``(B, 1)``/``(B,)`` (one gain set for all joints).
    scenarios : DeltaScenario or sequence of B of them
        Per-row scenarios. Rows may differ in plant/model parameters, noise, disturbance
        amplitude and feed-forward; the path and numerical settings must be shared.
    noise_seeds : int or (B,) ints
        Seeds of the per-row measurement noise (row ``i`` draws the stream of
        ``numpy.random.default_rng(noise_seeds[i])``, inside the kernel).
    parallel : bool, optional
        Spread the row blocks over the numba threads. ``None`` (default) does so for
        ``B >= PARALLEL_MIN_ROWS`` when compiled with more than one thread. Results are
        identical either way. numba's default thread pool cannot be entered by two Python
        threads at once, so a call made while another thread is inside a parallel kernel
        runs on one thread instead of failing.
    series : bool
        Keep the ``(B, T, 3)`` time series ``theta``/``tau`` (default). ``False`` allocates
        nothing per sample: the run then carries only ``div_step`` and the in-kernel
        ``metrics`` (what costs and optimisers need; memory flat in ``B``).

    Returns
    -------
    DeltaRun
        With ``metrics`` computed in the kernel, and ``theta``/``tau`` when ``series``.
    """
    from pidgym.systems.delta.block import BLOCK_ROWS, simulate_blocks_k, simulate_blocks_parallel_k

    B, scenarios = _rows_and_scenarios(gains, scenarios)
    ref, args = block_arguments(scenarios, B, noise_seeds)
    first = scenarios[0]
    coef = discretize(_as_rows3(gains, B), first.ts, first.pid_method).as_array(B, 3)
    args = args[:5] + (_arg(coef),) + args[5:] + (bool(series), BLOCK_ROWS)
    out, div, theta, tau = _run_maybe_parallel(
        simulate_blocks_k, simulate_blocks_parallel_k, args, B, parallel
    )
    metrics = {name: out[:, i, :] for i, name in enumerate(METRIC_NAMES)}
    if not series:
        theta = tau = None
    return DeltaRun(reference=ref, theta=theta, tau=tau, div_step=div, metrics=metrics)


def simulate_delta_scalar(
    gains: PIDGains,
    scenarios,
    noise_seeds: Sequence[int] | np.ndarray | int = 0,
    parallel: bool | None = None,
) -> DeltaRun:
    """The previous (issue 5) path: one row at a time (:func:`simulate_k`,
    :func:`simulate_parallel_k`) with the noise pre-drawn as ``(B, T, 3)``; same results as
    :func:`simulate_delta` (kept as the benchmarks' "previous kernel" and for the tests)."""
    B, scenarios = _rows_and_scenarios(gains, scenarios)
    ref, head, tail = batch_arguments(scenarios, B, noise_seeds)
    first = scenarios[0]
    coef = discretize(_as_rows3(gains, B), first.ts, first.pid_method).as_array(B, 3)
    args = head + (_arg(coef),) + tail
    theta, tau, div = _run_maybe_parallel(simulate_k, simulate_parallel_k, args, B, parallel)
    return DeltaRun(reference=ref, theta=theta, tau=tau, div_step=div)
