"""User nonlinear plants ``dx/dt = f(t, x, u, p)``, ``y = h(x, p)``: operating point, linearisation.

The user writes ``f`` and ``h`` for numpy on a batch: ``x (n, nx)``, ``u (n,)`` -> ``f`` returns
``(n, nx)``, ``h`` returns ``(n,)``; ``p`` is a float array of parameters. :class:`ODEPlant`
bundles them with the nominal state ``x0``.

Operating point (:func:`operating_point`): the steady state ``x_op`` for the constant input
``u0`` (``f(0, x_op, u0, p) = 0``, ``scipy.optimize.root`` from ``x0``), ``y_op = h(x_op)``.
The closed loop around it is simulated by :mod:`pidgym.systems.loop.ode_simulate`.

:func:`linearize` returns the :class:`~pidgym.analysis.lti.LTIPlant` of the Jacobians at the
operating point by central differences (step ``1e-6 max(1, |x_j|)``), for frequency goals.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize

from pidgym.analysis.lti import LTIPlant
from pidgym.errors import ConfigError, ShapeError


@dataclass(frozen=True, eq=False)
class ODEPlant:
    """A nonlinear SISO plant written by the user for batched numpy.

    Attributes
    ----------
    f : callable
        ``f(t, x (n, nx), u (n,), p) -> (n, nx)``, state derivative.
    h : callable
        ``h(x (n, nx), p) -> (n,)``, output.
    x0 : ndarray, shape (nx,)
        Initial guess of the steady state.
    p : ndarray
        Float parameter vector passed to ``f`` and ``h``.
    u0 : float
        Input of the nominal operating point (loop tests and linearisation are around it).
    name : str
    """

    f: Callable[..., np.ndarray]
    h: Callable[..., np.ndarray]
    x0: np.ndarray
    p: np.ndarray = field(default_factory=lambda: np.zeros(0))
    u0: float = 0.0
    name: str = "ode"

    def __post_init__(self) -> None:
        x0 = np.asarray(self.x0, dtype=float).reshape(-1)
        object.__setattr__(self, "x0", x0)
        object.__setattr__(self, "p", np.asarray(self.p, dtype=float))
        if not (callable(self.f) and callable(self.h)):
            raise ConfigError("ODEPlant f and h must be callables f(t, x, u, p), h(x, p)")
        dx = np.asarray(self.f(0.0, x0[None, :], np.zeros(1), self.p))
        if dx.shape != (1, x0.size):
            raise ShapeError(f"f must return (n, {x0.size}) for x (n, {x0.size}), got {dx.shape}")
        y = np.asarray(self.h(x0[None, :], self.p))
        if y.shape != (1,):
            raise ShapeError(f"h must return (n,) for x (n, {x0.size}), got {y.shape}")

    @property
    def nx(self) -> int:
        """Number of states."""
        return int(self.x0.size)


def operating_point(plant: ODEPlant, u0: float | None = None) -> tuple[np.ndarray, float]:
    """Steady state ``x_op (nx,)`` and output ``y_op`` for the constant input ``u0``.

    ``u0`` defaults to ``plant.u0``.

    Raises
    ------
    ConfigError
        If ``scipy.optimize.root`` does not converge from ``plant.x0``.
    """
    u0 = plant.u0 if u0 is None else u0
    u = np.array([float(u0)])

    def rhs(x: np.ndarray) -> np.ndarray:
        return np.asarray(plant.f(0.0, x[None, :], u, plant.p))[0]

    sol = scipy.optimize.root(rhs, plant.x0, method="hybr", tol=1e-13)
    if not sol.success or not np.all(np.abs(rhs(sol.x)) <= 1e-9 * (1 + np.abs(sol.x).max())):
        raise ConfigError(f"no steady state found for u0={u0} from x0={plant.x0}: {sol.message}")
    x = sol.x
    return x, float(np.asarray(plant.h(x[None, :], plant.p))[0])


def linearize(plant: ODEPlant, u0: float | None = None) -> LTIPlant:
    """Jacobians ``A, B, C`` at the operating point of ``u0`` (central differences), ``D = 0``.

    ``u0`` defaults to ``plant.u0``.
    """
    u0 = plant.u0 if u0 is None else float(u0)
    x, _ = operating_point(plant, u0)
    n = x.size
    dx = 1e-6 * np.maximum(1.0, np.abs(x))
    du = 1e-6 * max(1.0, abs(u0))
    X = np.repeat(x[None, :], 2 * n + 2, axis=0)
    U = np.full(2 * n + 2, float(u0))
    for j in range(n):
        X[2 * j, j] += dx[j]
        X[2 * j + 1, j] -= dx[j]
    U[2 * n] += du
    U[2 * n + 1] -= du
    F = np.asarray(plant.f(0.0, X, U, plant.p))
    Y = np.asarray(plant.h(X, plant.p))
    A = np.empty((n, n))
    C = np.empty(n)
    for j in range(n):
        A[:, j] = (F[2 * j] - F[2 * j + 1]) / (2 * dx[j])
        C[j] = (Y[2 * j] - Y[2 * j + 1]) / (2 * dx[j])
    B = (F[2 * n] - F[2 * n + 1]) / (2 * du)
    return LTIPlant(A, B, C, 0.0, 0.0, None)
