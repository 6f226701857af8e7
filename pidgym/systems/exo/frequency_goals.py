"""Frequency goals of the exoskeleton problem: worst joint of the loop-at-a-time figures.

Definitions in docs/goals.md ("Exoskeleton frequency goals") and
:mod:`pidgym.systems.exo.frequency`; the model is :mod:`pidgym.systems.exo.linear_model`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from pidgym.errors import ConfigError
from pidgym.systems.exo.frequency import exo_loop_figures
from pidgym.systems.exo.goals import FREQUENCY_GOALS
from pidgym.systems.exo.linear_model import linearize_exo

_WORST_IS_MAX = ("ms", "mt")


def frequency_goal_values(
    gains: np.ndarray,
    params: Sequence[Any],
    q0: np.ndarray,
    config: Any,
    names: Sequence[str],
    structure: Any = None,
) -> dict[str, np.ndarray]:
    """Frequency goals ``name -> (n, k)`` of candidates ``gains (n, 6)`` on ``k`` models.

    Parameters
    ----------
    gains : ndarray, shape (n, 6) or (n, dim)
        PID gains, or the parameter rows of ``structure``.
    params : sequence of k ExoParams
        The models' plants (payload and ``kf`` applied).
    q0 : ndarray, shape (k, 2)
        Their postures at rest, rad.
    config : ExoPIDConfig
        The PID's configuration (continuous), or the structure's (its sign).
    names : sequence of str
        Goals of :data:`FREQUENCY_GOALS`.
    structure : ExoStructure, optional
        A controller structure per joint (its own ``C(jω)``, :func:`~pidgym.systems.exo.
        frequency.exo_loop_figures`).
    """
    lin = linearize_exo(list(params), q0)
    figs = exo_loop_figures(gains, lin, config, structure=structure)
    lower = -figs.gm_lower_db  # positive: the gain reduction before instability (+inf: none)
    per_joint = {
        "pm": figs.pm,
        "gm_upper": figs.gm_upper_db,
        "gm_lower": lower,
        "gm": np.minimum(figs.gm_upper_db, lower),
        "ms": figs.ms,
        "mt": figs.mt,
        "disk": figs.disk,
        "wc": figs.wc,
        "delay": figs.delay,
    }
    unstable = ~figs.stable
    out = {}
    for k in names:
        if k not in per_joint:
            raise ConfigError(f"exoskeleton frequency goal {k!r} unknown; valid: {FREQUENCY_GOALS}")
        v = per_joint[k]
        v = np.max(v, axis=2) if k in _WORST_IS_MAX else np.min(v, axis=2)
        if k in _WORST_IS_MAX:
            v[unstable] = np.inf
        elif k == "delay":
            v[unstable] = 0.0
        elif k != "wc":
            v[unstable] = -np.inf
        out[k] = v
    return out


__all__ = ["frequency_goal_values"]
