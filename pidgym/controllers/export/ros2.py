"""ros2_control writer: a ``control_toolbox``-style PID parameter YAML.

``control_toolbox::PidROS`` (ros-controls/control_toolbox, ``src/pid_ros.cpp``, 2025) reads,
under a prefix per joint, the doubles ``p``, ``i``, ``d``, ``i_clamp_max``, ``i_clamp_min``,
``u_clamp_max``, ``u_clamp_min``, ``tracking_time_constant``, the booleans ``antiwindup``,
``saturation``, ``save_i_term`` and the string ``antiwindup_strategy`` (``"none"``,
``"back_calculation"``, ``"conditional_integration"``). Its PID is
``command = p e + i_term + d (e - e_last)/dt`` with ``i_term += i e dt`` (control_toolbox
documentation, ``doc/control_toolbox.md``).

Only the continuous parallel gains of eq. 22 carry over (``p = Kp``, ``i = Ki``, ``d = Kd``);
the YAML says in comments what it cannot represent (the filter ``1/(Tf s + 1)``, the
discretisation, the anti-windup signal). The file is therefore an approximation of the tuned
controller, unlike the C, Python and JSON exports, which are exact.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.controllers.export.model import DiscreteController
from pidgym.errors import ConfigError
from pidgym.jsonio import atomic_write_text

__all__ = ["ros2_yaml", "write_ros2"]

_BIG = sys.float_info.max  # stands for "unlimited": PidROS parameters must be finite doubles


def _num(x: float) -> str:
    x = float(x)
    if not np.isfinite(x):
        return repr(_BIG if x > 0 else -_BIG)
    return repr(x)


def _per_channel(d: dict[str, Any], key: str, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(d[key], dtype=float), (n,))


def ros2_yaml(
    ctrl: DiscreteController,
    joint_names: Sequence[str] | None = None,
    node: str = "controller",
    prefix: str = "gains",
) -> str:
    """Text of the YAML (``node: ros__parameters: prefix: <joint>: {p, i, d, ...}``).

    Raises
    ------
    ConfigError
        If ``ctrl`` was not built by
        :func:`~pidgym.controllers.export.pid_ir.pid_controller` (a general state-space
        controller has no PID gains), or ``joint_names`` has the wrong length.
    """
    src = ctrl.source
    if src.get("structure") != "pid_eq22":
        what = f"structure {src['structure']!r}" if "structure" in src else "this controller"
        raise ConfigError(
            f"the ros2 format describes a PID and {what} has no control_toolbox equivalent: "
            "export it as c, python or json (or build a PID with "
            "pidgym.controllers.export.pid_controller)"
        )
    n = ctrl.n_channels
    names = list(joint_names) if joint_names is not None else [f"joint_{i + 1}" for i in range(n)]
    if len(names) != n:
        raise ConfigError(f"joint_names has {len(names)} names for {n} channels")
    gp = src["gains_parallel"]
    kp, ki, kd, tf = (_per_channel(gp, k, n) for k in ("kp", "ki", "kd", "tf"))
    aw = ctrl.anti_windup
    strategy = {"none": "none", "conditional": "conditional_integration",
                "back_calculation": "back_calculation"}[aw.kind]  # fmt: skip
    lines = [
        f"# {ctrl.name}: PID of eq. 22 exported by pidgym for ros2_control / control_toolbox.",
        "# APPROXIMATION - control_toolbox::Pid cannot represent this controller exactly:",
        "#  * eq. 22 filters the whole PID output, C(s) = (Kp + Ki/s + Kd s)/(Tf s + 1);",
        "#    control_toolbox has no output filter and an unfiltered backward-difference",
        f"#    derivative. Tf per joint (s): {', '.join(_num(v) for v in tf)}.",
        f"#  * pidgym discretises C(s) with {ctrl.method!r} at ts = {ctrl.ts!r} s; control_toolbox",
        "#    integrates with the rectangle rule at the dt of each update call.",
        "#  * the tuned loop feeds u (rad/s^2) to a computed-torque law (eq. 18); the torque",
        "#    tau, not this PID's command, saturates. pidgym's anti-windup holds the integral",
        "#    when the torque of the previous sample saturated in the direction of the error;",
        "#    control_toolbox's conditional integration looks at its own command and u_clamp.",
        "#  * u_clamp/i_clamp = +-1.7976931348623157e+308 mean unlimited.",
        "# The C, Python and JSON exports of the same controller are exact.",
        "# Continuous gains (standard form): "
        + "; ".join(f"{k} = {v}" for k, v in src.get("gains_standard", {}).items()),
        f"{node}:",
        "  ros__parameters:",
        f"    {prefix}:",
    ]
    for j, name in enumerate(names):
        lines += [
            f"      {name}:",
            f"        p: {_num(kp[j])}",
            f"        i: {_num(ki[j])}",
            f"        d: {_num(kd[j])}",
            f"        i_clamp_max: {_num(np.inf)}",
            f"        i_clamp_min: {_num(-np.inf)}",
            f"        u_clamp_max: {_num(ctrl.u_max[j])}",
            f"        u_clamp_min: {_num(ctrl.u_min[j])}",
            "        saturation: true",
            "        antiwindup: false",
            f'        antiwindup_strategy: "{strategy}"',
            "        tracking_time_constant: 0.0",
            "        save_i_term: false",
        ]
    return "\n".join(lines) + "\n"


def write_ros2(
    ctrl: DiscreteController, out_dir: str | Path, joint_names: Sequence[str] | None = None
) -> list[Path]:
    """Write ``NAME_ros2.yaml`` into ``out_dir`` (created); return its path in a list."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [atomic_write_text(out / f"{ctrl.name}_ros2.yaml", ros2_yaml(ctrl, joint_names))]
