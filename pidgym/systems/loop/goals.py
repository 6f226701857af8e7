"""Tuning goals and model sets of user loops (:mod:`pidgym.problems.goals` on a LoopSpec).

Goal values come from :func:`pidgym.systems.loop.evaluate.evaluate_loop` (continuous loop by
default, the sampled-data loop with the spec's ``sampled``); a goal's unit is the library's
(`docs/goals.md`), the response goals are in the plant's own output units.

Model sets (``model_set`` option) vary the spec's LTI plant by
``gain`` (factor on the static gain: ``C``, ``D`` scaled), ``time_scale`` (factor on every time
constant: ``P(s) -> P(τ s)``, i.e. ``A/τ``, ``B/τ``) and ``delay`` (the input dead time, s);
every candidate × model runs in one batched :func:`evaluate_loop` call (one plant per row).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from pidgym.analysis.lti import LTIPlant
from pidgym.errors import ConfigError
from pidgym.problems.model_sets import ModelSet
from pidgym.systems.loop.evaluate import evaluate_loop
from pidgym.systems.loop.spec import LoopSpec

LOOP_GOAL_METRICS: dict[str, str] = {
    "pm": "phase_margin_deg",
    "gm": "gain_margin_db",
    "gm_upper": "gm_upper_db",
    "gm_lower": "gm_lower_db",
    "ms": "ms",
    "mt": "mt",
    "disk": "disk_margin",
    "wc": "crossover_rad_s",
    "noise_gain": "noise_gain",
    "iae": "iae",
    "ise": "ise",
    "itae": "itae",
    "overshoot": "overshoot_pct",
    "settling": "settling_time_s",
    "peak_u": "peak_u",
    "rms_u": "rms_u",
    "tv_u": "tv_u",
}
"""Goal name -> the :func:`evaluate_loop` metric it reads (plus ``cost``, the objective)."""

LOOP_GOAL_NAMES = (*LOOP_GOAL_METRICS, "cost")

MODEL_PARAMETERS = ("gain", "time_scale", "delay")


def loop_model_set(value: Any) -> ModelSet | None:
    """A :class:`ModelSet` over :data:`MODEL_PARAMETERS` from a mapping or a ModelSet."""
    if value is None or isinstance(value, ModelSet):
        ms = value
    elif isinstance(value, Mapping):
        ms = ModelSet.from_config(value)
    else:
        raise ConfigError(
            f"loop model_set must be a mapping {{ranges: {{gain: [lo, hi], ...}}, kind, points}}, "
            f"got {value!r}"
        )
    if ms is not None:
        bad = set(ms.names) - set(MODEL_PARAMETERS)
        if bad:
            raise ConfigError(
                f"loop model_set parameters {sorted(bad)} unknown; valid: {list(MODEL_PARAMETERS)}"
            )
    return ms


def model_plants(plant: LTIPlant, models: np.ndarray, names: Sequence[str]) -> list[LTIPlant]:
    """One plant per model row (gain and time-scale factors, dead time in s)."""
    if plant.is_discrete:
        raise ConfigError("model sets need a continuous plant")
    out = []
    for row in np.atleast_2d(models):
        v = dict(zip(names, row.tolist(), strict=True))
        k, tau = float(v.get("gain", 1.0)), float(v.get("time_scale", 1.0))
        if tau <= 0 or v.get("delay", 0.0) < 0:
            raise ConfigError(f"model {v}: time_scale must be > 0 and delay >= 0")
        out.append(
            replace(
                plant,
                A=plant.A / tau,
                B=plant.B / tau,
                C=plant.C * k,
                D=plant.D * k,
                delay=float(v.get("delay", plant.delay)),
            )
        )
    return out


def loop_goal_values(
    spec: LoopSpec,
    X: np.ndarray,
    names: Sequence[str],
    model_set: ModelSet | None,
    noise_seeds: np.ndarray | None,
) -> dict[str, np.ndarray]:
    """Goals ``name -> (n, k)`` over the ``k`` models (``k = 1`` without a model set)."""
    n = X.shape[0]
    if model_set is None:
        plants = None
        k = 1
        rows = X
        seeds = noise_seeds
    else:
        if spec.plant is None:
            raise ConfigError("model sets need an LTI plant (the spec has a nonlinear model)")
        models = model_set.draw()
        variants = model_plants(spec.plant, models, model_set.names)
        k = len(variants)
        rows = np.tile(X, (k, 1))
        plants = [p for p in variants for _ in range(n)]
        seeds = None if noise_seeds is None else np.tile(noise_seeds, k)
    r = evaluate_loop(spec, rows, seeds, plants=plants, full=True)
    out: dict[str, np.ndarray] = {}
    for name in names:
        v = r["cost"] if name == "cost" else r["metrics"][LOOP_GOAL_METRICS[name]]
        out[name] = np.asarray(v, dtype=float).reshape(k, n).T
    return out
