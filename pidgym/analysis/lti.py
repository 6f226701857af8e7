"""User LTI plants: normalisation, exact sampling with an input dead time, frequency response.

A user plant (SISO) is a python-control ``TransferFunction``/``StateSpace``, a ``(num, den)``
pair of coefficient lists (descending powers of s), or an ``(A, B, C, D)`` tuple, with an input
dead time ``L >= 0`` (s). :func:`as_lti_plant` turns any of them into a frozen
:class:`LTIPlant` ``dx/dt = A x + B u(t - L)``, ``y = C x + D u(t - L)``.

Sampling (:func:`discretize`, zero-order hold on the plant input, period ``h``). Write
``L = m h + tau`` with the integer ``m >= 0`` and ``0 <= tau < h``. Over ``[kh, kh + h)`` the
delayed held input equals ``v_{k-m-1}`` for the first ``tau`` seconds and ``v_{k-m}`` after,
so (Åström & Wittenmark, *Computer-Controlled Systems*, 3rd ed. 1997, sec. 2.3, "Time delay")::

    x_{k+1} = Phi x_k + Gamma0 v_{k-m} + Gamma1 v_{k-m-1}
    Phi     = e^{A h}
    Gamma0  = int_0^{h - tau} e^{A s} ds B
    Gamma1  = e^{A (h - tau)} int_0^{tau} e^{A s} ds B

each from one ``scipy.linalg.expm`` of the augmented matrix ``[[A, B], [0, 0]]``. This is exact
for any ``L`` (not only multiples of ``h``). The output is sampled just *before* the hold
updates (``y_k = y(kh^-)``), so ``y_k = C x_k + D v_{k-m-1}``: no algebraic loop even for a
biproper plant without delay.

A discrete python-control plant is accepted only when its ``dt`` equals the control period; its
dead time must then be a whole number of periods.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.signal

from pidgym.errors import ConfigError, ShapeError


@dataclass(frozen=True, eq=False)
class LTIPlant:
    """A SISO LTI plant with an input dead time.

    Attributes
    ----------
    A : ndarray, shape (nx, nx)
    B : ndarray, shape (nx,)
    C : ndarray, shape (nx,)
    D : float
    delay : float
        Input dead time L >= 0, s.
    dt : float or None
        None for a continuous plant, else its sampling period (s): then ``A, B`` are the
        discrete ``Phi, Gamma`` and ``delay`` is a multiple of ``dt``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float
    delay: float = 0.0
    dt: float | None = None

    @property
    def nx(self) -> int:
        """Number of plant states."""
        return int(self.A.shape[0])

    @property
    def is_discrete(self) -> bool:
        """Whether the plant was given in discrete time."""
        return self.dt is not None

    def dc_gain(self) -> float:
        """Static gain ``P(0)`` (``P(1)`` for a discrete plant); inf for an integrating plant."""
        n = self.nx
        M = (np.eye(n) - self.A) if self.is_discrete else -self.A
        if n == 0:
            return float(self.D)
        try:
            return float(self.C @ np.linalg.solve(M, self.B) + self.D)
        except np.linalg.LinAlgError:
            return float("inf")

    def characteristic_frequencies(self) -> np.ndarray:
        """Magnitudes (rad/s) of the nonzero poles and zeros and ``1/L``; empty if none."""
        if self.is_discrete:
            return np.array([np.pi / self.dt])
        z, p, _ = self.zpk()
        f = np.abs(np.concatenate([z, p]))
        f = f[np.isfinite(f) & (f > 1e-12)]
        if self.delay > 0:
            f = np.append(f, 1.0 / self.delay)
        return f

    def zpk(self) -> tuple[np.ndarray, np.ndarray, float]:
        """Zeros, poles and gain of the delay-free part (``scipy.signal.ss2zpk``)."""
        if self.nx == 0:
            return np.zeros(0, complex), np.zeros(0, complex), float(self.D)
        with warnings.catch_warnings():  # BadCoefficients for leading ~0 numerator terms
            warnings.simplefilter("ignore", scipy.signal.BadCoefficients)
            z, p, k = scipy.signal.ss2zpk(self.A, self.B[:, None], self.C[None, :], [[self.D]])
        return np.atleast_1d(z).astype(complex), np.atleast_1d(p).astype(complex), float(k)

    def frequency_response(self, omega: Any) -> np.ndarray:
        """``P(jω)`` exactly, including ``e^{-jωL}``; shape of ``omega`` (rad/s).

        For a discrete plant this is ``P(e^{jωh})`` including ``z^{-L/h}``.
        """
        w = np.asarray(omega, dtype=float)
        s = np.exp(1j * w * self.dt) if self.is_discrete else 1j * w
        return _state_space_response(self.A, self.B, self.C, self.D, s) * np.exp(
            -1j * w * self.delay
        )


