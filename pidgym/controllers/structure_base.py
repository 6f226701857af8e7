"""The common shape of every controller structure: parameters, C(jω), a discrete realisation.

A :class:`ControllerStructure` maps a population of parameter rows ``P (n, k)`` to

* :meth:`~ControllerStructure.frequency_response` — the exact feedback controller ``C(jω)``
  ``(n, m)`` from the measured output to the command (sign convention ``u = -C y`` for the
  feedback path, i.e. ``C`` acting on the error ``e = r - y``), so the loop on the
  CTC-linearised Delta joint is ``L = C/s²``;
* :meth:`~ControllerStructure.discretize` — a :class:`DiscreteController`, one discrete linear
  state-space realisation per row that the compiled simulator runs per joint.

Discrete controller convention (per row, per joint; ``nx`` states, input vector
``v = [e, r, ṙ, y]`` of :data:`INPUTS`)::

    u[k]   = Cd x[k] + Dd v[k]
    x[k+1] = Ad x[k] + Bd v[k] + Bu u_cmd[k]          (states with integrator = 1 are held
                                                       while the joint's torque is saturated)

``e = r - y`` (rad) with ``y`` the measured joint angle, ``r``/``ṙ`` the joint reference and
its rate (rad, rad/s); ``u`` is the outer-loop acceleration command (rad/s²) and ``u_cmd``
the full linearised command the computed torque receives (``u`` plus the θ̈d feed-forward):
only observers (ADRC's ESO) use it.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from pidgym.errors import ConfigError, GainError, ShapeError

__all__ = [
    "INPUTS",
    "ControllerStructure",
    "DiscreteController",
    "Parameter",
    "PID_BOUNDS",
    "PID_ON_PLANT",
    "PlantScale",
    "c2d_batch",
    "jomega",
    "pid_parameter",
    "ss_response",
]

INPUTS: tuple[str, ...] = ("e", "r", "r_dot", "y")
"""Order of the discrete controllers' input vector ``v`` (rad, rad, rad/s, rad)."""
N_IN = len(INPUTS)


@dataclass(frozen=True)
class PlantScale:
    """The two numbers of a plant that set a structure's default box on it.

    Attributes
    ----------
    gain : float
        ``|P(jω_c)|``, the plant's magnitude at the intended crossover (output units per
        input unit), > 0: a controller with ``|C(jω_c)| ≈ 1/gain`` crosses over there.
    crossover : float
        The intended loop crossover ``ω_c`` (rad/s), > 0; ``1/ω_c`` is the time scale.
    """

    gain: float
    crossover: float

    def __post_init__(self) -> None:
        for key in ("gain", "crossover"):
            v = getattr(self, key)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ConfigError(f"plant scale {key} must be a finite number > 0, got {v!r}")


@dataclass(frozen=True)
class Parameter:
    """One tunable parameter of a structure.

    Attributes
    ----------
    name : str
        Column name in ``P``.
    unit : str
        Physical unit (e.g. ``"1/s^2"``, ``"s"``, ``"rad/s"``, ``"-"``).
    lower, upper : float
        Default search bounds without a plant scale.
    log : bool
        Log scaling in the search space (needs ``lower > 0``).
    doc : str
        One-line meaning.
    relative : (float, float), optional
        Bounds on a plant (:class:`PlantScale`) as factors of ``gain^gain_power ·
        crossover^freq_power``; ``None`` keeps ``(lower, upper)`` on every plant.
    gain_power, freq_power : float
        Exponents of the plant scale in the unit of the parameter (e.g. a proportional gain
        scales as ``1/gain``: ``gain_power = -1``; an integral gain as ``ω_c/gain``).
    domain : (float, float)
        The values the structure accepts; the search bounds must lie inside.
    open_domain : bool
        Whether the ends of ``domain`` are excluded (e.g. a fractional order in ``(0, 2)``).
    """

    name: str
    unit: str
    lower: float
    upper: float
    log: bool
    doc: str = ""
    relative: tuple[float, float] | None = None
    gain_power: float = 0.0
    freq_power: float = 0.0
    domain: tuple[float, float] = (-math.inf, math.inf)
    open_domain: bool = False

    def bounds(self, scale: PlantScale | None = None) -> tuple[float, float]:
        """Default search bounds: ``(lower, upper)``, or the relative box on ``scale``."""
        if scale is None or self.relative is None:
            return self.lower, self.upper
        f = scale.gain**self.gain_power * scale.crossover**self.freq_power
        return self.relative[0] * f, self.relative[1] * f

    def admits(self, lo: float, hi: float) -> bool:
        """Whether the interval ``[lo, hi]`` lies in :attr:`domain`."""
        a, b = self.domain
        if self.open_domain:
            return a < lo and hi < b
        return a <= lo and hi <= b


