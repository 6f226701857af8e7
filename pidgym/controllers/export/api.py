"""Entry points: write a controller in a named format, or rebuild one from a ``best.json``.

``export_controller(ctrl, fmt, out_dir)`` dispatches to the writers (:data:`FORMATS`);
``controller_from_best(record)`` rebuilds the discrete Delta controller (the PID of eq. 22 or any
controller structure: ``fopid``, ``pid2dof``, ``adrc``, plug-ins), or a user loop's
(:func:`loop_controller_from_record`), from a ``pidgym tune`` record (the ``best.json`` of
:mod:`pidgym.tuning.runner`, read here as plain data) and ``export_best(record, fmt, out_dir)`` does
both.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.controllers.export.c import write_c
from pidgym.controllers.export.jsonspec import write_json
from pidgym.controllers.export.model import DiscreteController
from pidgym.controllers.export.pid_ir import pid_controller
from pidgym.controllers.export.python import write_python
from pidgym.controllers.export.ros2 import write_ros2
from pidgym.controllers.export.structure_ir import realisation_controller, structure_controller
from pidgym.controllers.loop_pid import (
    LoopPIDConfig,
    gain_names,
    loop_pid_discrete_controller,
    parallel_gains,
)
from pidgym.controllers.pid import DEFAULT_METHOD, PIDGains
from pidgym.controllers.structures import get_structure
from pidgym.errors import ConfigError

__all__ = [
    "DEFAULT_TS",
    "FORMATS",
    "controller_from_best",
    "export_best",
    "export_controller",
    "loop_controller_from_record",
    "record_structure",
]

FORMATS: dict[str, Callable[[DiscreteController, Path], list[Path]]] = {
    "c": write_c,
    "python": write_python,
    "json": write_json,
    "ros2": write_ros2,
}
"""Writer per format name; each returns the paths it wrote."""

DEFAULT_TS = 1e-3  #: control period of the Delta scenarios (s) when a record does not say


def export_controller(ctrl: DiscreteController, fmt: str, out_dir: str | Path) -> list[Path]:
    """Write ``ctrl`` as ``fmt`` (``"c"``, ``"python"``, ``"json"``, ``"ros2"``) into ``out_dir``.

    Returns
    -------
    list of pathlib.Path
        The files written (``.h`` and ``.c`` for C, one file otherwise).
    """
    if not isinstance(ctrl, DiscreteController):
        raise ConfigError(f"ctrl must be a DiscreteController, got {type(ctrl).__name__}")
    writer = FORMATS.get(fmt)
    if writer is None:
        raise ConfigError(f"unknown export format {fmt!r}; choose one of {sorted(FORMATS)}")
    return writer(ctrl, Path(out_dir))


def _load(best_json: Mapping[str, Any] | str | Path) -> Mapping[str, Any]:
    if isinstance(best_json, Mapping):
        return best_json
    path = Path(best_json)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"best_json: cannot read a tune record from {path}: {exc}") from exc


def _number(gains: Mapping[str, Any], key: str) -> float:
    v = gains[key]
    if v is None:  # JSON null: an infinite value (ti = inf, no integral action)
        return math.inf
    try:
        return float(v)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"best_gains[{key!r}] must be a number, got {v!r}") from exc


def record_structure(rec: Mapping[str, Any]) -> tuple[str, dict[str, Any]]:
    """The controller structure name and options a Delta record was tuned with.

    Read from ``evaluate.controller`` (``{"structure", "options"}``, written by the Delta
    problem with the problem's defaults applied, e.g. ``delta-fopid``'s ``controller =
    "fopid"``), else from ``spec.problem_options`` (``controller``, ``controller_options``,
    ``tf``), else ``("pid", {})``. A ``tf`` other than ``"eq23"`` becomes the structure
    option ``tf``; ADRC takes no ``tf`` and defaults to ``reference_rate = True`` (the Delta
    problem's trajectory-tracking form). Returns ``("pid", {...})`` with the ``tf`` mode for
    the eq. 22 PID in standard form.
    """
    options = (rec.get("spec") or {}).get("problem_options") or {}
    ev = (rec.get("evaluate") or {}).get("controller")
    if isinstance(ev, Mapping) and "structure" in ev:
        name = str(ev["structure"])
        opts = dict(ev.get("options") or {})
    else:
        name = str(options.get("controller", "pid"))
        opts = dict(options.get("controller_options") or {})
        tf = options.get("tf", "eq23")
        if tf != "eq23":
            opts["tf"] = tf
    if name == "adrc":
        opts.pop("tf", None)
        opts.setdefault("reference_rate", True)
    return name, opts


def controller_from_best(
    best_json: Mapping[str, Any] | str | Path,
    *,
    ts: float | None = None,
    method: str | None = None,
    name: str | None = None,
) -> DiscreteController:
    """The discrete controller of a Delta ``pidgym tune`` record.

    Parameters
    ----------
    best_json : mapping or path
        The record (``best.json``). For the eq. 22 PID (no ``controller`` or ``"pid"``
        without options), ``best_gains`` by name — standard form ``kp, ti, td`` with ``tf``
        when the problem searched it (problem option ``tf = "free"``), else
        ``Tf = min(Ti, Td)/10`` (eq. 23) — or parallel ``kp, ki, kd[, tf]``. For another
        structure (:func:`record_structure`), ``best_gains`` holds its parameters by name
        (fopid: ``kp, ki, lam, kd, mu``; pid2dof: ``kp, ki, kd, b, c``; adrc: ``b0,
        omega_c, omega_o``; plus ``tf`` with ``tf = "free"``) and the matrices come from
        the structure's ``discretize``. The control period, the PID's discretisation and
        the torque limit come from ``evaluate.scenario`` (``ts_s``, ``pid_method``,
        ``torque_limit_nm``) when present; otherwise 1 ms, Tustin, none.
    ts : float, optional
        Override the record's control period (s).
    method : str, optional
        Override the PID's discretisation (structures: use their ``method`` option, e.g.
        ``controller_options = {"method": "zoh"}``; passing ``method`` raises).
    name : str, optional
        Symbol prefix of the generated code (default ``pidgym_pid``, or
        ``pidgym_<structure>``).

    Raises
    ------
    ConfigError
        A record of another plant, gains missing/not numbers, an unknown structure.
    """
    rec = _load(best_json)
    g = rec.get("best_gains")
    if not isinstance(g, Mapping):
        raise ConfigError("best_json has no 'best_gains' mapping; is it a pidgym tune best.json?")
    loop = (rec.get("evaluate") or {}).get("controller")
    if isinstance(loop, Mapping) and "period" in loop:
        if ts is not None or method is not None:
            raise ConfigError("ts and method: a loop record's controller is fixed by its spec")
        return loop_controller_from_record(rec, name=name)
    scenario = (rec.get("evaluate") or {}).get("scenario")
    if "plant" in rec and not (isinstance(scenario, Mapping) and "ts_s" in scenario):
        raise ConfigError(
            f"best_json: the record of problem {rec.get('problem')!r} describes no exportable "
            "controller (evaluate.controller with a period, or evaluate.scenario with ts_s); "
            "export a record that does, or build the controller with pid_controller / "
            "structure_controller"
        )
    structure, opts = record_structure(rec)
    sc = (rec.get("evaluate") or {}).get("scenario") or {}
    ts_ = float(ts if ts is not None else sc.get("ts_s", DEFAULT_TS))
    lim = sc.get("torque_limit_nm")
    eq22_pid = structure == "pid" and opts in ({}, {"tf": "free"})  # today's standard-form PID
    if not eq22_pid:
        return _structure_from_best(rec, g, structure, opts, ts_, lim, method, name)
    name = "pidgym_pid" if name is None else name
    options = (rec.get("spec") or {}).get("problem_options") or {}
    tf_mode = options.get("tf", "eq23")
    tf = _number(g, "tf") if "tf" in g else None
    if tf is None and tf_mode == "free":
        raise ConfigError("best_json: problem option tf = 'free' but best_gains has no 'tf'")
    try:
        if "ti" in g:
            gains = PIDGains.standard(_number(g, "kp"), _number(g, "ti"), _number(g, "td"), tf)
        else:
            gains = PIDGains.parallel(_number(g, "kp"), _number(g, "ki"), _number(g, "kd"), tf)
    except KeyError as exc:
        raise ConfigError(
            f"best_json: best_gains lacks {exc}; expected kp, ti, td[, tf] or kp, ki, kd[, tf]"
        ) from exc
    method_ = method if method is not None else sc.get("pid_method", DEFAULT_METHOD)
    ctrl = pid_controller(
        gains, ts_, method_, torque_limit=None if lim is None else float(lim), name=name
    )
    run = rec.get("run_id")
    if run is None:
        return ctrl
    d = ctrl.to_dict()
    d["notes"] = [*d["notes"], f"Tuned by pidgym run {run} (cost {rec.get('best_cost')!r})."]
    d["source"] = {**d["source"], "run_id": run, "tf_mode": tf_mode}
    return DiscreteController.from_dict(d)


def _structure_from_best(
    rec: Mapping[str, Any],
    g: Mapping[str, Any],
    structure: str,
    opts: dict[str, Any],
    ts: float,
    lim: Any,
    method: str | None,
    name: str | None,
) -> DiscreteController:
    """:func:`controller_from_best` for a controller structure."""
    if method is not None:
        raise ConfigError(f"method: structure {structure!r} takes its discretisation from its "
                          "'method' controller option, not from --method")  # fmt: skip
    if "band" in opts and opts["band"] is not None:
        opts["band"] = tuple(opts["band"])
    st = get_structure(structure, **opts)
    missing = [n for n in st.names if n not in g]
    if missing:
        raise ConfigError(f"best_json: best_gains lacks {missing} for structure {structure!r} "
                          f"(expected {list(st.names)})")  # fmt: skip
    params = {n: _number(g, n) for n in st.names}
    ctrl = structure_controller(
        st,
        params,
        ts,
        torque_limit=None if lim is None else float(lim),
        name=f"pidgym_{structure}" if name is None else name,
    )
    run = rec.get("run_id")
    if run is None:
        return ctrl
    d = ctrl.to_dict()
    d["notes"] = [*d["notes"], f"Tuned by pidgym run {run} (cost {rec.get('best_cost')!r})."]
    d["source"] = {**d["source"], "run_id": run}
    return DiscreteController.from_dict(d)


LOOP_INPUT_NAMES: dict[str, str] = {
    "e": "e: control error r - y (output units)",
    "r": "r: setpoint (output units)",
    "r_dot": "r_dot: setpoint rate (output units/s)",
    "y": "y: measured plant output (output units)",
}
"""Description of each structure input on a user loop."""


def loop_controller_from_record(
    rec: Mapping[str, Any], *, name: str | None = None
) -> DiscreteController:
    """The discrete controller a user-loop record was simulated with, from its
    ``evaluate.controller`` (:meth:`pidgym.systems.loop.problem.LoopProblem.
    controller_record`) and ``best_gains``: the structure's ``discretize`` at the loop's
    period, or the loop PI/PID's digital law (:func:`pidgym.controllers.loop_pid.
    loop_pid_discrete_controller`) — the same matrices the loop simulator runs. One channel;
    the command feedback (ADRC's observer) is the applied plant input ``u``.

    Raises
    ------
    ConfigError
        Missing gains, an unknown structure, or actuator limits: the loop's conditional
        integration holds the integrator at the sample that saturates, which the exported
        anti-windup (held on the next step) does not reproduce.
    """
    c = dict(rec["evaluate"]["controller"])
    g = rec["best_gains"]
    if c.get("u_min") is not None or c.get("u_max") is not None:
        raise ConfigError(
            "best_json: a loop with actuator limits cannot be exported (its same-sample "
            "conditional integration is not the exported next-step rule); tune without "
            "u_min/u_max to export"
        )
    period = float(c["period"])
    structure = str(c["structure"])
    if structure in ("pi", "pid"):
        cfg = LoopPIDConfig(structure, c["form"], c["filter"], c["tf"], period, c["b"], c["c"])
        names = gain_names(cfg)
        missing = [n for n in names if n not in g]
        if missing:
            raise ConfigError(f"best_json: best_gains lacks {missing} (expected {list(names)})")
        G = parallel_gains(cfg, np.array([[_number(g, n) for n in names]]))
        dc = loop_pid_discrete_controller(G, cfg)
        params = {n: _number(g, n) for n in names}
        options = {k: c[k] for k in ("form", "filter", "tf", "b", "c")}
    else:
        opts = dict(c.get("options") or {})
        if opts.get("band") is not None:
            opts["band"] = tuple(opts["band"])
        st = get_structure(structure, **opts)
        missing = [n for n in st.names if n not in g]
        if missing:
            raise ConfigError(f"best_json: best_gains lacks {missing} for structure "
                              f"{structure!r} (expected {list(st.names)})")  # fmt: skip
        params = {n: _number(g, n) for n in st.names}
        dc = st.discretize(np.array([[params[n] for n in st.names]]), period)
        options = opts
    notes = [f"User loop controller {structure!r} at {period} s, discretisation {dc.method}."]
    if rec.get("run_id") is not None:
        notes.append(f"Tuned by pidgym run {rec['run_id']} (cost {rec.get('best_cost')!r}).")
    return realisation_controller(
        dc,
        n_channels=1,
        limit=math.inf,
        name=f"pidgym_loop_{structure}" if name is None else name,
        prune_inputs=True,
        input_names=LOOP_INPUT_NAMES,
        output_name="u: plant input (input units)",
        feedback_name="u: the applied plant input (input units)",
        notes=tuple(notes),
        source={
            "structure": structure,
            "structure_options": options,
            "params": params,
            "run_id": rec.get("run_id"),
        },  # fmt: skip
    )


def export_best(
    best_json: Mapping[str, Any] | str | Path,
    fmt: str,
    out_dir: str | Path,
    **kwargs: Any,
) -> list[Path]:
    """:func:`controller_from_best` then :func:`export_controller`; keywords go to the former."""
    return export_controller(controller_from_best(best_json, **kwargs), fmt, out_dir)