def _state_space_response(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: float, s: np.ndarray
) -> np.ndarray:
    """``C (sI - A)^{-1} B + D`` for every complex ``s`` (any shape), by batched solves."""
    n = A.shape[0]
    flat = s.reshape(-1)
    if n == 0:
        return np.full(s.shape, D, dtype=complex)
    M = flat[:, None, None] * np.eye(n) - A[None, :, :]
    rhs = np.broadcast_to(B.astype(complex), (flat.size, n))[..., None]
    x = np.linalg.solve(M, rhs)[..., 0]
    return (x @ C + D).reshape(s.shape)


@dataclass(frozen=True, eq=False)
class DiscretePlant:
    """ZOH sampling of an :class:`LTIPlant` at period ``h`` (module docstring for the equations).

    Attributes
    ----------
    Phi : ndarray, shape (nx, nx)
    G0, G1 : ndarray, shape (nx,)
        ``Gamma0`` (multiplies ``v_{k-m}``) and ``Gamma1`` (multiplies ``v_{k-m-1}``).
    C : ndarray, shape (nx,)
    D : float
        Multiplies ``v_{k-m-1}`` in ``y_k`` (output sampled before the hold updates).
    m : int
        Whole samples of dead time.
    tau : float
        Fractional dead time, ``0 <= tau < h``, s.
    h : float
        Sampling period, s.
    """

    Phi: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    C: np.ndarray
    D: float
    m: int
    tau: float
    h: float

    @property
    def nx(self) -> int:
        """Number of plant states (without the dead-time buffer)."""
        return int(self.Phi.shape[0])

    def augmented(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """State-space ``(Ap, Bp, Cp)`` with the dead-time buffer as states.

        State ``[x_k, v_{k-1}, ..., v_{k-m-1}]`` of size ``nx + m + 1``, input ``v_k``, output
        ``y_k = Cp z_k`` (strictly proper).
        """
        n, m = self.nx, self.m
        nz = n + m + 1
        Ap = np.zeros((nz, nz))
        Bp = np.zeros(nz)
        Cp = np.zeros(nz)
        Ap[:n, :n] = self.Phi
        if m == 0:
            Bp[:n] = self.G0
        else:
            Ap[:n, n + m - 1] = self.G0
        Ap[:n, n + m] = self.G1
        Bp[n] = 1.0
        for j in range(1, m + 1):
            Ap[n + j, n + j - 1] = 1.0
        Cp[:n] = self.C
        Cp[n + m] = self.D
        return Ap, Bp, Cp

    def frequency_response(self, omega: Any) -> np.ndarray:
        """``P_d(e^{jωh})`` of the sampled plant, shape of ``omega`` (rad/s)."""
        w = np.asarray(omega, dtype=float)
        z = np.exp(1j * w * self.h)
        x = _state_space_response(self.Phi, self.G0, self.C, 0.0, z)
        x1 = _state_space_response(self.Phi, self.G1, self.C, 0.0, z)
        return (x + (x1 + self.D) / z) * z ** (-self.m)


def _phi_gamma(A: np.ndarray, B: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """``e^{At}`` and ``int_0^t e^{As} ds B`` from one expm of ``[[A, B], [0, 0]] t``."""
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A * t
    M[:n, n] = B * t
    E = scipy.linalg.expm(M)
    return E[:n, :n], E[:n, n]


@functools.lru_cache(maxsize=256)
def discretize(plant: LTIPlant, h: float) -> DiscretePlant:
    """Exact ZOH sampling of ``plant`` with its dead time at period ``h`` (s).

    Cached per (plant object, h): both are immutable.

    Raises
    ------
    ConfigError
        For ``h <= 0``, or a discrete plant whose ``dt`` differs from ``h``.
    """
    h = _positive("period", h)
    if plant.is_discrete:
        if not np.isclose(plant.dt, h, rtol=1e-9, atol=0.0):
            raise ConfigError(
                f"discrete plant has dt={plant.dt} s but the control period is {h} s; "
                "give a continuous plant or set period equal to the plant's dt"
            )
        if plant.D != 0.0:
            raise ConfigError(
                "a discrete plant with nonzero D (direct feedthrough) is not supported; give "
                "the continuous plant (its sampled output is taken before the hold update)"
            )
        m = int(round(plant.delay / h))
        z = np.zeros(plant.nx)
        return DiscretePlant(plant.A.copy(), plant.B.copy(), z, plant.C.copy(), 0.0, m, 0.0, h)
    m = int(np.floor(plant.delay / h + 1e-12))
    tau = plant.delay - m * h
    if tau < 1e-12 * h:
        tau = 0.0
    n = plant.nx
    if n == 0:
        z = np.zeros(0)
        return DiscretePlant(np.zeros((0, 0)), z, z, z, float(plant.D), m, tau, h)
    Phi, _ = _phi_gamma(plant.A, plant.B, h)
    E0, G0 = _phi_gamma(plant.A, plant.B, h - tau)
    _, Gt = _phi_gamma(plant.A, plant.B, tau)
    G1 = E0 @ Gt
    return DiscretePlant(Phi, G0, G1, plant.C.copy(), float(plant.D), m, tau, h)


def _positive(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {value!r}") from None
    if not (np.isfinite(v) and v > 0):
        raise ConfigError(f"{name} must be finite and > 0, got {value!r}")
    return v


def _vector(name: str, x: Any, n: int) -> np.ndarray:
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.size != n:
        raise ShapeError(f"{name} must have {n} entries for a {n}-state SISO plant, got {a.size}")
    return a


def _from_abcd(A: Any, B: Any, C: Any, D: Any, delay: float, dt: float | None) -> LTIPlant:
    A = np.atleast_2d(np.asarray(A, dtype=float)) if np.size(A) else np.zeros((0, 0))
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ShapeError(f"A must be a square (nx, nx) matrix, got shape {A.shape}")
    n = A.shape[0]
    B = _vector("B", B, n)
    C = _vector("C", C, n)
    Dv = np.asarray(D, dtype=float).reshape(-1)
    if Dv.size != 1:
        raise ShapeError(f"D must be a scalar (SISO plant), got {Dv.size} entries")
    for name, arr in (("A", A), ("B", B), ("C", C), ("D", Dv)):
        if not np.all(np.isfinite(arr)):
            raise ConfigError(f"plant matrix {name} has non-finite entries")
    return LTIPlant(A, B, C, float(Dv[0]), delay, dt)


def as_lti_plant(plant: Any, delay: float = 0.0, period: float | None = None) -> LTIPlant:
    """Normalise a user plant to an :class:`LTIPlant`.

    Parameters
    ----------
    plant : control.TransferFunction, control.StateSpace, LTIPlant, (num, den) or (A, B, C, D)
        SISO. ``num``/``den`` are coefficient lists in descending powers of s.
    delay : float
        Input dead time L >= 0, s (added to the dead time of an ``LTIPlant``).
    period : float, optional
        The control period, s; required to accept a discrete python-control plant.

    Raises
    ------
    ConfigError
        Non-SISO, improper, non-finite, negative delay, or a discrete plant with another dt.
    """
    try:
        L = float(delay)
    except (TypeError, ValueError):
        raise ConfigError(f"delay must be a number of seconds, got {delay!r}") from None
    if not (np.isfinite(L) and L >= 0):
        raise ConfigError(f"delay must be finite and >= 0 s, got {delay!r}")
    if isinstance(plant, LTIPlant):
        return LTIPlant(plant.A, plant.B, plant.C, plant.D, plant.delay + L, plant.dt)
    import control

    if isinstance(plant, control.TransferFunction | control.StateSpace):
        if plant.ninputs != 1 or plant.noutputs != 1:
            raise ConfigError(
                f"plant must be SISO, got {plant.ninputs} inputs and {plant.noutputs} outputs"
            )
        dt = plant.dt
        disc = dt not in (0, None) and dt is not True
        if dt is True:
            raise ConfigError("plant has an unspecified sampling time (dt=True); give dt")
        if disc:
            if period is None or not np.isclose(float(dt), float(period), rtol=1e-9, atol=0):
                raise ConfigError(
                    f"discrete plant has dt={dt} s but the control period is {period} s; "
                    "they must be equal (or give the continuous plant)"
                )
            m = L / float(dt)
            if abs(m - round(m)) > 1e-9:
                raise ConfigError(
                    f"delay={L} s of a discrete plant must be a multiple of its dt={dt} s"
                )
        if isinstance(plant, control.TransferFunction):
            num = np.asarray(plant.num[0][0], dtype=float)
            den = np.asarray(plant.den[0][0], dtype=float)
            if np.trim_zeros(num, "f").size > np.trim_zeros(den, "f").size:
                raise ConfigError("plant transfer function is improper (deg num > deg den)")
            ss = control.tf2ss(plant)
        else:
            ss = plant
        return _from_abcd(ss.A, ss.B, ss.C, ss.D, L, float(dt) if disc else None)
    if isinstance(plant, tuple | list) and len(plant) == 2:
        num = np.trim_zeros(np.asarray(plant[0], dtype=float).reshape(-1), "f")
        den = np.trim_zeros(np.asarray(plant[1], dtype=float).reshape(-1), "f")
        if den.size == 0:
            raise ConfigError("plant den must have a nonzero coefficient")
        if num.size > den.size:
            raise ConfigError(
                f"plant is improper: num has degree {num.size - 1} > den degree {den.size - 1}"
            )
        if num.size == 0:
            num = np.zeros(1)
        A, B, C, D = scipy.signal.tf2ss(num, den)
        return _from_abcd(A, B, C, D, L, None)
    if isinstance(plant, tuple | list) and len(plant) == 4:
        return _from_abcd(*plant, L, None)
    raise ConfigError(
        "plant must be a control.TransferFunction/StateSpace, (num, den) or (A, B, C, D), "
        f"got {type(plant).__name__}"
    )


def stack_discrete(plants: Sequence[DiscretePlant]) -> dict[str, np.ndarray]:
    """Stack sampled plants of equal ``nx`` into per-row arrays for the batched simulator.

    Returns ``Phi (n, nx, nx)``, ``G0, G1, C (n, nx)``, ``D (n,)``, ``m (n,)`` int64.
    """
    if len(plants) == 0:
        raise ConfigError("plants must be a non-empty sequence")
    nx = {p.nx for p in plants}
    if len(nx) != 1:
        raise ShapeError(f"every plant of a stack must have the same nx, got {sorted(nx)}")
    hs = {p.h for p in plants}
    if len(hs) != 1:
        raise ConfigError(f"every plant of a stack must use the same period, got {sorted(hs)}")
    return {
        "Phi": np.stack([p.Phi for p in plants]).astype(float),
        "G0": np.stack([p.G0 for p in plants]).astype(float),
        "G1": np.stack([p.G1 for p in plants]).astype(float),
        "C": np.stack([p.C for p in plants]).astype(float),
        "D": np.array([p.D for p in plants], dtype=float),
        "m": np.array([p.m for p in plants], dtype=np.int64),
    }
