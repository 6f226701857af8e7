"""Export a tuned discrete controller as code that runs on the robot.

* :mod:`~pidgym.controllers.export.model` — :class:`DiscreteController`, the intermediate
  representation (per-channel discrete state space, saturation, anti-windup, JSON round trip);
  :mod:`~pidgym.controllers.export.antiwindup` its anti-windup record and
  :mod:`~pidgym.controllers.export.pid_ir` the eq. 22 PID constructor and
  :mod:`~pidgym.controllers.export.structure_ir` any controller structure's (FOPID, 2-DOF
  PID, ADRC, plug-ins) from its own ``discretize``.
* :mod:`~pidgym.controllers.export.c` — dependency-free C99 source and header.
* :mod:`~pidgym.controllers.export.python` — standard-library-only Python module.
* :mod:`~pidgym.controllers.export.jsonspec` — the JSON description.
* :mod:`~pidgym.controllers.export.ros2` — control_toolbox PID parameter YAML (approximate).
* :mod:`~pidgym.controllers.export.api` — :func:`export_controller`, :func:`export_best`.

See ``docs/export.md``.
"""

from pidgym.controllers.export.api import (
    DEFAULT_TS,
    FORMATS,
    controller_from_best,
    export_best,
    export_controller,
    record_structure,
)
from pidgym.controllers.export.model import AntiWindup, DiscreteController
from pidgym.controllers.export.pid_ir import pid_controller
from pidgym.controllers.export.structure_ir import structure_controller

__all__ = [
    "DEFAULT_TS",
    "FORMATS",
    "AntiWindup",
    "DiscreteController",
    "controller_from_best",
    "export_best",
    "export_controller",
    "pid_controller",
    "record_structure",
    "structure_controller",
]
