"""Closed-loop simulation of the Delta robot: computed-torque control plus any controller.

The public face of the Delta simulation: :func:`simulate_delta` (the filtered PID of eq. 22),
:func:`simulate_delta_structure` (any controller structure of :mod:`pidgym.controllers`) and
:func:`simulate_delta_law` (any packed discrete linear law) all run the one row-block kernel of
:mod:`pidgym.systems.delta.block`; the names users import from
``pidgym.systems.delta.simulate`` are re-exported from the modules that hold them
(:mod:`~pidgym.systems.delta.rk4` the disturbance table, :mod:`~pidgym.systems.delta.metrics`
the tracking-metric kernels, :mod:`~pidgym.systems.delta.run` the :class:`DeltaRun` result,
:mod:`~pidgym.systems.delta.batch` the input packing and caches,
:mod:`~pidgym.systems.delta.dispatch` the serial/threaded dispatch).

One call simulates a whole batch of controllers (and, per row, plant/model parameters, noise
and disturbance amplitudes) over one shared joint reference. The kernel is a
:func:`pidgym.jit.kernel`, so it runs compiled; with ``PIDGYM_PURE_NUMPY=1`` the same source
runs as plain numpy.

Loop, per control sample ``k`` (time ``t_k = k·ts``), paper eqs. 18-22:

1. measure ``θm = θ + n_k`` (noise ``n_k``: the stream of ``default_rng(seed)`` per row);
2. ``e = θd_k − θm``; the controller's output ``u`` from its discrete realisation
   (:mod:`pidgym.sim.linear_law`, inputs ``[e, θd, θ̇d, θm]`` per joint; for the PID the
   discretised eq. 22 of :mod:`pidgym.controllers.pid`);
3. ``u_cmd = ff·θ̈d_k + u`` (eq. 21; ``ff`` = 0/1 per row);
4. ``τ = M̂(θm) u_cmd + Ĉ(θm, θ̇) θ̇ + N̂(θm)`` with the controller's model parameters
   (eq. 18); the velocity is the true plant velocity (docs/notes/delta.md §6.2 shortcut);
5. anti-windup: the integrator states of joint ``j`` are held at sample ``k`` when the torque
   of joint ``j`` was saturated at sample ``k−1`` in the direction of its error (clamping); an
   observer (ADRC's ESO) is fed the command the clipped torques realise while one saturates;
6. the plant integrates ``M θ̈ + Cθ̇ + N = sat(τ) + τ_dist(t)`` over ``[t_k, t_k+ts]`` with
   ``substeps`` RK4 steps, torque held (ZOH), disturbance evaluated inside the sub-steps;
   with ``delay_steps = 1`` the torque computed at ``k`` is applied over ``[t_{k+1}, t_{k+2}]``.

Divergence: a row whose joint error exceeds ``threshold`` rad, or whose state is no longer
finite, is stopped at that sample: its logs from that sample on are NaN and ``div_step``
records the sample. Rows are independent, so a diverging row never affects the others.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from pidgym.controllers.fopid import pid_discrete_controller
from pidgym.controllers.pid import PIDGains, discretize
from pidgym.errors import ConfigError, ShapeError
from pidgym.sim.linear_law import LinearLaw, pack_channels, pack_linear_law
from pidgym.systems.delta.batch import as_rows3, block_inputs, draw_noise, reference_for
from pidgym.systems.delta.block import (
    BLOCK_ROWS,
    DeltaBlockOutputs,
    DeltaBlockSettings,
    DeltaBlockState,
    run_blocks_k,
    run_blocks_parallel_k,
)
from pidgym.systems.delta.block_layout import BLK, law_rows
from pidgym.systems.delta.dispatch import PARALLEL_MIN_ROWS, _run_maybe_parallel
from pidgym.systems.delta.metrics import (
    METRIC_NAMES,
    tracking_metrics_k,
    tracking_metrics_parallel_k,
)
from pidgym.systems.delta.rk4 import disturbance_table_k
from pidgym.systems.delta.run import DeltaRun

__all__ = [
    "BLOCK_ROWS",
    "METRIC_NAMES",
    "PARALLEL_MIN_ROWS",
    "DeltaRun",
    "block_inputs",
    "block_state",
    "block_outputs",
    "block_settings",
    "disturbance_table_k",
    "draw_noise",
    "pid_law",
    "reference_for",
    "simulate_delta",
    "simulate_delta_law",
    "simulate_delta_structure",
    "tracking_metrics_k",
    "tracking_metrics_parallel_k",
]


def pid_law(gains: PIDGains, B: int, ts: float, method: str) -> LinearLaw:
    """The filtered PID ``gains`` (``(B,)``, ``(B, 1)`` or per joint ``(B, 3)``) discretised at
    ``ts`` (:func:`pidgym.controllers.pid.discretize`) as packed two-state laws, one per joint
    (:func:`pidgym.controllers.fopid.pid_discrete_controller`; state 1 is the integrator)."""
    coef = discretize(as_rows3(gains, B), ts, method).as_array(B, 3)
    return pack_channels([pid_discrete_controller(coef[:, j], ts, method) for j in range(3)])


def block_state(B: int, law: LinearLaw) -> DeltaBlockState:
    """Zeroed work arrays for ``B`` rows running ``law`` (before sample 0)."""
    n_blocks = (B + BLK - 1) // BLK
    nw = law_rows(law.layout.nx, law.layout.width)[-1]
    return DeltaBlockState(
        work=np.zeros((n_blocks, nw * BLK)), rng=np.zeros((n_blocks, 8, BLK), dtype=np.uint64)
    )


def block_outputs(B: int, T: int, series: bool) -> DeltaBlockOutputs:
    """Output arrays of ``B`` rows over ``T`` samples (logs only when ``series``)."""
    nl, nt = (B, T) if series else (0, 0)
    return DeltaBlockOutputs(
        metrics=np.empty((B, len(METRIC_NAMES), 3)),
        div_step=np.full(B, -1, dtype=np.int64),
        theta_log=np.full((nl, nt, 3), np.nan),
        tau_log=np.full((nl, nt, 3), np.nan),
    )


def block_settings(numerical: dict, series: bool, law: LinearLaw) -> DeltaBlockSettings:
    """The kernel's settings from :func:`block_inputs`' numerical settings and the law."""
    lay = law.layout
    observer = bool(np.any(law.coef[:, :, lay.bu : lay.c] != 0.0))
    return DeltaBlockSettings(want_log=bool(series), observer=observer, **numerical)


def _scenario_rows(B: int, scenarios: Any) -> list:
    if not isinstance(scenarios, list | tuple):
        scenarios = [scenarios] * B
    if len(scenarios) != B:
        raise ShapeError(f"got {len(scenarios)} scenarios for {B} controller rows")
    return list(scenarios)


def simulate_delta_law(
    law: LinearLaw,
    scenarios: Any,
    noise_seeds: Sequence[int] | np.ndarray | int = 0,
    parallel: bool | None = None,
    series: bool = True,
) -> DeltaRun:
    """Simulate ``B`` closed loops whose joints run the packed laws ``law`` (``(B, 3, ·)``).

    Parameters
    ----------
    law : LinearLaw
        Per-row, per-joint discrete linear controllers at the scenarios' period
        (:func:`pidgym.sim.linear_law.pack_linear_law` with ``channels=3``).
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
    B = law.n
    if law.channels != 3:
        raise ShapeError(f"the Delta needs one law per joint (3 channels), got {law.channels}")
    scenarios = _scenario_rows(B, scenarios)
    if law.ts != float(scenarios[0].ts):
        raise ConfigError(
            f"the laws were discretised at ts = {law.ts} s but the scenarios run at "
            f"ts = {scenarios[0].ts} s; discretise at the scenarios' period"
        )
    ref, inp, numerical = block_inputs(scenarios, B, noise_seeds)
    cfg = block_settings(numerical, series, law)
    state = block_state(B, law)
    out = block_outputs(B, len(ref), series)
    args = (0, len(ref), law.coef, law.layout.nx, law.terms, inp, cfg, state, out)
    _run_maybe_parallel(run_blocks_k, run_blocks_parallel_k, args, B, parallel)
    metrics = {name: out.metrics[:, i, :] for i, name in enumerate(METRIC_NAMES)}
    theta, tau = (out.theta_log, out.tau_log) if series else (None, None)
    return DeltaRun(reference=ref, theta=theta, tau=tau, div_step=out.div_step, metrics=metrics)