PID_BOUNDS: dict[str, tuple[float, float, str]] = {
    # name: (lower, upper, unit) of the unscaled box
    "kp": (1.0, 1e4, "1/s^2"),
    "ti": (1e-2, 2e3, "s"),
    "td": (1e-4, 1.0, "s"),
    "ki": (1e-3, 1e6, "1/s^3"),
    "kd": (1e-3, 1e3, "1/s"),
    "tf": (1e-5, 0.1, "s"),
}


PID_ON_PLANT: dict[str, tuple[tuple[float, float], float, float, tuple[float, float], bool]] = {
    # name: (relative box, gain power, frequency power, domain, open domain)
    "kp": ((1e-3, 1e3), -1.0, 0.0, (0.0, math.inf), True),
    "ti": ((1e-2, 1e2), 0.0, -1.0, (0.0, math.inf), True),
    "td": ((1e-3, 10.0), 0.0, -1.0, (0.0, math.inf), False),
    "ki": ((1e-3, 1e3), -1.0, 1.0, (0.0, math.inf), False),
    "kd": ((1e-3, 1e3), -1.0, -1.0, (0.0, math.inf), False),
    "tf": ((1e-3, 1.0), 0.0, -1.0, (0.0, math.inf), True),
}
"""How the PID family's gains scale with a :class:`PlantScale`: ``|C(jω_c)| ≈ 1/gain`` puts
the proportional gain at ``1/gain``, the integral gain at ``ω_c/gain``, the derivative gain at
``1/(gain ω_c)``, the times at ``1/ω_c``; each box spans three decades either side (the filter
time one to 1000 below ``1/ω_c``)."""


def pid_parameter(name: str, unit: str | None = None, doc: str = "") -> Parameter:
    """The PID-family parameter ``name`` (``kp, ti, td, ki, kd, tf``): the box of
    :data:`PID_BOUNDS` without a plant scale, :data:`PID_ON_PLANT`'s on one."""
    rel, gp, fp, dom, op = PID_ON_PLANT[name]
    lo, hi, u = PID_BOUNDS[name]
    return Parameter(name, unit or u, lo, hi, True, doc, rel, gp, fp, dom, op)


