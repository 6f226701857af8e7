"""The user-loop specification: a plant, a controller, a test, an objective and constraints.

The controller is the loop PI/PID (``structure = "pi"`` or ``"pid"``,
:mod:`pidgym.controllers.loop_pid`) or any registered controller structure
(``"fopid"``, ``"adrc"``, ``"pid2dof"``, ``"pid"``'s siblings and plug-ins,
:func:`pidgym.controllers.structures.get_structure`), whose default box is scaled to the
plant (:func:`pidgym.analysis.scale.plant_scale`, crossover ``[controller] omega_c``).

:func:`load_loop_spec` parses the TOML file documented in ``docs/loops.md`` (sections
``[plant]``, ``[controller]``, ``[bounds]``, ``[test]``, ``[objective]``, ``[constraints]``)
into a frozen :class:`LoopSpec`; :func:`loop_from_tf` builds the same object in one Python call.
Unknown keys and bad values raise a one-line :class:`pidgym.errors.ConfigError` naming the key.
"""

from __future__ import annotations

import importlib
import inspect
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from pidgym.analysis.loop_analysis import frequency_grid
from pidgym.analysis.lti import LTIPlant, as_lti_plant
from pidgym.analysis.scale import plant_scale
from pidgym.controllers.loop_pid import STRUCTURES as LOOP_PID_STRUCTURES
from pidgym.controllers.loop_pid import LoopPIDConfig, gain_names
from pidgym.controllers.structure_base import ControllerStructure, PlantScale
from pidgym.controllers.structures import STRUCTURES, available_structures, get_structure
from pidgym.errors import ConfigError, UnknownNameError
from pidgym.systems.loop.ode_plant import linearize

TESTS = ("load-step", "setpoint-step", "both")
OBJECTIVES = ("iae", "ise", "itae")
CONSTRAINTS = (
    "ms_max",
    "mt_max",
    "gm_min_db",
    "pm_min_deg",
    "wc_min",
    "wc_max",
    "noise_gain_max",
    "overshoot_max",
    "settling_max",
)
DEFAULT_BOUNDS = (1e-4, 1e4)
"""Default search range of every gain (log-scaled)."""


