"""The Delta problem's tuning goals and model sets (docs/goals.md).

Frequency goals are figures of the per-joint loop ``L_k(s) = k·C(s)/s²`` (eq. 20), computed
vectorised over the population by :func:`pidgym.systems.delta.monje.monje_evaluate` plus the
balanced disk margin of :func:`disk_margin`. Without a model set ``k = 1`` (the paper's nominal
loop: the CTC cancels its model exactly). Over a model set, each model's plant has inertia
``M(θ)`` and the controller keeps its model ``M̂(θ)``; the computed torque
``τ = M̂ (θ̈_d + u) + ĥ`` gives ``θ̈ = M⁻¹M̂ (θ̈_d + u) + …``, so the loop gain is multiplied by
the eigenvalues ``k_1..3`` of ``M(θ)⁻¹ M̂(θ)`` at a pose θ. They are computed at
:data:`POSE_SAMPLES` waypoints of the path (:func:`pose_indices`), three loops per pose and
model, and the goals' worst case is taken over all of them (a frozen-pose, decoupled
approximation at each pose; the simulation goals have no approximation).

Simulation goals (``rms``, ``iae``, …) simulate every (candidate, model) row in one batched
call of the problem's ``evaluate``: the plant of each model is the scenario's plant with each
mass ``m1, m1j, m2, m3`` multiplied by its factor and payload ``m4`` set.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from pidgym.errors import ConfigError
from pidgym.problems.model_sets import ModelSet
from pidgym.systems.delta.monje import MonjeSpec, monje_evaluate
from pidgym.systems.delta.monje_numpy import _zoom_max

FREQUENCY_GOALS = ("pm", "gm", "gm_upper", "gm_lower", "ms", "mt", "disk", "wc", "delay", "j")
SIMULATION_GOALS = ("cost", "rms", "max_error", "iae", "ise", "peak_torque", "rms_torque")
DELTA_GOAL_NAMES = FREQUENCY_GOALS + SIMULATION_GOALS
MASS_PARAMETERS = ("m1", "m1j", "m2", "m3")

MODEL_SETS = {
    "table-v": ModelSet(
        ranges={"payload": (0.0, 0.5), **{m: (0.8, 1.25) for m in MASS_PARAMETERS}},
        kind="sample",
        points=8,
        seed=0,
        log=MASS_PARAMETERS,
        include_nominal=True,
        nominal={"payload": 0.0, **{m: 1.0 for m in MASS_PARAMETERS}},
    ),
    "table-v-grid": ModelSet(
        ranges={"payload": (0.0, 0.5), **{m: (0.8, 1.25) for m in MASS_PARAMETERS}},
        kind="grid",
        points=2,
        log=MASS_PARAMETERS,
    ),
}
"""Named Delta model sets around the scenario's plant (Table V masses in the robust
scenario): payload 0–0.5 kg, each mass ×0.8–1.25. ``table-v``: the nominal plant plus 8
seeded log-uniform draws (9 models); ``table-v-grid``: the 32 corners."""


def delta_model_set(value: Any) -> ModelSet | None:
    """A :class:`ModelSet` from a preset name, a mapping or a ModelSet (``None`` -> none)."""
    if value is None or isinstance(value, ModelSet):
        return value
    if isinstance(value, str):
        if value not in MODEL_SETS:
            raise ConfigError(f"model_set {value!r} unknown; valid: {sorted(MODEL_SETS)}")
        return MODEL_SETS[value]
    ms = ModelSet.from_config(value)
    bad = set(ms.names) - {"payload", *MASS_PARAMETERS}
    if bad:
        raise ConfigError(
            f"Delta model_set parameters {sorted(bad)} unknown; valid: payload, m1..m3"
        )
    return ms


def model_scenarios(scenario: Any, models: np.ndarray, names: Sequence[str]) -> list[Any]:
    """One scenario per model row: plant masses scaled, payload set (kg)."""
    out = []
    p = scenario.plant
    for row in np.atleast_2d(models):
        v = dict(zip(names, row.tolist(), strict=True))
        plant = replace(
            p,
            **{m: getattr(p, m) * v.get(m, 1.0) for m in MASS_PARAMETERS},
            m4=v.get("payload", p.m4),
        )
        out.append(replace(scenario, plant=plant, name=f"{scenario.name}+model"))
    return out


POSE_SAMPLES = 6
"""Poses of the path at which the loop-gain factors are computed: ``POSE_SAMPLES`` waypoints
evenly spaced by index, the first and the last included (all of them if the path has fewer)."""


def pose_indices(n_waypoints: int, samples: int = POSE_SAMPLES) -> np.ndarray:
    """Indices of the waypoints of :data:`POSE_SAMPLES` (sorted, unique), ``(p,)``."""
    if samples < 1:
        raise ConfigError(f"pose samples must be >= 1, got {samples!r}")
    if n_waypoints <= samples:
        return np.arange(n_waypoints)
    return np.unique(np.round(np.linspace(0, n_waypoints - 1, samples)).astype(int))


def pose_gain_factors(scenario: Any, points: np.ndarray) -> np.ndarray:
    """Sorted eigenvalues ``(p, 3)`` of ``M(θ)⁻¹ M̂(θ̂)`` at Cartesian poses ``points (p, 3)``
    (m): ``θ`` the plant's inverse kinematics, ``θ̂`` the controller model's."""
    from pidgym.systems.delta.robot import ik_k, mass_matrix_k, stack_params

    P = np.atleast_2d(np.asarray(points, dtype=float))
    pp, pm = stack_params(scenario.plant, len(P)), stack_params(scenario.model, len(P))
    M = mass_matrix_k(ik_k(P, pp), pp)
    Mh = mass_matrix_k(ik_k(P, pm), pm)
    return np.sort(np.linalg.eigvals(np.linalg.solve(M, Mh)).real, axis=-1)


def loop_gain_factors(scenarios: Sequence[Any], samples: int = POSE_SAMPLES) -> np.ndarray:
    """Loop-gain factors ``(k, 3·p)`` per scenario: the eigenvalues of ``M(θ)⁻¹ M̂(θ)`` (plant
    vs controller model) at the ``p`` poses of :func:`pose_indices` of the path's waypoints
    (``samples=1``: the first pose only), so a frequency goal's worst case covers the path."""
    out = []
    for sc in scenarios:
        pts = np.asarray(sc.path.points, dtype=float)
        out.append(pose_gain_factors(sc, pts[pose_indices(len(pts), samples)]).ravel())
    return np.array(out)