@dataclass(frozen=True, eq=False)
class DiscreteController:
    """Discrete linear realisations of ``n`` controllers (see the module docstring).

    Attributes
    ----------
    ad : (n, nx, nx); bd : (n, nx, 4); bu : (n, nx); cd : (n, nx); dd : (n, 4)
        Matrices; input columns in the order of :data:`INPUTS`.
    integrator : (n, nx)
        1.0 for states held by conditional-integration anti-windup, else 0.0.
    ts : float
        Control period (s).
    method : str
        Discretisation used (documented by the structure).
    init : (n, nx, 4), optional
        Initial state from the first sample's inputs, ``x[0] = init @ v[0]`` (e.g. ADRC's
        ESO starts at the first measurement); ``None`` means ``x[0] = 0``.
    """

    ad: np.ndarray
    bd: np.ndarray
    bu: np.ndarray
    cd: np.ndarray
    dd: np.ndarray
    integrator: np.ndarray
    ts: float
    method: str
    init: np.ndarray | None = None

    @property
    def init_matrix(self) -> np.ndarray:
        """``init`` as an array ``(n, nx, 4)`` (zeros when ``None``)."""
        if self.init is None:
            return np.zeros((self.n, self.nx, N_IN))
        return np.asarray(self.init, dtype=np.float64)

    @property
    def n(self) -> int:
        """Number of rows."""
        return int(self.ad.shape[0])

    @property
    def nx(self) -> int:
        """States per joint."""
        return int(self.ad.shape[1])

    def take(self, rows: Any) -> DiscreteController:
        """The controllers of the row indices ``rows``."""
        idx = np.asarray(rows, dtype=np.int64)
        return DiscreteController(
            self.ad[idx], self.bd[idx], self.bu[idx], self.cd[idx], self.dd[idx],
            self.integrator[idx], self.ts, self.method, self.init_matrix[idx],
        )  # fmt: skip

    def padded(self, nx: int) -> DiscreteController:
        """The same controllers with zero states appended up to ``nx`` (outputs unchanged)."""
        if nx < self.nx:
            raise ShapeError(f"cannot pad {self.nx} states down to {nx}")
        k = nx - self.nx
        n = self.n
        ad = np.zeros((n, nx, nx))
        ad[:, : self.nx, : self.nx] = self.ad
        return DiscreteController(
            ad=ad,
            bd=np.concatenate([self.bd, np.zeros((n, k, N_IN))], axis=1),
            bu=np.concatenate([self.bu, np.zeros((n, k))], axis=1),
            cd=np.concatenate([self.cd, np.zeros((n, k))], axis=1),
            dd=self.dd,
            integrator=np.concatenate([self.integrator, np.zeros((n, k))], axis=1),
            ts=self.ts,
            method=self.method,
            init=np.concatenate([self.init_matrix, np.zeros((n, k, N_IN))], axis=1),
        )

    def response(self, omega: Any, inp: str = "e") -> np.ndarray:
        """Discrete frequency response ``(n, m)`` from input ``inp`` to ``u`` at
        ``z = exp(jω ts)`` (``u_cmd`` fed back as ``u``, i.e. no feed-forward); ``omega`` is
        ``(m,)`` rad/s, or ``(n, m)`` for one grid per row."""
        if inp not in INPUTS:
            raise ConfigError(f"inp must be one of {INPUTS}, got {inp!r}")
        i = INPUTS.index(inp)
        w = np.asarray(omega, dtype=np.float64)
        z = np.exp(1j * w * self.ts)
        # with u_cmd = u: x+ = (Ad + Bu Cd) x + (Bd + Bu Dd) v
        a = self.ad + self.bu[:, :, None] * self.cd[:, None, :]
        b = self.bd[:, :, i] + self.bu * self.dd[:, i : i + 1]
        return ss_response(a, b, self.cd, self.dd[:, i], z)

    def measurement_ss(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The law from the measurement ``y`` to ``u`` at ``r = ṙ = 0`` (so ``e = -y``), with
        ``u_cmd = u`` fed back: ``x[k+1] = Ac x + Bc y``, ``u = Cc x + Dc y``.

        Returns ``Ac (n, nx, nx)``, ``Bc (n, nx)``, ``Cc (n, nx)``, ``Dc (n,)``; the feedback
        controller of the analysis is ``C_d(z) = -(Cc (zI - Ac)^-1 Bc + Dc)``.
        """
        ie, iy = INPUTS.index("e"), INPUTS.index("y")
        dc = self.dd[:, iy] - self.dd[:, ie]
        ac = self.ad + self.bu[:, :, None] * self.cd[:, None, :]
        bc = self.bd[:, :, iy] - self.bd[:, :, ie] + self.bu * dc[:, None]
        return ac, bc, self.cd.copy(), dc

    def feedback_response(self, omega: Any) -> np.ndarray:
        """``C_d(e^{jω ts})`` ``(n, m)`` with ``u = -C_d y`` (see :meth:`measurement_ss`);
        ``omega`` ``(m,)`` or ``(n, m)`` rad/s."""
        ac, bc, cc, dc = self.measurement_ss()
        z = np.exp(1j * np.asarray(omega, dtype=np.float64) * self.ts)
        return -ss_response(ac, bc, cc, dc, z)


def ss_response(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, s: Any) -> np.ndarray:
    """``C (sI - A)^-1 B + D`` for ``(n, nx, nx)``, ``(n, nx)``, ``(n, nx)``, ``(n,)`` at the
    complex points ``s``: ``(m,)`` shared by every row, or ``(n, m)`` one set per row →
    ``(n, m)``."""
    s = np.asarray(s, dtype=complex)
    s2 = s[None, :] if s.ndim == 1 else s
    n, nx = b.shape
    m = s2.shape[1]
    if nx == 0:
        return np.broadcast_to(d[:, None], (n, m)).astype(complex)
    eye = np.eye(nx)
    mat = s2[:, :, None, None] * eye - a[:, None, :, :]
    x = np.linalg.solve(mat, np.broadcast_to(b[:, None, :, None], (n, m, nx, 1)))
    return np.einsum("nj,nmj->nm", c, x[..., 0]) + d[:, None]


def jomega(omega: Any) -> np.ndarray:
    """``jω`` as ``(1, m)`` (a shared grid ``(m,)``) or ``(n, m)`` (one grid per row), complex,
    ready to broadcast against ``(n, 1)`` parameter columns."""
    w = np.asarray(omega, dtype=np.float64)
    if w.ndim not in (1, 2):
        raise ShapeError(f"omega must be (m,) or (n, m) rad/s, got shape {w.shape}")
    return 1j * (w[None, :] if w.ndim == 1 else w)


def c2d_batch(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, ts: float, method: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Discretise ``(n, nx, nx)``, ``(n, nx, ni)``, ``(n, p, nx)``, ``(n, p, ni)`` systems.

    ``"tustin"``: the bilinear state-space formulas of scipy's ``cont2discrete`` (α = 1/2):
    ``Ad = (I - A h/2)^-1 (I + A h/2)``, ``Bd = (I - A h/2)^-1 B h``,
    ``Cd = C (I - A h/2)^-1``, ``Dd = D + C Bd/2``. ``"zoh"``: ``exp([[A, B], [0, 0]] h)``
    (``C``, ``D`` unchanged).
    """
    h = float(ts)
    n, nx, ni = b.shape
    eye = np.eye(nx)
    if method == "tustin":
        ima = eye - 0.5 * h * a
        ad = np.linalg.solve(ima, eye + 0.5 * h * a)
        bd = np.linalg.solve(ima, h * b)
        cd = np.swapaxes(np.linalg.solve(np.swapaxes(ima, 1, 2), np.swapaxes(c, 1, 2)), 1, 2)
        dd = d + 0.5 * c @ bd
        return ad, bd, cd, dd
    if method == "zoh":
        from scipy.linalg import expm

        big = np.zeros((n, nx + ni, nx + ni))
        big[:, :nx, :nx] = a * h
        big[:, :nx, nx:] = b * h
        e = expm(big)
        return e[:, :nx, :nx], e[:, :nx, nx:], c.copy(), d.copy()
    raise ConfigError(f"unknown discretisation method {method!r}; choose 'tustin' or 'zoh'")


def check_ts(ts: Any) -> float:
    """``ts`` as a positive finite float, or a one-line ConfigError."""
    if not (isinstance(ts, int | float) and math.isfinite(ts) and ts > 0):
        raise ConfigError(f"ts must be a positive, finite control period in s, got {ts!r}")
    return float(ts)


class ControllerStructure(ABC):
    """A controller structure: named parameters, exact ``C(jω)``, a discrete realisation.

    Subclasses set :attr:`name` and implement :attr:`parameters`, :meth:`frequency_response`
    and :meth:`discretize`. Options (e.g. FOPID's ``tf``) are given to the constructor, so an
    instance describes one fixed parameter layout.
    """

    name: str = ""

    @property
    @abstractmethod
    def parameters(self) -> tuple[Parameter, ...]:
        """The columns of ``P``, in order."""

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names."""
        return tuple(p.name for p in self.parameters)

    @property
    def dim(self) -> int:
        """Number of parameters ``k``."""
        return len(self.parameters)

    def search_space(
        self,
        scale: PlantScale | None = None,
        bounds: Mapping[str, tuple[float, float]] | None = None,
    ) -> Any:
        """The :class:`pidgym.optimizers.SearchSpace` over :attr:`parameters`.

        Parameters
        ----------
        scale : PlantScale, optional
            Plant scale of the default box (:meth:`Parameter.bounds`); ``None`` gives the
            unscaled box (``lower``, ``upper`` of every parameter).
        bounds : mapping of str to (float, float), optional
            Bounds that replace the default of the named parameters; checked by
            :meth:`check_bounds`. A log-scaled parameter given a lower bound <= 0 is searched
            on a linear scale.
        """
        from pidgym.optimizers.space import SearchSpace

        box = self.box(scale, bounds)
        ps = self.parameters
        lo = [box[p.name][0] for p in ps]
        hi = [box[p.name][1] for p in ps]
        user = bounds or {}
        log = [p.log and (p.name not in user or box[p.name][0] > 0) for p in ps]
        return SearchSpace(lo, hi, [p.name for p in ps], log)

    def box(
        self,
        scale: PlantScale | None = None,
        bounds: Mapping[str, tuple[float, float]] | None = None,
    ) -> dict[str, tuple[float, float]]:
        """Search bounds per parameter name (see :meth:`search_space`)."""
        out = {p.name: p.bounds(scale) for p in self.parameters}
        if bounds:
            self.check_bounds(bounds)
            out.update({k: (float(v[0]), float(v[1])) for k, v in bounds.items()})
        return out

    def check_bounds(self, bounds: Mapping[str, tuple[float, float]]) -> None:
        """Raise a one-line ConfigError for a bound on an unknown parameter or one that leaves
        the parameter's :attr:`Parameter.domain`."""
        by_name = {p.name: p for p in self.parameters}
        for key, (lo, hi) in bounds.items():
            if key not in by_name:
                raise ConfigError(
                    f"bounds.{key}: not a parameter of structure {self.name!r}; "
                    f"parameters are {self.names}"
                )
            p = by_name[key]
            if not p.admits(float(lo), float(hi)):
                a, b = p.domain
                ends = "()" if p.open_domain else "[]"
                raise ConfigError(
                    f"bounds.{key} = [{lo}, {hi}] leaves the range {ends[0]}{a}, {b}{ends[1]} "
                    f"that structure {self.name!r} accepts for {key}; give bounds inside it"
                )

    def check(self, P: Any) -> np.ndarray:
        """``P`` as a finite float64 ``(n, k)`` array (a ``(k,)`` row is promoted)."""
        arr = np.asarray(P, dtype=np.float64)
        if arr.ndim == 1:
            arr = arr[None, :]
        if arr.ndim != 2 or arr.shape[1] != self.dim:
            raise ShapeError(
                f"P for {self.name!r} must have shape (n, {self.dim}) with columns "
                f"{self.names}, got {np.shape(P)}"
            )
        bad = ~np.isfinite(arr)
        if bad.any():
            i, j = (int(v) for v in np.argwhere(bad)[0])
            raise GainError(f"P[{i}, {j}] ({self.names[j]}) = {arr[i, j]} is not finite")
        return arr

    def column(self, P: np.ndarray, name: str) -> np.ndarray:
        """Column ``name`` of a checked ``P`` as ``(n,)``."""
        return P[:, self.names.index(name)]

    def positive(self, P: np.ndarray, *names: str) -> None:
        """Raise GainError unless the named columns are > 0."""
        for nm in names:
            col = self.column(P, nm)
            if np.any(col <= 0):
                i = int(np.argmax(col <= 0))
                raise GainError(f"{nm}[{i}] = {col[i]} must be > 0 for structure {self.name!r}")

    @abstractmethod
    def frequency_response(self, P: Any, omega: Any) -> np.ndarray:
        """Exact feedback controller ``C(jω)`` ``(n, m)`` for ``P (n, k)`` and ``omega``
        ``(m,)`` rad/s shared by the rows (the built-ins also take ``(n, m)``, one grid per
        row: see :meth:`response_per_row`)."""

    def response_per_row(self, P: Any, omega: np.ndarray) -> np.ndarray:
        """``C(jω)`` ``(n, m)`` at one frequency grid per row, ``omega (n, m)`` rad/s.

        Uses :meth:`frequency_response` with the 2-D grid when the structure supports it,
        else one call per row (so a plug-in that implements only the shared grid works too).
        """
        P = self.check(P)
        w = np.asarray(omega, dtype=np.float64)
        try:
            out = np.asarray(self.frequency_response(P, w))
            if out.shape == w.shape:
                return out
        except (ValueError, IndexError, ShapeError):
            pass
        return np.concatenate(
            [self.frequency_response(P[i : i + 1], w[i]) for i in range(P.shape[0])]
        )

    @abstractmethod
    def discretize(self, P: Any, ts: float) -> DiscreteController:
        """Discrete realisation of every row at the control period ``ts`` (s)."""
