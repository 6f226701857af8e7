"""The exoskeleton problem's tuning goals and model sets (docs/goals.md).

Episode goals are figures of simulated episodes, computed from one batched
:func:`pidgym.systems.exo.simulate_contexts.simulate_contexts` call over every
(candidate, model, test) row. With the tracking error ``e = q_M − q_H`` (rad, converted to
deg), the sample time ``dt`` (s) of the RK4 integration and ``t_k`` the recorded samples
(every ``record_dt``, 1 ms in the ``default`` preset):

* from **every integration sample** (the simulation's accumulators): ``cost`` = eq. (33)
  (rad²), ``rms`` = mean over joints of RMS(e) (deg), ``max_error`` = max over joints and
  time of ``|e|`` (deg), ``iae`` = Σ_joints dt·Σ_k |e_k| (deg·s), ``ise`` = Σ_joints
  dt·Σ_k e_k² (deg²·s), ``peak_u`` = max over joints of the flowing motor current ``|i|`` (A),
  ``peak_torque`` = ``N·k_t`` times it (joint-side motor torque, N·m);
* from the **recorded series** (trapezoidal rule on ``t_k``): ``itae`` = Σ_joints
  ∫ t·|e| dt (deg·s²), ``rms_u`` = √(mean over joints of RMS(i)²) (A), ``rms_torque`` =
  ``N·k_t·rms_u`` (N·m), and the interaction torque ``T = J(q)ᵀ·k_f·(p(q_H) − p(q_M))``
  (N·m; the force the controller regulates to zero, ``J`` at the preset's posture):
  ``interaction_rms`` = √(mean over joints of RMS(T)²), ``interaction_iae`` = Σ_joints
  ∫|T| dt (N·m·s), ``interaction_ise`` = Σ_joints ∫T² dt (N²·m²·s), ``interaction_itae`` =
  Σ_joints ∫ t·|T| dt (N·m·s²), ``interaction_peak`` = max |T| (N·m);
* of the **step test** (``pidgym.metrics.step``): ``overshoot`` (%, of the commanded step) and
  ``settling`` (2 % band, s), the max over both joints.

**Frequency goals** (:data:`FREQUENCY_GOALS`,
:func:`pidgym.systems.exo.frequency_goals.frequency_goal_values`): the
loop-at-a-time figures of :mod:`pidgym.systems.exo.frequency` on the small-signal model of
:mod:`pidgym.systems.exo.linear_model` at each model's posture ``q0`` at rest (limits ignored), the
worse joint (min of the margins and ``wc``, max of ``ms``, ``mt``); a closed loop that is
unstable (both joints closed) has no margin: ``gm*``, ``disk``, ``pm`` ``-inf``, ``delay`` 0,
``ms``, ``mt`` ``+inf``.

A diverged row has every goal NaN (the worst loss, :data:`pidgym.problems.goals.UNDEFINED_LOSS`).
With ``test="both"`` each model's value combines the step and sinusoid tests: the mean for the
integral and RMS goals (so ``cost`` is the tuning cost), the max for the peak goals
(:data:`PEAK_GOALS`).

Model sets vary, around each tuning test's context, the interface stiffness ``kf`` (N/m), the
wrist ``payload`` (kg), the start/hold posture ``q1``, ``q2`` (rad) and the motion
``amplitude`` (a factor on the test's amplitudes); :data:`MODEL_SETS` has the presets.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from pidgym.errors import ConfigError
from pidgym.problems.model_sets import ModelSet

EXO_GOAL_UNITS: dict[str, str] = {
    "cost": "rad²",
    "rms": "deg",
    "max_error": "deg",
    "iae": "deg·s",
    "ise": "deg²·s",
    "itae": "deg·s²",
    "peak_torque": "N·m",
    "rms_torque": "N·m",
    "peak_u": "A",
    "rms_u": "A",
    "overshoot": "%",
    "settling": "s",
    "interaction_rms": "N·m",
    "interaction_iae": "N·m·s",
    "interaction_ise": "N²·m²·s",
    "interaction_itae": "N·m·s²",
    "interaction_peak": "N·m",
    "pm": "deg",
    "gm": "dB",
    "gm_upper": "dB",
    "gm_lower": "dB",
    "ms": "abs",
    "mt": "abs",
    "disk": "abs",
    "wc": "rad/s",
    "delay": "s",
}
"""Goals the exoskeleton computes and their units (module docstring)."""

FREQUENCY_GOALS = ("pm", "gm", "gm_upper", "gm_lower", "ms", "mt", "disk", "wc", "delay")
"""Loop-at-a-time goals of the linearised 2 × 2 torque loop
(:func:`pidgym.systems.exo.frequency_goals.frequency_goal_values`)."""

EXO_GOAL_NAMES = tuple(EXO_GOAL_UNITS)
STEP_GOALS = ("overshoot", "settling")
PEAK_GOALS = ("max_error", "peak_torque", "peak_u", "interaction_peak", *STEP_GOALS)
"""Goals combined over the tests by their max (the others by their mean)."""
INTERACTION_GOALS = tuple(k for k in EXO_GOAL_NAMES if k.startswith("interaction_"))

MODEL_PARAMETERS = ("kf", "payload", "q1", "q2", "amplitude")
"""Model-set parameters: interface stiffness (N/m), wrist payload (kg), start posture of the
shoulder and elbow (rad), factor on the test's motion amplitudes."""

