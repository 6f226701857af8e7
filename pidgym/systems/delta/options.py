"""The Delta problem's typed options and their resolution into objects.

:data:`DELTA_OPTIONS` (the :class:`~pidgym.options.OptionSet` of
:class:`pidgym.systems.delta.problem.DeltaProblem`), ``_structure`` (options ``controller``, ``tf``,
``controller_options`` -> a controller structure, or ``None`` for the standard filtered PID)
and ``_waypoints`` (option ``waypoints`` -> :class:`~pidgym.systems.delta.path.Waypoints`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.options import Option, OptionSet
from pidgym.problems.base import CONSTRAINT_OPTIONS, GOAL_OPTIONS
from pidgym.systems.delta.episode import COSTS, DeltaRandomization
from pidgym.systems.delta.path import Waypoints, check_waypoints_value
from pidgym.systems.delta.scenarios import DeltaScenario

__all__ = ["DELTA_OPTIONS"]

DELTA_OPTIONS = OptionSet(
    [
        Option(
            "scenario",
            str,
            "robust",
            "scenario preset (or a DeltaScenario)",
            choices=("nominal", "robust", "payload"),
            accept=(DeltaScenario,),
        ),
        Option(
            "tf",
            str,
            "eq23",
            "Tf: eq. 23 (PID; other structures: their default), searched, or fixed (s)",
            choices=("eq23", "free"),
            accept=(float,),
        ),
        Option(
            "controller",
            str,
            "pid",
            "controller structure (pid, pid2dof, fopid, adrc, a plug-in)",
        ),
        Option(
            "controller_options",
            dict,
            None,
            "further options of the structure (e.g. reference_rate for adrc)",
            none_ok=True,
        ),
        Option("cost", str, "rms_joint_deg", "episode cost", choices=COSTS),
        Option(
            "objective",
            str,
            "cost",
            "what the optimisers minimise: the episode cost or Monje's flat-phase J",
            choices=("cost", "flat_phase_j"),
        ),
        *CONSTRAINT_OPTIONS,
        *GOAL_OPTIONS,
        Option("measure", str, "linear", "J over ω or over log10 ω", ("linear", "log")),
        Option(
            "waypoints",
            str,
            None,
            "CSV of waypoints t,x,y,z (s, m); default Table III",
            none_ok=True,
            accept=(Waypoints, Path, list, tuple, np.ndarray),
            check=check_waypoints_value,
        ),
        Option("ms_max_db", float, None, "peak |S| limit, dB (a 7th violation)", none_ok=True),
        Option("noise_seed", int, None, "fixed tuning noise seed", low=0, none_ok=True),
        Option("heldout_randomize", bool, False, "held-out draws also randomise masses/payload"),
        Option("randomize", bool, False, "draw payload and plant masses per episode"),
        Option("frequency", bool, True, "report the Monje frequency figures per episode"),
        Option("payload", float, None, "plant payload m4, kg", low=0.0, none_ok=True),
        Option("feedforward", bool, None, "acceleration feed-forward (eq. 21)", none_ok=True),
        Option("substeps", int, None, "RK4 sub-steps per control period", low=1, none_ok=True),
        Option(
            "randomization",
            str,
            None,
            "randomisation ranges (a DeltaRandomization)",
            none_ok=True,
            accept=(DeltaRandomization,),
        ),
    ]
)


def _structure(name: str, tf: Any, options: Mapping[str, Any] | None):
    """``None`` for today's filtered PID in standard form (Tf eq. 23 or searched), else the
    controller structure (``pidgym.controllers.structures``) with its options."""
    from pidgym.controllers.structures import get_structure

    opts = dict(options or {})
    if name == "pid" and not opts and tf in ("eq23", "free"):
        return None
    if tf != "eq23":
        opts["tf"] = tf
    if name == "adrc":
        opts.setdefault("reference_rate", True)
        opts.pop("tf", None)
    return get_structure(name, **opts)


def _waypoints(value: Any) -> Waypoints | None:
    if value is None or isinstance(value, Waypoints):
        return value
    if isinstance(value, str | Path):
        return None if str(value) in ("", "table3") else Waypoints.from_csv(Path(value))
    return Waypoints.from_array(value)
