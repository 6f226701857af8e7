"""The Delta robot's episode: gain space, batched simulation, metrics and the episode cost.

This module holds the **one episode-cost function** of the Delta robot, which
:class:`pidgym.systems.delta.problem.DeltaProblem` evaluates for the optimisers, the Gymnasium
environments and the RL baseline alike.

Episode cost (:func:`delta_episode_cost`)
-----------------------------------------
``cost = mean over the three joints of the RMS joint tracking error in degrees`` over the whole
trajectory at the control samples (the "RMS joint error" of the paper's Tables IV/VI averaged
over θ1..θ3). Alternatives: ``"rms_cartesian_mm"`` (mean Cartesian RMS over x, y, z, mm) and
``"ise_joint"`` (sum of the joints' ISE in deg²·s). A run that diverges (``|θd − θ| >`` the
scenario's threshold, or a non-finite state) is stopped and costs
``DIVERGED_COST + DIVERGED_COST · (1 − t_div / t_end)`` — always finite, always worse than any
run that did not diverge (their cost is below the threshold, 28.6° by default), and worse the
earlier it diverged, which gives optimisers a slope out of the unstable region.

Gain parametrisation
--------------------
Standard form (eq. 22), one gain set shared by the three joints (as the paper tunes it):
``(kp, ti, td)`` with ``Tf`` from eq. 23 (``tf="eq23"``, the default), or ``(kp, ti, td, tf)``
(``tf="free"``); all log-scaled over :data:`DELTA_BOUNDS` (docs/delta.md).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from pidgym.controllers.pid import PIDGains, tf_eq23
from pidgym.errors import ConfigError
from pidgym.metrics import tracking
from pidgym.optimizers.space import SearchSpace
from pidgym.problems.batch import EpisodeBatch
from pidgym.systems.delta.batch import SHARED_FIELDS
from pidgym.systems.delta.monje import VIOLATION_NAMES, MonjeSpec, monje_evaluate
from pidgym.systems.delta.robot import fk_k, stack_params
from pidgym.systems.delta.scenarios import DeltaScenario
from pidgym.systems.delta.simulate import DeltaRun, simulate_delta

DELTA_BOUNDS: dict[str, tuple[float, float]] = {
    "kp": (1.0, 1e4),
    "ti": (1e-2, 2e3),
    "td": (1e-4, 1.0),
    "tf": (1e-5, 0.1),
}
"""Log-scaled search box of the standard-form gains (Kp in 1/s², Ti, Td, Tf in s)."""

DIVERGED_COST = 1000.0
"""Base penalty (in cost units) of a diverged run; see the module docstring."""

COSTS = ("rms_joint_deg", "rms_cartesian_mm", "ise_joint")

DEFAULT_SPEC = MonjeSpec()
"""The paper's frequency specifications (a)-(e), used for the figures reported per episode."""


def delta_space(tf: Literal["eq23", "free"] = "eq23") -> SearchSpace:
    """The standard-form gain space ``(kp, ti, td)``, or ``(kp, ti, td, tf)`` with ``tf="free"``."""
    if tf not in ("eq23", "free"):
        raise ConfigError(f"tf must be 'eq23' or 'free', got {tf!r}")
    names = ["kp", "ti", "td"] + (["tf"] if tf == "free" else [])
    return SearchSpace(
        [DELTA_BOUNDS[n][0] for n in names], [DELTA_BOUNDS[n][1] for n in names], names, log=True
    )