MODEL_SETS: dict[str, ModelSet] = {
    "interface": ModelSet(
        ranges={"kf": (1500.0, 4500.0), "payload": (0.0, 2.0)}, kind="grid", points=3
    ),
    "posture": ModelSet(ranges={"q1": (0.1, 0.5), "q2": (0.5, 1.2)}, kind="grid", points=3),
    "human": ModelSet(
        ranges={
            "kf": (1500.0, 4500.0),
            "payload": (0.0, 2.0),
            "q1": (0.1, 0.5),
            "q2": (0.5, 1.2),
            "amplitude": (0.4, 1.2),
        },
        kind="sample",
        points=8,
        seed=0,
    ),
}
"""Named exoskeleton model sets (ranges of :class:`~pidgym.systems.exo.scenarios.ExoRandomization`:
Schiebl et al. 2025's interface stiffness medians 1.5–4.5 N/mm, payload 0–2 kg, posture in the
comfortable workspace). ``interface``: 3 × 3 grid of ``kf`` × ``payload`` (9 models);
``posture``: 3 × 3 grid of ``q1`` × ``q2``; ``human``: 8 seeded uniform draws of all five
(amplitude factor 0.4–1.2, seed 0)."""


def exo_model_set(value: Any) -> ModelSet | None:
    """A :class:`ModelSet` from a preset name, a mapping or a ModelSet (``None`` -> none).

    Raises
    ------
    ConfigError
        Unknown preset name or parameter (with the valid ones), a range outside physics
        (``kf <= 0``, ``payload < 0``, ``amplitude < 0``).
    """
    if value is None:
        return None
    if isinstance(value, str):
        if value not in MODEL_SETS:
            raise ConfigError(f"model_set {value!r} unknown; valid: {sorted(MODEL_SETS)}")
        return MODEL_SETS[value]
    ms = value if isinstance(value, ModelSet) else ModelSet.from_config(value)
    bad = set(ms.names) - set(MODEL_PARAMETERS)
    if bad:
        raise ConfigError(
            f"exoskeleton model_set parameters {sorted(bad)} unknown; "
            f"valid: {list(MODEL_PARAMETERS)}"
        )
    for name, positive in (("kf", True), ("payload", False), ("amplitude", False)):
        low = float(ms.ranges[name][0]) if name in ms.ranges else 1.0
        if low < 0 or (positive and low == 0):
            bound = "> 0" if positive else ">= 0"
            raise ConfigError(f"model_set range {name}={ms.ranges[name]!r} must be {bound}")
    return ms


def model_contexts(context: Any, models: np.ndarray, names: Sequence[str]) -> list[Any]:
    """One :class:`~pidgym.systems.exo.scenarios.ExoContext` per model row of ``models (k, p)``."""
    out = []
    for row in np.atleast_2d(models):
        v = dict(zip(names, row.tolist(), strict=True))
        q0 = (float(v.get("q1", context.q0[0])), float(v.get("q2", context.q0[1])))
        a = float(v.get("amplitude", 1.0))
        out.append(
            replace(
                context,
                kf=float(v.get("kf", context.kf)),
                payload_kg=float(v.get("payload", context.payload_kg)),
                q0=q0,
                amplitude=(a * context.amplitude[0], a * context.amplitude[1]),
            )
        )
    return out