def simulate_delta(
    gains: PIDGains,
    scenarios: Any,
    noise_seeds: Sequence[int] | np.ndarray | int = 0,
    parallel: bool | None = None,
    series: bool = True,
) -> DeltaRun:
    """Simulate a batch of closed loops with the filtered PID of eq. 22.

    Parameters
    ----------
    gains : PIDGains
        Shape ``(B, 3)`` (per joint) or ``(B, 1)``/``(B,)`` (one gain set for all joints),
        discretised with the scenarios' ``pid_method`` at their ``ts``.
    scenarios, noise_seeds, parallel, series
        As :func:`simulate_delta_law`.

    Returns
    -------
    DeltaRun
        With ``metrics`` computed in the kernel, and ``theta``/``tau`` when ``series``.
    """
    kp = np.asarray(gains.kp)
    B = kp.shape[0] if kp.ndim >= 1 else 1
    scenarios = _scenario_rows(B, scenarios)
    first = scenarios[0]
    law = pid_law(gains, B, float(first.ts), first.pid_method)
    return simulate_delta_law(law, scenarios, noise_seeds, parallel, series)


def simulate_delta_structure(
    structure: Any,
    P: Any,
    scenarios: Any,
    noise_seeds: Sequence[int] | np.ndarray | int = 0,
    parallel: bool | None = None,
    series: bool = True,
    **structure_options: Any,
) -> DeltaRun:
    """Simulate a batch of Delta closed loops whose outer loop is any controller structure.

    Parameters
    ----------
    structure : str or ControllerStructure
        A registered name (``"pid"``, ``"pid2dof"``, ``"fopid"``, ``"adrc"``, plug-ins) or an
        instance; a name is built with ``structure_options``.
    P : array_like, shape (B, k)
        One parameter row per closed loop (columns ``structure.names``), applied to all three
        joints through ``structure.discretize(P, ts)`` at the scenarios' period.
    scenarios, noise_seeds, parallel, series
        As :func:`simulate_delta_law`.

    Returns
    -------
    DeltaRun
        The same type as :func:`simulate_delta` returns.
    """
    from pidgym.controllers.structure_base import ControllerStructure
    from pidgym.controllers.structures import get_structure

    if isinstance(structure, str):
        st = get_structure(structure, **structure_options)
    elif isinstance(structure, ControllerStructure):
        if structure_options:
            raise ConfigError("pass structure options only together with a structure name")
        st = structure
    else:
        raise ConfigError(f"structure must be a name or a ControllerStructure, got {structure!r}")
    P = st.check(P)
    scenarios = _scenario_rows(P.shape[0], scenarios)
    law = pack_linear_law(st.discretize(P, float(scenarios[0].ts)), channels=3)
    return simulate_delta_law(law, scenarios, noise_seeds, parallel, series)