def disk_margin(kp, ti, td, tf, spec: MonjeSpec) -> np.ndarray:
    """Balanced disk margin ``α = 2 / max_ω |S − T|`` of ``L = C/s²`` per candidate ``(n,)``.

    ``S − T = (1 − L)/(1 + L)``; global maximum on the spec's log grid, refined by a zoom
    search (Seiler, Packard & Gahinet 2020, skew σ = 0; python-control ``disk_margins``).
    Meaningful for closed-loop stable candidates only (else it is a figure of the response).
    """
    kp, ti, td, tf = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (kp, ti, td, tf))
    w = np.geomspace(spec.omega_min, spec.omega_max, spec.n_grid)
    u = np.log(w)

    def f(uu):
        L = _resp(kp, ti, td, tf, np.exp(uu))
        return np.log(np.abs(1.0 - L)) - np.log(np.abs(1.0 + L))

    y = f(np.broadcast_to(u, (kp.size, u.size)))
    i = np.argmax(y, axis=1)
    rows = np.arange(kp.size)
    lo, hi = np.full(kp.size, u[0]), np.full(kp.size, u[-1])
    best, _ = _zoom_max(f, u[i], y[rows, i], u[1] - u[0], lo, hi)
    return 2.0 / np.exp(best)


def _resp(kp, ti, td, tf, w):
    """``L(jω)`` of candidate columns on per-row frequencies ``w (n, m)``."""
    r = np.where(np.isinf(ti), 0.0, 1.0 / ti)[:, None]
    num = (r - td[:, None] * w * w) + 1j * w
    den = (-1j * w**3) * (1.0 + 1j * tf[:, None] * w)
    return kp[:, None] * num / den


def frequency_goal_values(
    kp, ti, td, tf, spec: MonjeSpec, names: Sequence[str], gains: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """Frequency goals ``name -> (n, g)`` of candidates ``(n,)`` over loop gains ``(g,)``
    (default ``[1]``), in the library's units (docs/goals.md)."""
    g = np.array([1.0]) if gains is None else np.asarray(gains, dtype=float).ravel()
    n = np.atleast_1d(kp).shape[0]
    K = (np.asarray(kp, dtype=float)[:, None] * g[None, :]).ravel()
    rep = [np.repeat(np.asarray(a, dtype=float), g.size) for a in (ti, td, tf)]
    fr = monje_evaluate(K, *rep, spec=spec)
    up = np.asarray(fr.gain_margin_upper_db, dtype=float)
    low = -np.asarray(fr.gain_margin_lower_db, dtype=float)
    vals = {
        "pm": fr.phase_margin_deg,
        "gm_upper": up,
        "gm_lower": low,
        "gm": np.minimum(up, low),
        "ms": 10.0 ** (np.asarray(fr.peak_s_db) / 20.0),
        "mt": 10.0 ** (np.asarray(fr.peak_t_db) / 20.0),
        "wc": fr.crossover_rad_s,
        "delay": fr.delay_margin_s,
        "j": fr.flat_phase_j,
    }
    if "disk" in names:
        vals["disk"] = disk_margin(K, *rep, spec)
    unstable = ~np.asarray(fr.stable, dtype=bool)
    out = {}
    for k in names:
        v = np.asarray(vals[k], dtype=float).copy()
        if k in ("gm", "gm_upper", "gm_lower", "disk", "delay"):
            v[unstable] = -np.inf if k != "delay" else 0.0  # an unstable loop has no margin
        out[k] = v.reshape(n, g.size)
    return out


def simulation_goal_values(batch: Any, names: Sequence[str]) -> dict[str, np.ndarray]:
    """Simulation goals ``name -> (rows,)`` from an evaluated Delta batch (NaN if diverged)."""
    m = batch.metrics
    vals = {
        "cost": lambda: batch.cost,
        "rms": lambda: np.mean(m["rms_joint_deg"], axis=1),
        "max_error": lambda: np.max(m["max_joint_deg"], axis=1),
        "iae": lambda: np.sum(m["iae_joint_deg_s"], axis=1),
        "ise": lambda: np.sum(m["ise_joint_deg2_s"], axis=1),
        "peak_torque": lambda: np.max(m["peak_torque_nm"], axis=1),
        "rms_torque": lambda: np.sqrt(np.mean(np.square(m["rms_torque_nm"]), axis=1)),
    }
    return {k: np.asarray(vals[k](), dtype=float) for k in names}


__all__ = [
    "DELTA_GOAL_NAMES",
    "FREQUENCY_GOALS",
    "MODEL_SETS",
    "SIMULATION_GOALS",
    "delta_model_set",
    "disk_margin",
    "frequency_goal_values",
    "POSE_SAMPLES",
    "loop_gain_factors",
    "pose_gain_factors",
    "pose_indices",
    "model_scenarios",
    "simulation_goal_values",
]
