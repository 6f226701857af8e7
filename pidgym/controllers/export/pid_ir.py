"""The filtered PID of eq. 22 as a :class:`~pidgym.controllers.export.model.DiscreteController`.

The matrices come from :func:`pidgym.controllers.pid.discretize` (one implementation of the
formulas); the anti-windup is the simulation's conditional integration of ``I`` on the joint
torque (:func:`pidgym.systems.delta.block.run_blocks_k`).
"""

from __future__ import annotations

import math

import numpy as np

from pidgym.controllers.export.antiwindup import AntiWindup
from pidgym.controllers.export.model import DiscreteController
from pidgym.controllers.pid import DEFAULT_METHOD, PIDGains, discretize
from pidgym.errors import ConfigError, ShapeError

__all__ = ["pid_controller"]


def pid_controller(
    gains: PIDGains,
    ts: float = 1e-3,
    method: str = DEFAULT_METHOD,
    *,
    n_channels: int = 3,
    torque_limit: float | None = None,
    name: str = "pidgym_pid",
) -> DiscreteController:
    """The filtered PID of eq. 22 as discretised by :func:`pidgym.controllers.pid.discretize`.

    Parameters
    ----------
    gains : PIDGains
        Scalars (same gains on every channel) or ``(n_channels,)``.
    ts : float
        Control period (s), default 1 ms.
    method : {"tustin", "zoh", "forward_euler"}
        Discretisation.
    n_channels : int
        Channels when the gains are scalars (3 joints).
    torque_limit : float, optional
        Symmetric joint torque limit (N·m) of the robot. The anti-windup is then the
        simulation's conditional integration of ``I`` on the torque reported after each
        step (``signal="external"``); ``None`` keeps the rule with infinite limits (it
        never triggers, as in the simulation).
    name : str
        Prefix of the generated symbols.
    """
    shape = np.shape(gains.kp) if isinstance(gains, PIDGains) else None
    if shape is not None and len(shape) > 1:
        raise ShapeError(f"gains must be scalars or (n_channels,), got shape {shape}; "
                         "export one row of a batch at a time")  # fmt: skip
    nch = shape[0] if shape else int(n_channels)
    ad, bd, cd, dd = discretize(gains, ts, method).state_space()
    lim = math.inf if torque_limit is None else float(torque_limit)
    if not lim > 0:
        raise ConfigError(f"torque_limit must be > 0 N·m or None, got {torque_limit!r}")
    std = gains.as_standard()
    return DiscreteController.from_state_space(
        np.broadcast_to(ad, (nch, 2, 2)),
        np.broadcast_to(bd, (nch, 2, 1)),
        np.broadcast_to(cd, (nch, 1, 2)),
        np.broadcast_to(dd, (nch, 1, 1)),
        ts,
        method=method,
        anti_windup=AntiWindup("conditional", (1,), "external", -lim, lim, 1.0, 0.0),
        name=name,
        input_names=("e: joint error theta_d - theta_measured (rad)",),
        state_names=("e_f: filtered error (rad)", "I: integral of e_f (rad*s)"),
        output_name="u: PID part of the CTC input, eq. 21 (rad/s^2)",
        notes=(
            "Filtered PID C(s) = (Kp + Ki/s + Kd s)/(Tf s + 1) of eq. 22 (standard form "
            "Kp (1 + 1/(Ti s) + Td s)/(Tf s + 1)), realised on x = [e_f, I] and "
            f"discretised with {method!r} at ts = {float(ts)!r} s.",
            "Anti-windup: conditional integration of I on the joint torque tau of the "
            "computed-torque law (eq. 18); report the unsaturated tau after every step.",
        ),
        source={
            "structure": "pid_eq22",
            "gains_parallel": {k: np.asarray(v).tolist() for k, v in gains.as_dict().items()},
            "gains_standard": {k: np.asarray(v).tolist() for k, v in std.items()},
            "torque_limit_nm": None if torque_limit is None else float(torque_limit),
        },
    )
