"""Packing a batch of Delta scenarios into the simulation kernels' arguments.

The rows of one batch must share the path and the numerical settings (:data:`_SHARED_FIELDS`,
checked by :func:`_check_shared`). :func:`block_arguments` packs the arguments of the
row-block kernel (:func:`pidgym.systems.delta.block.simulate_blocks_k`, noise drawn in the kernel),
:func:`batch_arguments` those of the one-row kernels (:func:`pidgym.systems.delta.row.simulate_k`,
noise pre-drawn by :func:`draw_noise`). The joint reference of a scenario
(:func:`reference_for`) and the disturbance table are cached; :func:`_as_rows3` broadcasts the
gains to ``(B, 3)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pidgym.controllers.pid import PIDGains
from pidgym.errors import ConfigError
from pidgym.systems.delta.dispatch import _arg
from pidgym.systems.delta.path import JointReference, Waypoints, joint_reference
from pidgym.systems.delta.rk4 import disturbance_table_k
from pidgym.systems.delta.robot import DeltaParams, stack_params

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


def _geometry_key(p: DeltaParams) -> tuple[float, ...]:
    return (p.R, p.r, p.L1, p.L2)


_REF_CACHE: dict[tuple, JointReference] = {}


def reference_for(scenario) -> JointReference:
    """The joint reference of a scenario at its control samples (cached per path/geometry/ts)."""
    wp = scenario.waypoints
    key = (
        "table_iii" if wp is None else (wp.times.tobytes(), wp.points.tobytes()),
        scenario.ts,
        _geometry_key(scenario.model),
    )
    ref = _REF_CACHE.get(key)
    if ref is None:
        path: Waypoints = scenario.path  # (reads Table III from disk when waypoints is None)
        t_end = float(path.times[-1])
        n = int(round(t_end / scenario.ts)) + 1
        t = np.arange(n) * scenario.ts
        ref = joint_reference(path, t, scenario.model)
        if len(_REF_CACHE) > 32:
            _REF_CACHE.clear()
        _REF_CACHE[key] = ref
    return ref


def draw_noise(
    noise_deg: np.ndarray, seeds: Sequence[int] | np.ndarray, n_samples: int
) -> np.ndarray:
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


def _check_shared(scenarios: Sequence) -> None:
    """Raise :class:`ConfigError` unless the rows share the path and numerical settings."""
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


def block_arguments(
    scenarios: Sequence, B: int, noise_seeds: Sequence[int] | np.ndarray | int
) -> tuple[JointReference, tuple]:
    """Check that ``B`` scenarios can share one batch and pack the arguments of
    :func:`pidgym.systems.delta.block.simulate_blocks_k` without the PID coefficients (slot 5)
    and the trailing ``(want_log, block)``; nothing of size ``T·B`` is allocated (the noise is
    drawn in the kernel from the rows' PCG64 states)."""
    from pidgym.systems.delta.noise import pcg64_states

    _check_shared(scenarios)
    first = scenarios[0]
    ref = reference_for(first)
    T = len(ref)
    seeds = np.broadcast_to(np.asarray(noise_seeds, dtype=np.int64), (B,))
    noise_rad = np.deg2rad(np.array([float(sc.noise_deg) for sc in scenarios]))
    rng = pcg64_states(seeds, noise_rad > 0)
    ts = float(first.ts)
    dt = float(ref.t[1] - ref.t[0]) if T > 1 else 1.0
    omega = np.asarray(first.disturbance_omega, dtype=float)
    t_on, t_off = (float(v) for v in first.disturbance_window)
    shifted = first.disturbance_phase == "shifted"
    dist = _disturbance_table(T, ts, int(first.substeps), omega, t_on, t_off, shifted)
    theta0 = np.ascontiguousarray(np.broadcast_to(ref.theta[0], (B, 3)))
    theta_dot0 = np.ascontiguousarray(np.broadcast_to(ref.theta_dot[0], (B, 3)))
    args = (
        _arg(theta0),
        _arg(theta_dot0),
        _arg(ref.theta),
        _arg(ref.theta_ddot),
        _arg(ref.X),
        _arg(stack_params([sc.plant for sc in scenarios], B)),
        _arg(stack_params([sc.model for sc in scenarios], B)),
        _arg(noise_rad),
        rng,
        _arg(np.array([1.0 if sc.feedforward else 0.0 for sc in scenarios])),
        _arg(np.array([sc.disturbance_amplitude for sc in scenarios], dtype=float)),
        dist,
        ts,
        dt,
        int(first.substeps),
        int(first.delay_steps),
        float(first.divergence_threshold_rad),
    )
    return ref, args


_DIST_CACHE: dict[tuple, np.ndarray] = {}


def _disturbance_table(nt, ts, substeps, omega, t_on, t_off, shifted) -> np.ndarray:
    """:func:`disturbance_table_k`, cached per settings (shared by every batch of a path)."""
    key = (nt, ts, substeps, omega.tobytes(), t_on, t_off, shifted)
    out = _DIST_CACHE.get(key)
    if out is None:
        out = disturbance_table_k(nt, ts, substeps, omega, t_on, t_off, shifted)
        if len(_DIST_CACHE) > 8:
            _DIST_CACHE.clear()
        _DIST_CACHE[key] = out
    return out


def batch_arguments(
    scenarios: Sequence, B: int, noise_seeds: Sequence[int] | np.ndarray | int
) -> tuple[JointReference, tuple, tuple]:
    """Check that ``B`` scenarios can share one batch and pack the kernel arguments.

    Returns the shared reference and the simulation kernels' arguments before and after the
    controller slot: ``(theta0, theta_dot0, ref_q, ref_qd, ref_qdd)`` and ``(pv_plant,
    pv_model, noise, ff, amp, omega, t_on, t_off, shifted, ts, substeps, delay_steps,
    threshold)`` (see :func:`pidgym.systems.delta.row.simulate_k`). Used by
    :func:`pidgym.systems.delta.simulate.simulate_delta_scalar` and
    :func:`pidgym.systems.delta.structure_loop.simulate_delta_structure`.

    Raises
    ------
    ConfigError
        When the rows do not share the path or the numerical settings (split the batch).
    """
    _check_shared(scenarios)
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


def _as_rows3(gains: PIDGains, B: int) -> PIDGains:
    """Broadcast gains to ``(B, 3)`` (one gain set per row applied to all three joints)."""

    def b(x):
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            x = x[:, None]
        return np.ascontiguousarray(np.broadcast_to(x, (B, 3)))

    return PIDGains.parallel(b(gains.kp), b(gains.ki), b(gains.kd), b(gains.tf))