@dataclass(frozen=True, eq=False)
class LoopSpec:
    """A validated user loop.

    Attributes
    ----------
    plant : LTIPlant or None
        The LTI plant (None when ``model`` is a nonlinear plant).
    model : object or None
        A nonlinear plant (:class:`pidgym.systems.loop.ode_plant.ODEPlant`-like: ``f``,
        ``h``, ``x0``, ``p``).
    controller : LoopPIDConfig
    bounds : dict of str to (float, float)
        Search range per gain name (:func:`pidgym.controllers.loop_pid.gain_names`).
    log : dict of str to bool
        Log scaling per gain name.
    test : {"load-step", "setpoint-step", "both"}
    horizon : float
        Simulated time per test, s.
    noise : float
        Measurement-noise standard deviation (units of y), 0 for none.
    amplitudes : (float, float)
        Step sizes of the load (plant-input units) and setpoint (output units) tests; 1 by
        default (unit steps). For a nonlinear model choose steps its physics allows.
    objective : {"iae", "ise", "itae"}
    weights : (float, float)
        Weights of the load and setpoint responses in the objective (``test = "both"``).
    constraints : mapping of str to float
        Any of :data:`CONSTRAINTS` (read-only mappings here and in ``bounds``, ``log``).
    sampled : bool
        Analyse the sampled-data loop instead of the continuous one.
    structure : ControllerStructure or None
        The controller structure (:func:`loop_structure`); ``None`` for the loop PI/PID of
        ``controller``. With a structure, ``controller`` carries the control period and the
        actuator limits only.
    scale : PlantScale or None
        The plant scale of the structure's default box (None for the PI/PID).
    """

    plant: LTIPlant | None
    controller: LoopPIDConfig
    test: str = "load-step"
    horizon: float = 60.0
    noise: float = 0.0
    amplitudes: tuple[float, float] = (1.0, 1.0)
    objective: str = "iae"
    weights: tuple[float, float] = (1.0, 1.0)
    constraints: Mapping[str, float] = field(default_factory=dict)
    sampled: bool = False
    bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    log: Mapping[str, bool] = field(default_factory=dict)
    model: Any = None
    structure: ControllerStructure | None = None
    scale: PlantScale | None = None

    def __post_init__(self) -> None:
        _choice("test.kind", self.test, TESTS)
        _choice("objective.kind", self.objective, OBJECTIVES)
        if not (np.isfinite(self.horizon) and self.horizon >= self.controller.period):
            raise ConfigError(f"test.horizon must be >= the control period, got {self.horizon}")
        if not (np.isfinite(self.noise) and self.noise >= 0):
            raise ConfigError(f"test.noise must be >= 0, got {self.noise}")
        for key, amp in zip(("load_amplitude", "setpoint_amplitude"), self.amplitudes, strict=True):
            if not (np.isfinite(amp) and amp > 0):
                raise ConfigError(f"test.{key} must be a finite number > 0, got {amp}")
        for key, val in self.constraints.items():
            if key not in CONSTRAINTS:
                raise ConfigError(f"unknown constraint {key!r}; valid: {', '.join(CONSTRAINTS)}")
            if not np.isfinite(val):
                raise ConfigError(f"constraints.{key} must be a finite number, got {val!r}")
        if "overshoot_max" in self.constraints and self.test == "load-step":
            raise ConfigError("constraints.overshoot_max needs test.kind 'setpoint-step' or 'both'")
        if (self.plant is None) == (self.model is None):
            raise ConfigError("plant: give exactly one of an LTI plant or a nonlinear model")
        names = self.gain_names
        user = {k: _pair(f"bounds.{k}", v) for k, v in self.bounds.items()}
        if self.structure is not None:
            b = self.structure.box(self.scale, user)
            by_name = {p.name: p for p in self.structure.parameters}
            lg = {k: by_name[k].log and b[k][0] > 0 for k in names}
        else:
            b = {k: DEFAULT_BOUNDS for k in names}
            for k, v in user.items():
                if k not in names:
                    raise ConfigError(
                        f"bounds.{k}: not a gain of this controller; gains are {names}"
                    )
                b[k] = v
            lg = {k: b[k][0] > 0 for k in names}
        for k, v in self.log.items():
            if k not in names:
                raise ConfigError(f"log.{k}: not a gain of this controller; gains are {names}")
            lg[k] = bool(v)
        object.__setattr__(self, "bounds", MappingProxyType(b))
        object.__setattr__(self, "log", MappingProxyType(lg))
        object.__setattr__(self, "constraints", MappingProxyType(dict(self.constraints)))

    @property
    def gain_names(self) -> tuple[str, ...]:
        """Names of the decision variables, in column order."""
        if self.structure is not None:
            return self.structure.names
        return gain_names(self.controller)

    @property
    def structure_name(self) -> str:
        """The controller's name: the structure's, or ``"pi"``/``"pid"``."""
        return self.structure.name if self.structure is not None else self.controller.structure

    _READ_ONLY = ("bounds", "log", "constraints")

    def __getstate__(self) -> dict[str, Any]:
        """Picklable state (process pools, Ray, ``copy.deepcopy``): plain dicts."""
        return {k: dict(v) if k in self._READ_ONLY else v for k, v in self.__dict__.items()}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for k, v in state.items():
            object.__setattr__(self, k, MappingProxyType(v) if k in self._READ_ONLY else v)


