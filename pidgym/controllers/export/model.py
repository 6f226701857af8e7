"""Intermediate representation of an exportable discrete controller.

A :class:`DiscreteController` is ``n_channels`` independent copies (one per joint) of a
discrete linear state-space controller, each with ``n_states`` states, ``n_inputs`` inputs and
one output::

    u_raw[k] = Cd x[k] + Dd e[k]                 (output, before saturation)
    x[k+1]   = Ad x[k] + Bd e[k] + Bu w[k]       (states; integrator states see below)
    u[k]     = min(max(u_raw[k], u_min), u_max)  (output saturation)

with ``Ad (n_states, n_states)``, ``Bd (n_states, n_inputs)``, ``Bu (n_states,)``,
``Cd (n_states,)`` and ``Dd (n_inputs,)`` per channel. ``w[k]`` is the *command feedback*:
a signal downstream of the controller that the caller reports after each step (ADRC's
extended state observer needs the command ``u_cmd`` the plant actually received); ``Bu = 0``
for controllers without it. The first state is ``x[0] = x0 + X_init e[0]`` with
``X_init (n_states, n_inputs)`` (zero: ``x[0] = x0``; ADRC starts its observer at the first
measurement). The writers in this package (C, Python, JSON, ros2 YAML) translate exactly this
description; nothing else is needed to run the controller.

Anti-windup (:class:`AntiWindup`) acts on named integrator states:

``"conditional"`` (conditional integration, the rule of
:func:`pidgym.systems.delta.block.run_blocks_k`)
    With ``v[k]`` the *unsaturated* monitored signal, ``[v_min, v_max]`` its limits and
    ``d[k] = w · e[k]`` the error direction (``w`` the ``direction`` weights, ``[1]`` for a
    one-input PID), the integrator states are held during the *next* step
    (``x_i[k+2] = x_i[k+1]``) when ``(v[k] >= v_max and d[k] > 0) or (v[k] <= v_min and
    d[k] < 0)``. For symmetric limits ``±L`` this is the simulation's
    ``|τ| >= L and τ e > 0``.
``"back_calculation"``
    After each step the integrator states receive ``x_i += g_i (sat(v[k]) - v[k])``
    (back-calculation of Åström & Hägglund, *Advanced PID Control*, 2006), with the
    tracking gain ``g_i`` in state units per unit of ``v``.

The monitored signal is the controller's own output (``signal="output"``, limits
``u_min/u_max``) or a downstream actuator signal (``signal="external"``, limits
``v_min/v_max``) that the caller reports after each step (the Delta robot: the PID output is
an acceleration and the torque ``τ`` of the computed-torque law, eq. 18, is what saturates).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from pidgym.controllers.export.antiwindup import (
    AntiWindup,
    as_array,
    check_anti_windup,
    from_json_limit,
    json_limit,
)
from pidgym.errors import ConfigError, GainError, ShapeError
from pidgym.jsonio import to_jsonable

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "AntiWindup", "DiscreteController"]

FORMAT_NAME = "pidgym.discrete_controller"  #: ``"format"`` field of the JSON description
FORMAT_VERSION = 2  #: ``"version"`` field of the JSON description (2 adds ``bu``, ``x_init``)
_READABLE_VERSIONS = (1, 2)
AntiWindupKind = Literal["none", "conditional", "back_calculation"]


@dataclass(frozen=True, eq=False)
class DiscreteController:
    """A per-channel discrete linear controller ready to be written out as code.

    Build with :meth:`from_pid` or :meth:`from_state_space`; arrays are validated,
    broadcast to every channel and made read-only.

    Attributes
    ----------
    ad : numpy.ndarray, shape (n_channels, n_states, n_states)
    bd : numpy.ndarray, shape (n_channels, n_states, n_inputs)
    cd : numpy.ndarray, shape (n_channels, n_states)
    dd : numpy.ndarray, shape (n_channels, n_inputs)
        Discrete state-space matrices (module docstring).
    bu : numpy.ndarray, shape (n_channels, n_states)
        Command-feedback column ``Bu`` (zeros: no feedback).
    ts : float
        Sample time (s).
    method : str
        Name of the discretisation that produced the matrices (``"tustin"``, ``"zoh"``, ...).
    u_min, u_max : numpy.ndarray, shape (n_channels,)
        Output saturation (±inf: none).
    anti_windup : AntiWindup
        Integrator rule, arrays broadcast to the channels.
    x0 : numpy.ndarray, shape (n_channels, n_states)
        State after ``init``.
    x_init : numpy.ndarray, shape (n_channels, n_states, n_inputs)
        First-sample rule ``x[0] = x0 + x_init @ e[0]`` (zeros: ``x[0] = x0``).
    feedback_name : str
        Name (with unit) of the command feedback ``w`` (unused when ``bu`` is zero).
    name : str
        C identifier used as prefix of the generated symbols.
    input_names, state_names : tuple of str
        Names (with units) of one channel's inputs and states.
    output_name : str
        Name (with unit) of the output.
    notes : tuple of str
        Free text carried into every export (e.g. ``"Oustaloup order N on [wb, wh]"``).
    source : dict
        JSON-ready description of what the controller was built from (gains, ...).
    """

    ad: Any
    bd: Any
    cd: Any
    dd: Any
    ts: float
    method: str = "unknown"
    u_min: Any = -math.inf
    u_max: Any = math.inf
    anti_windup: AntiWindup = field(default_factory=AntiWindup)
    x0: Any = 0.0
    bu: Any = 0.0
    x_init: Any = 0.0
    feedback_name: str = "w"
    name: str = "pidgym_ctrl"
    input_names: tuple[str, ...] = ("e",)
    state_names: tuple[str, ...] = ()
    output_name: str = "u"
    notes: tuple[str, ...] = ()
    source: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        ad = np.asarray(self.ad, dtype=np.float64)
        if ad.ndim not in (2, 3) or ad.shape[-1] != ad.shape[-2] or ad.shape[-1] < 1:
            raise ShapeError(f"ad must be (n_states, n_states) or (n_channels, n_states, "
                             f"n_states) with n_states >= 1, got shape {ad.shape}")  # fmt: skip
        bd = np.asarray(self.bd, dtype=np.float64)
        if bd.ndim not in (2, 3) or bd.shape[-1] < 1:
            raise ShapeError(f"bd must be (n_states, n_inputs) or (n_channels, n_states, "
                             f"n_inputs) with n_inputs >= 1, got shape {bd.shape}")  # fmt: skip
        nch = ad.shape[0] if ad.ndim == 3 else (bd.shape[0] if bd.ndim == 3 else 1)
        nx, ni = ad.shape[-1], bd.shape[-1]
        set_ = object.__setattr__
        set_(self, "ad", as_array("ad", ad, (nch, nx, nx)))
        set_(self, "bd", as_array("bd", bd, (nch, nx, ni)))
        set_(self, "cd", as_array("cd", self.cd, (nch, nx)))
        set_(self, "dd", as_array("dd", self.dd, (nch, ni)))
        for nm in ("ad", "bd", "cd", "dd"):
            if not np.all(np.isfinite(getattr(self, nm))):
                raise GainError(f"{nm} contains NaN or inf; the controller cannot be exported")
        if not (isinstance(self.ts, int | float) and math.isfinite(self.ts) and self.ts > 0):
            raise ConfigError(f"ts must be a positive, finite sample time in s, got {self.ts!r}")
        set_(self, "ts", float(self.ts))
        set_(self, "u_min", as_array("u_min", self.u_min, (nch,)))
        set_(self, "u_max", as_array("u_max", self.u_max, (nch,)))
        if np.any(np.isnan(self.u_min) | np.isnan(self.u_max) | (self.u_min > self.u_max)):
            raise ConfigError("u_min/u_max must be numbers with u_min <= u_max per channel")
        set_(self, "x0", as_array("x0", self.x0, (nch, nx)))
        set_(self, "bu", as_array("bu", self.bu, (nch, nx)))
        set_(self, "x_init", as_array("x_init", self.x_init, (nch, nx, ni)))
        for nm in ("x0", "bu", "x_init"):
            if not np.all(np.isfinite(getattr(self, nm))):
                raise GainError(f"{nm} contains NaN or inf; the controller cannot be exported")
        set_(self, "feedback_name", str(self.feedback_name))
        if not self.name.isidentifier() or not self.name.isascii():
            raise ConfigError(f"name must be a C/Python identifier (letters, digits, _), "
                              f"got {self.name!r}")  # fmt: skip
        set_(self, "input_names", tuple(str(s) for s in self.input_names))
        if len(self.input_names) != ni:
            raise ShapeError(f"input_names has {len(self.input_names)} names for {ni} inputs")
        names = tuple(str(s) for s in self.state_names) or tuple(f"x{i}" for i in range(nx))
        if len(names) != nx:
            raise ShapeError(f"state_names has {len(names)} names for {nx} states")
        set_(self, "state_names", names)
        set_(self, "notes", tuple(str(s) for s in self.notes))
        set_(self, "source", to_jsonable(dict(self.source)))
        set_(self, "anti_windup", check_anti_windup(self.anti_windup, nch, nx, ni))

    @property
    def n_channels(self) -> int:
        """Number of independent channels (3 joints on the Delta robot)."""
        return int(self.ad.shape[0])

    @property
    def n_states(self) -> int:
        """States per channel."""
        return int(self.ad.shape[1])

    @property
    def n_inputs(self) -> int:
        """Inputs per channel (1 for an error-driven PID)."""
        return int(self.bd.shape[2])

    @property
    def has_feedback(self) -> bool:
        """True when the state update needs the command feedback ``w`` (``Bu != 0``)."""
        return bool(np.any(self.bu != 0.0))

    @property
    def has_init_rule(self) -> bool:
        """True when the first state depends on the first inputs (``x_init != 0``)."""
        return bool(np.any(self.x_init != 0.0))

    # -- constructors -------------------------------------------------------------------
    @classmethod
    def from_state_space(
        cls,
        ad: Any,
        bd: Any,
        cd: Any,
        dd: Any,
        ts: float,
        *,
        n_channels: int | None = None,
        **kwargs: Any,
    ) -> DiscreteController:
        """Generic constructor; ``ad..dd`` for one channel or ``(n_channels, ...)``.

        ``cd`` may be ``(n_states,)`` or ``(1, n_states)`` and ``dd`` ``(n_inputs,)`` or
        ``(1, n_inputs)`` (python-control's one-output matrices, e.g.
        ``control.c2d(sys, ts).A`` ...). ``n_channels`` repeats one channel's matrices
        (default: the leading axis of 3-D ``ad``/``bd``, else 1); other keywords are the
        fields of :class:`DiscreteController`.
        """
        ad = np.asarray(ad, dtype=np.float64)
        bd = np.asarray(bd, dtype=np.float64)
        cd = np.asarray(cd, dtype=np.float64)
        dd = np.asarray(dd, dtype=np.float64)
        if cd.ndim >= 2 and cd.shape[-2] == 1:
            cd = cd[..., 0, :]
        if dd.ndim >= 2 and dd.shape[-2] == 1:
            dd = dd[..., 0, :]
        if n_channels is not None:
            n = int(n_channels)
            if n < 1:
                raise ConfigError(f"n_channels must be a positive int, got {n_channels!r}")
            if ad.ndim == 2:
                ad = np.broadcast_to(ad, (n, *ad.shape))
            if bd.ndim == 2:
                bd = np.broadcast_to(bd, (n, *bd.shape))
        return cls(ad=ad, bd=bd, cd=cd, dd=dd, ts=ts, **kwargs)

    # -- JSON ---------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (exact: floats survive ``json`` round trips)."""
        aw = self.anti_windup
        return {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "name": self.name,
            "ts": self.ts,
            "method": self.method,
            "n_channels": self.n_channels,
            "n_states": self.n_states,
            "n_inputs": self.n_inputs,
            "input_names": list(self.input_names),
            "state_names": list(self.state_names),
            "output_name": self.output_name,
            "ad": self.ad.tolist(),
            "bd": self.bd.tolist(),
            "cd": self.cd.tolist(),
            "dd": self.dd.tolist(),
            "u_min": [json_limit(v) for v in self.u_min],
            "u_max": [json_limit(v) for v in self.u_max],
            "x0": self.x0.tolist(),
            "bu": self.bu.tolist(),
            "x_init": self.x_init.tolist(),
            "feedback_name": self.feedback_name,
            "anti_windup": {
                "kind": aw.kind,
                "states": list(aw.states),
                "signal": aw.signal,
                "v_min": [json_limit(v) for v in aw.v_min],
                "v_max": [json_limit(v) for v in aw.v_max],
                "direction": aw.direction.tolist(),
                "gain": aw.gain.tolist(),
            },
            "notes": list(self.notes),
            "source": self.source,
        }

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`to_dict` as JSON text (``null`` = unlimited)."""
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> DiscreteController:
        """Inverse of :meth:`to_dict`."""
        if d.get("format") != FORMAT_NAME or d.get("version") not in _READABLE_VERSIONS:
            raise ConfigError(f"not a {FORMAT_NAME} v{FORMAT_VERSION} description (format = "
                              f"{d.get('format')!r}, version = {d.get('version')!r})")  # fmt: skip
        v2 = d["version"] >= 2
        a = d["anti_windup"]
        return cls(
            ad=d["ad"],
            bd=d["bd"],
            cd=d["cd"],
            dd=d["dd"],
            ts=d["ts"],
            method=d["method"],
            u_min=[from_json_limit(v, -1.0) for v in d["u_min"]],
            u_max=[from_json_limit(v, 1.0) for v in d["u_max"]],
            anti_windup=AntiWindup(
                kind=a["kind"],
                states=tuple(a["states"]),
                signal=a["signal"],
                v_min=[from_json_limit(v, -1.0) for v in a["v_min"]],
                v_max=[from_json_limit(v, 1.0) for v in a["v_max"]],
                direction=a["direction"],
                gain=a["gain"],
            ),
            x0=d["x0"],
            bu=d["bu"] if v2 else 0.0,
            x_init=d["x_init"] if v2 else 0.0,
            feedback_name=d.get("feedback_name", "w"),
            name=d["name"],
            input_names=tuple(d["input_names"]),
            state_names=tuple(d["state_names"]),
            output_name=d["output_name"],
            notes=tuple(d.get("notes", ())),
            source=d.get("source", {}),
        )

    @classmethod
    def from_json(cls, text: str) -> DiscreteController:
        """Inverse of :meth:`to_json`."""
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"controller JSON is not valid JSON: {exc}") from exc
        return cls.from_dict(d)

    def with_name(self, name: str) -> DiscreteController:
        """A copy with another symbol prefix."""
        return DiscreteController.from_dict({**self.to_dict(), "name": name})