def gains_from_vectors(x: np.ndarray) -> PIDGains:
    """Gain rows (kp, ti, td) ``(n, 3)`` or (kp, ti, td, tf) ``(n, 4)`` -> ``(n,)`` PIDGains."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    tf = x[:, 3] if x.shape[1] == 4 else tf_eq23(x[:, 1], x[:, 2])
    return PIDGains.standard(x[:, 0], x[:, 1], x[:, 2], tf)


@dataclass(frozen=True)
class DeltaRandomization:
    """Per-episode scenario randomisation ranges (used when ``randomize=True``).

    Attributes
    ----------
    payload_kg : (float, float)
        Plant payload ``m4`` drawn uniformly (the controller's model keeps its own ``m4``).
    mass_scale : (float, float)
        Each of the plant's ``m1, m1j, m2, m3`` multiplied by an independent uniform factor.
    """

    payload_kg: tuple[float, float] = (0.0, 0.5)
    mass_scale: tuple[float, float] = (0.8, 1.25)


OBS_NAMES = (
    "payload_kg",
    "m1_ratio",
    "m1j_ratio",
    "m2_ratio",
    "m3_ratio",
    "noise_deg",
    "disturbance_nm_1",
    "disturbance_nm_2",
    "disturbance_nm_3",
    "feedforward",
)
"""Observation vector: the plant payload, plant/model mass ratios, noise and disturbance levels."""


def joint_errors_deg(run: DeltaRun) -> np.ndarray:
    """Joint tracking errors ``θd − θ`` in degrees, ``(B, T, 3)`` (NaN after divergence)."""
    return np.rad2deg(run.reference.theta[None, :, :] - run.theta)


def cartesian_errors_mm(run: DeltaRun, scenarios: Sequence[DeltaScenario]) -> np.ndarray:
    """Cartesian tracking errors ``Xd − FK(θ)`` in mm, ``(B, T, 3)``, FK with each row's plant."""
    ref = run.reference
    B, T, _ = run.theta.shape
    pv = stack_params([sc.plant for sc in scenarios], B)
    finite = np.isfinite(run.theta)
    theta_flat = np.where(finite, run.theta, ref.theta[None]).reshape(B * T, 3)
    X = fk_k(np.ascontiguousarray(theta_flat), np.repeat(pv, T, axis=0)).reshape(B, T, 3)
    return np.where(finite, 1e3 * (ref.X[None, :, :] - X), np.nan)


def numpy_tracking_metrics(run: DeltaRun, scenarios: Sequence[DeltaScenario]) -> dict:
    """The tracking metrics of :func:`episode_metrics`, written plainly with numpy.

    The readable reference of the compiled one-pass kernel
    (:meth:`pidgym.systems.delta.run.DeltaRun.tracking_metrics`); the tests check both agree.
    """
    ref = run.reference
    T = run.theta.shape[1]
    valid = run.valid
    dt = float(ref.t[1] - ref.t[0]) if T > 1 else 1.0
    err_deg = joint_errors_deg(run)
    err_mm = cartesian_errors_mm(run, scenarios)
    return {
        "rms_joint_deg": tracking.rms(err_deg, valid),
        "max_joint_deg": tracking.max_abs(err_deg, valid),
        "rms_cartesian_mm": tracking.rms(err_mm, valid),
        "max_cartesian_mm": tracking.max_abs(err_mm, valid),
        "iae_joint_deg_s": tracking.iae(err_deg, dt, valid),
        "ise_joint_deg2_s": tracking.ise(err_deg, dt, valid),
        "peak_torque_nm": tracking.max_abs(run.tau, valid),
        "rms_torque_nm": tracking.rms(run.tau, valid),
    }


def episode_metrics(
    run: DeltaRun, scenarios: Sequence[DeltaScenario], method: str = "compiled"
) -> tuple[dict, list]:
    """Metrics of a batch of runs and the per-row reasons for undefined ones.

    Keys (all ``(B, 3)`` unless noted): ``rms_joint_deg``, ``max_joint_deg``,
    ``rms_cartesian_mm``, ``max_cartesian_mm`` (x, y, z), ``iae_joint_deg_s``,
    ``ise_joint_deg2_s``, ``peak_torque_nm``, ``rms_torque_nm``; ``t_diverged_s`` (B,).
    Rows that diverged get NaN metrics (reason "diverged at t = … s").

    ``method="compiled"`` (default) takes the metrics the simulation kernel accumulated
    (``run.metrics``) or, for runs that carry only time series, computes them in one compiled
    pass over the logs; ``"numpy"`` uses :func:`numpy_tracking_metrics` (same values, several
    times slower; needs the time series).
    """
    ref = run.reference
    B = run.n_rows
    T = len(ref)
    if method == "compiled" and run.metrics is not None:
        metrics = dict(run.metrics)
    elif method == "compiled":
        metrics = dict(run.tracking_metrics(stack_params([sc.plant for sc in scenarios], B)))
    elif method == "numpy":
        metrics = numpy_tracking_metrics(run, scenarios)
    else:
        raise ConfigError(f"unknown metrics method {method!r}; valid: 'compiled', 'numpy'")
    metrics = {k: np.array(v, dtype=float, copy=True) for k, v in metrics.items()}
    t_div = np.where(run.diverged, ref.t[np.clip(run.div_step, 0, T - 1)], np.nan)
    metrics["t_diverged_s"] = t_div
    reasons: list[dict[str, str]] = []
    for i in range(B):
        r: dict[str, str] = {}
        if run.diverged[i]:
            why = f"diverged at t = {t_div[i]:.4g} s"
            for k in metrics:
                if k != "t_diverged_s":
                    metrics[k][i] = np.nan
                    r[k] = why
        else:
            r["t_diverged_s"] = "did not diverge"
        reasons.append(r)
    return metrics, reasons


def delta_episode_cost(
    metrics: Mapping[str, np.ndarray], t_end: float, cost: str = "rms_joint_deg"
) -> np.ndarray:
    """The Delta episode cost ``(B,)`` from :func:`episode_metrics` (module docstring)."""
    if cost == "rms_joint_deg":
        c = np.mean(metrics["rms_joint_deg"], axis=1)
    elif cost == "rms_cartesian_mm":
        c = np.mean(metrics["rms_cartesian_mm"], axis=1)
    elif cost == "ise_joint":
        c = np.sum(metrics["ise_joint_deg2_s"], axis=1)
    else:
        raise ConfigError(f"unknown cost {cost!r}; valid: {COSTS}")
    t_div = metrics["t_diverged_s"]
    diverged = np.isfinite(t_div)
    frac = np.where(diverged, np.clip(t_div / t_end, 0.0, 1.0), 1.0)
    return np.where(diverged | ~np.isfinite(c), DIVERGED_COST * (2.0 - frac), c)


def _group_key(sc: DeltaScenario) -> tuple:
    return tuple(getattr(sc, f) for f in SHARED_FIELDS) + (id(sc.waypoints),)


def evaluate_delta(
    gains: PIDGains,
    contexts: Sequence[DeltaScenario],
    noise_seeds: np.ndarray,
    cost: str = "rms_joint_deg",
    spec: MonjeSpec | None = DEFAULT_SPEC,
    keep_series: bool = False,
) -> EpisodeBatch:
    """Simulate ``n`` gain sets ``(n,)`` of the filtered PID in their scenarios and score them.

    Rows sharing the path and numerical settings are simulated in one batched kernel call,
    which also accumulates the metrics and draws the noise, so nothing ``(n, T, 3)`` is
    allocated unless ``keep_series=True`` keeps the time series (``extra["runs"]``, for plots).
    """
    n = len(contexts)
    kp = np.broadcast_to(gains.kp, (n,))
    ki = np.broadcast_to(gains.ki, (n,))
    kd = np.broadcast_to(gains.kd, (n,))
    tf = np.broadcast_to(gains.tf, (n,))

    def simulate(idx: list[int], scs: list[DeltaScenario], seeds: np.ndarray) -> DeltaRun:
        g = PIDGains.parallel(kp[idx], ki[idx], kd[idx], tf[idx])
        return simulate_delta(g, scs, seeds, series=keep_series)

    def frequency():
        g = PIDGains.parallel(kp, ki, kd, tf)
        return monje_evaluate(g.kp, g.ti, g.td, g.tf, spec=spec)

    return score_runs(
        simulate, contexts, noise_seeds, cost, frequency if spec is not None else None, keep_series
    )


def evaluate_delta_structure(
    structure: Any,
    P: np.ndarray,
    contexts: Sequence[DeltaScenario],
    noise_seeds: np.ndarray,
    cost: str = "rms_joint_deg",
    spec: MonjeSpec | None = DEFAULT_SPEC,
    keep_series: bool = False,
) -> EpisodeBatch:
    """As :func:`evaluate_delta` for any controller structure (``pidgym.controllers``) with
    parameter rows ``P (n, k)``; the frequency figures from the structure's own ``C(jω)``
    (:func:`pidgym.systems.delta.monje_structures.monje_evaluate_structure`)."""
    from pidgym.systems.delta.monje_structures import monje_evaluate_structure
    from pidgym.systems.delta.simulate import simulate_delta_structure

    P = np.atleast_2d(np.asarray(P, dtype=float))

    def simulate(idx: list[int], scs: list[DeltaScenario], seeds: np.ndarray) -> DeltaRun:
        return simulate_delta_structure(structure, P[idx], scs, seeds, series=keep_series)

    def frequency():
        return monje_evaluate_structure(structure, P, spec, float(contexts[0].ts))

    freq = frequency if spec is not None else None
    return score_runs(simulate, contexts, noise_seeds, cost, freq, keep_series)


FREQUENCY_KEYS = (
    "phase_margin_deg",
    "crossover_rad_s",
    "max_t_db",
    "max_s_db",
    "flat_phase_j",
    "gain_margin_db",
    "delay_margin_s",
    "violations",
)


def score_runs(
    simulate: Any,
    contexts: Sequence[DeltaScenario],
    noise_seeds: np.ndarray,
    cost: str,
    frequency: Any,
    keep_series: bool,
) -> EpisodeBatch:
    """Simulate row groups with ``simulate(idx, scenarios, seeds) -> DeltaRun`` and score them:
    metrics, episode cost, and (``frequency() -> MonjeResult``) the frequency figures."""
    n = len(contexts)
    noise_seeds = np.asarray(noise_seeds)
    groups: dict[tuple, list[int]] = {}
    for i, sc in enumerate(contexts):
        groups.setdefault(_group_key(sc), []).append(i)
    metrics: dict[str, np.ndarray] = {}
    reasons: list[dict[str, str]] = [{} for _ in range(n)]
    cost_arr = np.empty(n)
    runs = []
    for idx in groups.values():
        scs = [contexts[i] for i in idx]
        run = simulate(idx, scs, noise_seeds[idx])
        m, r = episode_metrics(run, scs)
        t_end = float(run.reference.t[-1])
        cost_arr[idx] = delta_episode_cost(m, t_end, cost)
        for k, v in m.items():
            if k not in metrics:
                metrics[k] = np.full((n,) + v.shape[1:], np.nan)
            metrics[k][idx] = v
        for j, i in enumerate(idx):
            reasons[i] = r[j]
        runs.append((idx, run))
    diverged = np.isfinite(metrics["t_diverged_s"])
    if frequency is not None:
        fr = frequency()
        for key in FREQUENCY_KEYS:
            metrics[key] = np.asarray(getattr(fr, key))
        metrics["frequency_feasible"] = fr.feasible
    extra: dict[str, Any] = {"violation_names": VIOLATION_NAMES}
    if keep_series:
        extra["runs"] = runs
    return EpisodeBatch(
        cost=cost_arr, diverged=diverged, metrics=metrics, reasons=reasons, extra=extra
    )
