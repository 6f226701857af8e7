"""Run the exoskeleton simulation for a list of scenario contexts (one per gain row)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pidgym.errors import ConfigError
from pidgym.systems.exo.human_pack import HumanMotion
from pidgym.systems.exo.linear_law import ExoLaw
from pidgym.systems.exo.pid import ExoPIDConfig
from pidgym.systems.exo.robot import ExoParams, with_payload
from pidgym.systems.exo.scenarios import ExoContext, ExoPreset
from pidgym.systems.exo.simulate import ExoSimResult, simulate_exo


def params_for(preset: ExoPreset, context: ExoContext) -> ExoParams:
    """Plant parameters of ``context`` (payload and interface stiffness applied)."""
    base = preset.params if context.kf == preset.params.kf else preset.params.replace(kf=context.kf)
    return with_payload(base, context.payload_kg)


def simulate_contexts(
    preset: ExoPreset,
    gains: np.ndarray | None,
    contexts: Sequence[ExoContext],
    *,
    series: str | None = None,
    controller: ExoPIDConfig | None = None,
    law: ExoLaw | None = None,
) -> ExoSimResult:
    """Simulate checked gains ``(n, 6)`` on ``contexts`` (one per row) in one batched call.

    ``controller`` (default the preset's) and ``law`` (a discrete law per row instead of the
    PID, ``gains`` then ``None``) as for :func:`pidgym.systems.exo.simulate.simulate_exo`.

    ``series`` (see :func:`pidgym.systems.exo.simulate.simulate_exo`): default ``"q_m"`` when a
    context is a step test (its overshoot, rise and settling times need the robot angles), else
    ``"none"``: only the accumulated metrics, memory flat in ``n``. A time series that was not
    recorded (e.g. ``q_h``, ``current`` for figures) is re-simulated on first access.
    """
    if series is None:
        series = "q_m" if any(c.test == "step" for c in contexts) else "none"
    n = law.n if gains is None and law is not None else gains.shape[0]
    if len(contexts) != n:
        raise ConfigError(f"got {len(contexts)} contexts for {n} gain rows")
    cache: dict[int, tuple[ExoParams, HumanMotion]] = {}
    params, motions = [], []
    for c in contexts:
        if id(c) not in cache:
            cache[id(c)] = (params_for(preset, c), c.motion())
        pp, mm = cache[id(c)]
        params.append(pp)
        motions.append(mm)
    return simulate_exo(
        gains,
        params,
        preset.controller if controller is None else controller,
        motions,
        t_end=preset.t_end,
        dt=preset.dt,
        record_dt=preset.record_dt,
        err_lim=preset.err_lim,
        vel_lim=preset.vel_lim,
        series=series,
        law=law,
    )
