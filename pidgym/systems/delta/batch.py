"""Packing a batch of Delta scenarios into the closed-loop kernel's inputs.

The rows of one batch must share the path and the numerical settings (:data:`SHARED_FIELDS`,
checked by :func:`check_shared`). :func:`block_inputs` packs the
:class:`~pidgym.systems.delta.block.DeltaBlockInputs` of the row-block kernel (noise drawn in
the kernel); :func:`draw_noise` is the same noise drawn with numpy (the readable reference,
and the values the scheduling observation shows). The joint reference of a scenario
(:func:`reference_for`) and the disturbance table are cached; :func:`as_rows3` broadcasts the
gains to ``(B, 3)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pidgym.controllers.pid import PIDGains
from pidgym.errors import ConfigError
from pidgym.systems.delta.block import DeltaBlockInputs
from pidgym.systems.delta.dispatch import _arg
from pidgym.systems.delta.path import JointReference, Waypoints, joint_reference
from pidgym.systems.delta.rk4 import disturbance_table_k
from pidgym.systems.delta.robot import DeltaParams, stack_params

SHARED_FIELDS = (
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


def check_shared(scenarios: Sequence) -> None:
    """Raise :class:`ConfigError` unless the rows share the path and numerical settings."""
    first = scenarios[0]
    for sc in scenarios[1:]:
        for f in SHARED_FIELDS:
            if getattr(sc, f) != getattr(first, f):
                raise ConfigError(
                    f"rows of one batch must share {f!r} (got {getattr(first, f)!r} and "
                    f"{getattr(sc, f)!r}); split the batch"
                )
        if sc.waypoints is not first.waypoints:
            raise ConfigError("rows of one batch must share the same waypoints; split the batch")


def block_inputs(
    scenarios: Sequence, B: int, noise_seeds: Sequence[int] | np.ndarray | int
) -> tuple[JointReference, DeltaBlockInputs, dict]:
    """Check that ``B`` scenarios can share one batch and pack them for the row-block kernel.

    Returns the shared reference, the :class:`~pidgym.systems.delta.block.DeltaBlockInputs`
    and the scenarios' numerical settings (``ts``, ``dt``, ``substeps``, ``delay_steps``,
    ``threshold``: the fields of :class:`~pidgym.systems.delta.block.DeltaBlockSettings` that
    come from the scenarios). Nothing of size ``T·B`` is allocated (the noise is drawn in the
    kernel from the rows' PCG64 states).

    Raises
    ------
    ConfigError
        When the rows do not share the path or the numerical settings (split the batch).
    """
    from pidgym.systems.delta.noise import pcg64_states

    check_shared(scenarios)
    first = scenarios[0]
    ref = reference_for(first)
    T = len(ref)
    seeds = np.broadcast_to(np.asarray(noise_seeds, dtype=np.int64), (B,))
    noise_rad = np.deg2rad(np.array([float(sc.noise_deg) for sc in scenarios]))
    ts = float(first.ts)
    omega = np.asarray(first.disturbance_omega, dtype=float)
    t_on, t_off = (float(v) for v in first.disturbance_window)
    shifted = first.disturbance_phase == "shifted"
    theta0 = np.ascontiguousarray(np.broadcast_to(ref.theta[0], (B, 3)))
    theta_dot0 = np.ascontiguousarray(np.broadcast_to(ref.theta_dot[0], (B, 3)))
    inp = DeltaBlockInputs(
        theta0=_arg(theta0),
        theta_dot0=_arg(theta_dot0),
        ref_q=_arg(ref.theta),
        ref_qd=_arg(ref.theta_dot),
        ref_qdd=_arg(ref.theta_ddot),
        ref_x=_arg(ref.X),
        pv_plant=_arg(stack_params([sc.plant for sc in scenarios], B)),
        pv_model=_arg(stack_params([sc.model for sc in scenarios], B)),
        noise_rad=_arg(noise_rad),
        rng=pcg64_states(seeds, noise_rad > 0),
        ff=_arg(np.array([1.0 if sc.feedforward else 0.0 for sc in scenarios])),
        amp=_arg(np.array([sc.disturbance_amplitude for sc in scenarios], dtype=float)),
        dist=_disturbance_table(T, ts, int(first.substeps), omega, t_on, t_off, shifted),
    )
    settings = {
        "ts": ts,
        "dt": float(ref.t[1] - ref.t[0]) if T > 1 else 1.0,
        "substeps": int(first.substeps),
        "delay_steps": int(first.delay_steps),
        "threshold": float(first.divergence_threshold_rad),
    }
    return ref, inp, settings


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


def as_rows3(gains: PIDGains, B: int) -> PIDGains:
    """Broadcast gains to ``(B, 3)`` (one gain set per row applied to all three joints)."""

    def b(x):
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            x = x[:, None]
        return np.ascontiguousarray(np.broadcast_to(x, (B, 3)))

    return PIDGains.parallel(b(gains.kp), b(gains.ki), b(gains.kd), b(gains.tf))