def _choice(key: str, value: Any, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ConfigError(f"{key} must be one of {allowed}, got {value!r}")


def _pair(key: str, v: Any) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in v)
    except (TypeError, ValueError):
        raise ConfigError(f"{key} must be [lower, upper], got {v!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ConfigError(f"{key} must be finite with lower < upper, got {v!r}")
    return lo, hi


def _number(key: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ConfigError(f"{key} must be a number, got {v!r}")
    return float(v)


def _check_keys(section: str, table: dict[str, Any], allowed: tuple[str, ...]) -> None:
    for k in table:
        if k not in allowed:
            raise ConfigError(f"unknown key {section}.{k}; valid keys: {', '.join(allowed)}")


def _load_model(ref: str) -> Any:
    if not isinstance(ref, str) or ":" not in ref:
        raise ConfigError(f"plant.model must be 'module:attribute', got {ref!r}")
    mod, _, attr = ref.partition(":")
    try:
        obj = getattr(importlib.import_module(mod), attr)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"plant.model {ref!r} cannot be imported: {exc}") from None
    obj = obj() if callable(obj) and not hasattr(obj, "f") else obj
    for need in ("f", "h", "x0", "p"):
        if not hasattr(obj, need):
            raise ConfigError(f"plant.model {ref!r} has no attribute {need!r} (needs f, h, x0, p)")
    return obj


def _plant(table: dict[str, Any], period: float) -> tuple[LTIPlant | None, Any]:
    _check_keys("plant", table, ("num", "den", "A", "B", "C", "D", "delay", "model"))
    delay = _number("plant.delay", table.get("delay", 0.0))
    if "model" in table:
        if set(table) - {"model"}:
            raise ConfigError("plant.model excludes num/den/A/B/C/D/delay (put them in the model)")
        return None, _load_model(table["model"])
    if "num" in table or "den" in table:
        if not ("num" in table and "den" in table) or set(table) & {"A", "B", "C", "D"}:
            raise ConfigError("plant: give num and den together, or A, B, C, D (not both)")
        return as_lti_plant((table["num"], table["den"]), delay, period), None
    if all(k in table for k in "ABCD"):
        return as_lti_plant(tuple(table[k] for k in "ABCD"), delay, period), None
    raise ConfigError("plant: give num and den, or A, B, C, D, or model = 'module:attribute'")


PID_KEYS = ("structure", "form", "filter", "tf", "period", "b", "c", "u_min", "u_max")
STRUCTURE_KEYS = ("structure", "period", "u_min", "u_max", "omega_c", "tf", "options")
"""``[controller]`` keys of the loop PI/PID and of a registered structure."""


def _controller(table: dict[str, Any]) -> LoopPIDConfig:
    if "period" not in table:
        raise ConfigError("controller.period (control period, s) is required")
    structure = table.get("structure", "pi")
    kw = {k: _number(f"controller.{k}", table[k]) for k in ("period", "b", "c", "u_min", "u_max")
          if k in table}  # fmt: skip
    if structure not in LOOP_PID_STRUCTURES:
        _check_keys("controller", table, STRUCTURE_KEYS)
        return LoopPIDConfig(**{k: v for k, v in kw.items() if k not in ("b", "c")})
    _check_keys("controller", table, PID_KEYS)
    tf: float | None = 0.0
    if structure == "pid":
        if "tf" not in table:
            raise ConfigError("controller.tf is required for structure 'pid' (seconds or 'free')")
        tf = None if table["tf"] == "free" else _number("controller.tf", table["tf"])
    return LoopPIDConfig(
        structure=structure,
        form=table.get("form", "parallel"),
        filter=table.get("filter", "derivative"),
        tf=tf,
        **kw,
    )


def loop_structure(
    name: str,
    plant: LTIPlant,
    period: float,
    omega_c: float | None = None,
    tf: float | str | None = None,
    options: Mapping[str, Any] | None = None,
) -> tuple[ControllerStructure, PlantScale]:
    """A registered structure set up for ``plant`` and its plant scale.

    ``plant`` is the LTI plant, or the linearisation of a nonlinear one
    (:func:`pidgym.systems.loop.ode_plant.linearize`). The scale is
    :func:`pidgym.analysis.scale.plant_scale` of the plant (crossover
    ``omega_c`` when given, default from the plant). A structure whose constructor takes
    ``omega_c`` (FOPID: the centre of its Oustaloup band) gets the scale's crossover; one that
    takes ``tf`` (FOPID, 2-DOF PID: the output filter) gets ``tf``, default
    ``0.1/ω_c`` s (a filter a decade above the crossover). ``options`` go to the
    constructor as they are (e.g. ``order``, ``method``, ``reference_rate``).

    Raises
    ------
    ConfigError
        An unknown structure (lists the valid names), or a bad option.
    """
    valid = (*LOOP_PID_STRUCTURES, *(s for s in available_structures() if s != "pid"))
    if name in LOOP_PID_STRUCTURES:
        raise ConfigError(f"structure {name!r} is the loop PI/PID: use LoopPIDConfig")
    try:
        cls = STRUCTURES.get(name)
    except UnknownNameError:
        raise ConfigError(
            f"controller.structure {name!r} is not a structure for loops; valid: {', '.join(valid)}"
        ) from None
    grid = frequency_grid(plant, LoopPIDConfig(period=period), False)
    scale = plant_scale(plant.frequency_response, grid, period, omega_c)
    opts = dict(options or {})
    params = inspect.signature(cls).parameters
    if "omega_c" in params:
        opts.setdefault("omega_c", scale.crossover)
    if "tf" in params:
        opts.setdefault("tf", 0.1 / scale.crossover if tf is None else tf)
    elif tf is not None:
        raise ConfigError(f"controller.tf: structure {name!r} has no output filter option")
    return get_structure(name, **opts), scale


def parse_loop_spec(data: dict[str, Any]) -> LoopSpec:
    """Validate a parsed TOML document (a dict) into a :class:`LoopSpec`."""
    _check_keys("", data, ("plant", "controller", "bounds", "test", "objective", "constraints"))
    for sec in ("plant", "controller"):
        if sec not in data:
            raise ConfigError(f"section [{sec}] is required")
    ctab = dict(data["controller"])
    ctrl = _controller(ctab)
    plant, model = _plant(dict(data["plant"]), ctrl.period)
    structure, scale = None, None
    if ctab.get("structure", "pi") not in LOOP_PID_STRUCTURES:
        opts = ctab.get("options", {})
        if not isinstance(opts, dict):
            raise ConfigError(f"controller.options must be a table, got {opts!r}")
        omega_c = ctab.get("omega_c")
        tf = ctab.get("tf")
        structure, scale = loop_structure(
            ctab["structure"], plant if plant is not None else linearize(model), ctrl.period,
            None if omega_c is None else _number("controller.omega_c", omega_c),
            tf if tf in (None, "free") else _number("controller.tf", tf), opts,
        )  # fmt: skip
    test = dict(data.get("test", {}))
    _check_keys("test", test, ("kind", "horizon", "noise", "load_amplitude", "setpoint_amplitude"))
    obj = dict(data.get("objective", {}))
    _check_keys("objective", obj, ("kind", "load_weight", "setpoint_weight"))
    cons = dict(data.get("constraints", {}))
    _check_keys("constraints", cons, CONSTRAINTS + ("sampled",))
    sampled = cons.pop("sampled", False)
    if not isinstance(sampled, bool):
        raise ConfigError(f"constraints.sampled must be true or false, got {sampled!r}")
    bounds = {k: _pair(f"bounds.{k}", v) for k, v in dict(data.get("bounds", {})).items()}
    return LoopSpec(
        plant=plant,
        model=model,
        controller=ctrl,
        test=test.get("kind", "load-step"),
        horizon=_number("test.horizon", test.get("horizon", 60.0)),
        noise=_number("test.noise", test.get("noise", 0.0)),
        amplitudes=(
            _number("test.load_amplitude", test.get("load_amplitude", 1.0)),
            _number("test.setpoint_amplitude", test.get("setpoint_amplitude", 1.0)),
        ),
        objective=obj.get("kind", "iae"),
        weights=(
            _number("objective.load_weight", obj.get("load_weight", 1.0)),
            _number("objective.setpoint_weight", obj.get("setpoint_weight", 1.0)),
        ),
        constraints={k: _number(f"constraints.{k}", v) for k, v in cons.items()},
        sampled=sampled,
        bounds=bounds,
        structure=structure,
        scale=scale,
    )


def load_loop_spec(path: str | Path) -> LoopSpec:
    """Read and validate a loop TOML file (``docs/loops.md``)."""
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None
    return parse_loop_spec(data)


def loop_from_tf(
    plant: Any,
    *,
    structure: str = "pi",
    delay: float = 0.0,
    period: float = 0.01,
    horizon: float = 60.0,
    test: str = "load-step",
    objective: str = "iae",
    form: str = "parallel",
    filter: str = "derivative",
    tf: float | str | None = None,
    b: float = 1.0,
    c: float = 0.0,
    u_min: float = -np.inf,
    u_max: float = np.inf,
    noise: float = 0.0,
    amplitudes: tuple[float, float] = (1.0, 1.0),
    weights: tuple[float, float] = (1.0, 1.0),
    bounds: dict[str, tuple[float, float]] | None = None,
    sampled: bool = False,
    omega_c: float | None = None,
    options: Mapping[str, Any] | None = None,
    **constraints: float,
) -> LoopSpec:
    """Build a :class:`LoopSpec` from a python-control plant in one call.

    ``plant`` is anything :func:`pidgym.analysis.lti.as_lti_plant` takes; ``tf`` is the filter
    time constant in s or ``"free"`` (required for ``pid``); ``constraints`` are any of
    :data:`CONSTRAINTS` (e.g. ``ms_max=1.4``). Any other ``structure`` than ``"pi"``/``"pid"``
    is a registered structure (:func:`loop_structure`: ``omega_c``, ``tf`` and ``options``
    configure it; ``form``, ``filter``, ``b``, ``c`` are the PI/PID's).

    Example: ``loop_from_tf(G, structure="pi", delay=1.0, period=0.01, horizon=40, ms_max=1.4)``
    or ``loop_from_tf(G, structure="fopid", delay=1.0, ms_max=1.4)``.
    """
    lti = as_lti_plant(plant, delay, period)
    st, scale = None, None
    if structure in LOOP_PID_STRUCTURES:
        if structure == "pid" and tf is None:
            raise ConfigError("tf is required for structure 'pid' (seconds or 'free')")
        if omega_c is not None or options:
            raise ConfigError("omega_c and options configure a structure, not the loop PI/PID")
        tf_v = None if tf == "free" else (0.0 if tf is None else float(tf))
        ctrl = LoopPIDConfig(structure, form, filter, tf_v, float(period), b, c, u_min, u_max)
    else:
        st, scale = loop_structure(structure, lti, float(period), omega_c, tf, options)
        ctrl = LoopPIDConfig(period=float(period), u_min=u_min, u_max=u_max)
    return LoopSpec(
        plant=lti,
        controller=ctrl,
        test=test,
        horizon=float(horizon),
        noise=float(noise),
        amplitudes=tuple(float(a) for a in amplitudes),
        objective=objective,
        weights=tuple(weights),
        constraints={k: float(v) for k, v in constraints.items()},
        sampled=sampled,
        bounds=dict(bounds or {}),
        structure=st,
        scale=scale,
    )
