"""The JSON record of one evaluated Delta gain set (what ``pidgym evaluate delta`` writes)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.controllers.pid import PIDGains
from pidgym.problems.batch import EpisodeBatch
from pidgym.systems.delta.monje import VIOLATION_NAMES, sampled_margins
from pidgym.systems.delta.path import Waypoints
from pidgym.systems.delta.scenarios import DeltaScenario
from pidgym.systems.delta.simulate import METRIC_NAMES

TRACKING_KEYS = METRIC_NAMES
"""Tracking metrics of the record, each ``(3,)`` (joints, or x, y, z)."""


def gains_record(g: PIDGains) -> dict[str, float]:
    """Both forms of a scalar gain set."""
    kp, ki, kd, tf = (float(np.ravel(v)[0]) for v in (g.kp, g.ki, g.kd, g.tf))
    return {
        "kp": kp,
        "ti": kp / ki if ki > 0 else math.inf,
        "td": kd / kp,
        "tf": tf,
        "ki": ki,
        "kd": kd,
    }


def sampled_record(g: PIDGains, ts: float) -> dict[str, Any]:
    """Sampled-data margins of the loop at the control period (an error text if undefined)."""
    try:
        return sampled_margins(g, ts=ts)
    except Exception as exc:  # noqa: BLE001 - auxiliary analysis: report, don't fail
        return {"error": str(exc)}


def delta_record(
    g: PIDGains | dict[str, float],
    sc: DeltaScenario,
    seed: int,
    batch: EpisodeBatch,
    i: int = 0,
    sampled: bool = True,
) -> dict[str, Any]:
    """The record of row ``i`` (keys documented in docs/delta.md); undefined metrics are
    ``None`` with a ``<key>_reason``."""
    m = batch.metrics
    reasons = batch.reasons[i]

    def metric(key: str) -> Any:
        return None if key in reasons else m[key][i]

    if "phase_margin_deg" not in m:
        freq: dict[str, Any] | None = None
    else:
        freq = frequency_record(m, i)
    if sampled and freq is not None and isinstance(g, PIDGains):
        freq["sampled_data"] = sampled_record(g, sc.ts)
    metrics = {k: metric(k) for k in TRACKING_KEYS}
    rec: dict[str, Any] = {
        "gains": gains_record(g) if isinstance(g, PIDGains) else dict(g),
        "scenario": sc.describe(),
        "seed": int(seed),
        "cost": float(batch.cost[i]),
        "diverged": bool(batch.diverged[i]),
        "frequency": freq,
        "metrics": metrics,
    }
    if freq is None:
        rec["frequency_reason"] = reasons.get("frequency", "frequency figures not computed")
    for k, why in reasons.items():
        if k in metrics:
            rec["metrics"][f"{k}_reason"] = why
    if batch.diverged[i]:
        rec["diverged_at_s"] = float(m["t_diverged_s"][i])
    return rec


def frequency_record(m: dict[str, Any], i: int) -> dict[str, Any]:
    """The frequency block of row ``i`` of a batch's metrics."""
    return {
        "phase_margin_deg": m["phase_margin_deg"][i],
        "crossover_rad_s": m["crossover_rad_s"][i],
        "max_t_db": m["max_t_db"][i],
        "max_s_db": m["max_s_db"][i],
        "flat_phase_j": m["flat_phase_j"][i],
        "gain_margin_db": m["gain_margin_db"][i],
        "delay_margin_s": m["delay_margin_s"][i],
        "violations": {
            n: float(v) for n, v in zip(VIOLATION_NAMES, m["violations"][i], strict=True)
        },
        "feasible": bool(m["frequency_feasible"][i]),
    }


def waypoints_option(waypoints: Any) -> Any:
    """JSON form of the ``waypoints`` option (a path, ``None`` or the array's rows)."""
    if waypoints is None or isinstance(waypoints, str):
        return waypoints
    if isinstance(waypoints, Path):
        return str(waypoints)
    if isinstance(waypoints, Waypoints):
        return np.column_stack([waypoints.times, waypoints.points]).tolist()
    return np.asarray(waypoints, dtype=float).tolist()