def _trapz(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Trapezoidal integral over axis 1 of ``y (B, n_rec, 2)``, ``(B, 2)``."""
    dt = np.diff(t)[None, :, None]
    return np.sum(0.5 * (y[:, 1:] + y[:, :-1]) * dt, axis=1)


SERIES_GOALS = frozenset(
    {
        "itae",
        "rms_u",
        "rms_torque",
        "interaction_rms",
        "interaction_iae",
        "interaction_ise",
        "interaction_itae",
        "interaction_peak",
    }
)
"""Goals computed from recorded time series; the others come from the kernel's accumulated
metrics, so a simulation for them records no series (memory flat in the batch size)."""


def series_for(names: Sequence[str]) -> str | None:
    """``series`` argument of :func:`~pidgym.systems.exo.simulate_contexts.simulate_contexts`
    for ``names``: ``"all"`` when a goal needs time series, else ``None`` (the default
    recording)."""
    return "all" if SERIES_GOALS.intersection(names) else None


def interaction_series(res: Any, params: Sequence[Any]) -> np.ndarray:
    """Interaction torque ``(B, n_rec, 2)`` (N·m) of the recorded series, one
    :class:`~pidgym.systems.exo.params.ExoParams` per row (NaN for diverged rows)."""
    from pidgym.systems.exo.robot import interaction_torque

    T = np.full(res.q_m.shape, np.nan)
    groups: dict[int, list[int]] = {}
    for i, p in enumerate(params):
        if not res.diverged[i]:
            groups.setdefault(id(p), []).append(i)
    for rows in groups.values():
        T[rows] = interaction_torque(res.q_h[rows], res.q_m[rows], params[rows[0]])[0]
    return T


def episode_goal_values(
    res: Any, batch: Any, params: Sequence[Any], names: Sequence[str]
) -> dict[str, np.ndarray]:
    """Goal values ``name -> (B,)`` of a simulated batch (module docstring; NaN if diverged).

    Parameters
    ----------
    res : ExoSimResult
        The simulation of ``B`` rows.
    batch : EpisodeBatch
        Its :func:`~pidgym.systems.exo.scenarios.episode_batch` (cost, step metrics).
    params : sequence of ExoParams
        Each row's plant (for ``k_t`` and the interaction torque).
    names : sequence of str
        Goals of :data:`EXO_GOAL_NAMES`.
    """
    deg = np.degrees(1.0)
    kt = np.array([p.kt for p in params])
    t = res.t
    m = batch.metrics
    out: dict[str, np.ndarray] = {}
    T = interaction_series(res, params) if set(names) & set(INTERACTION_GOALS) else None
    for k in names:
        if k == "cost":
            v = batch.cost
        elif k == "rms":
            v = deg * res.rmse.mean(axis=1)
        elif k == "max_error":
            v = deg * res.max_abs.max(axis=1)
        elif k == "iae":
            v = deg * res.dt * res.sum_abs.sum(axis=1)
        elif k == "ise":
            v = deg**2 * res.dt * res.sum_sq.sum(axis=1)
        elif k == "itae":
            v = deg * _trapz(t[None, :, None] * np.abs(res.q_m - res.q_h), t).sum(axis=1)
        elif k == "peak_u":
            v = res.peak_current.max(axis=1)
        elif k == "peak_torque":
            v = kt * res.peak_current.max(axis=1)
        elif k in ("rms_u", "rms_torque"):
            ms = _trapz(res.current**2, t) / (t[-1] - t[0])
            v = np.sqrt(ms.mean(axis=1)) * (kt if k == "rms_torque" else 1.0)
        elif k == "overshoot":
            v = np.max(m["overshoot_pct"], axis=1)
        elif k == "settling":
            v = np.max(m["settling_time_s"], axis=1)
        elif k == "interaction_rms":
            v = np.sqrt((_trapz(T**2, t) / (t[-1] - t[0])).mean(axis=1))
        elif k == "interaction_iae":
            v = _trapz(np.abs(T), t).sum(axis=1)
        elif k == "interaction_ise":
            v = _trapz(T**2, t).sum(axis=1)
        elif k == "interaction_itae":
            v = _trapz(t[None, :, None] * np.abs(T), t).sum(axis=1)
        elif k == "interaction_peak":
            v = np.max(np.abs(T), axis=(1, 2))
        else:
            raise ConfigError(f"exoskeleton goal {k!r} unknown; valid: {list(EXO_GOAL_NAMES)}")
        v = np.asarray(v, dtype=float).copy()
        if k != "cost":
            v[res.diverged] = np.nan
        out[k] = v
    return out


def combine_tests(values: Mapping[str, np.ndarray], n_tests: int) -> dict[str, np.ndarray]:
    """Combine ``(n, k·c)`` columns ordered (model, test) over the ``c`` tests: max for
    :data:`PEAK_GOALS` (NaN-ignoring for the step-only goals), mean for the others;
    returns ``name -> (n, k)``."""
    out = {}
    for name, v in values.items():
        v = np.asarray(v, dtype=float)
        if n_tests == 1:
            out[name] = v
            continue
        r = v.reshape(v.shape[0], -1, n_tests)
        if name in STEP_GOALS:
            with np.errstate(all="ignore"):
                out[name] = np.where(
                    np.isnan(r).all(axis=2), np.nan, np.nanmax(np.nan_to_num(r, nan=-np.inf), 2)
                )
        elif name in PEAK_GOALS:
            out[name] = r.max(axis=2)
        else:
            out[name] = r.mean(axis=2)
    return out


__all__ = [
    "EXO_GOAL_NAMES",
    "EXO_GOAL_UNITS",
    "FREQUENCY_GOALS",
    "INTERACTION_GOALS",
    "MODEL_PARAMETERS",
    "MODEL_SETS",
    "PEAK_GOALS",
    "STEP_GOALS",
    "combine_tests",
    "episode_goal_values",
    "exo_model_set",
    "interaction_series",
    "SERIES_GOALS",
    "series_for",
    "model_contexts",
]
