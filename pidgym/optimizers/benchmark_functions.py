"""Batched benchmark functions with known optima, and shifted problems for the tests.

All functions take ``X`` of shape ``(n, dim)`` and return ``(n,)``; each has minimum 0.
:func:`shifted_problem` moves the optimum away from the centre of the box (so "converges to
the centre" cannot be faked; BAS and IBAS start at the centre), drawn from a seed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pidgym.errors import UnknownNameError
from pidgym.optimizers.space import SearchSpace


def sphere(X: np.ndarray) -> np.ndarray:
    """``sum x_i^2``; minimum 0 at the origin."""
    return np.einsum("ij,ij->i", X, X)


def rosenbrock(X: np.ndarray) -> np.ndarray:
    """``sum 100 (x_{i+1} - x_i^2)^2 + (1 - x_i)^2``; minimum 0 at ``(1, ..., 1)``."""
    a, b = X[:, :-1], X[:, 1:]
    return (100.0 * (b - a * a) ** 2 + (1.0 - a) ** 2).sum(axis=1)


def rastrigin(X: np.ndarray) -> np.ndarray:
    """``10 n + sum x_i^2 - 10 cos(2 pi x_i)``; minimum 0 at the origin."""
    return 10.0 * X.shape[1] + (X * X - 10.0 * np.cos(2.0 * np.pi * X)).sum(axis=1)


def ackley(X: np.ndarray) -> np.ndarray:
    """Ackley (a=20, b=0.2, c=2 pi); minimum 0 at the origin."""
    s1 = np.sqrt((X * X).mean(axis=1))
    s2 = np.cos(2.0 * np.pi * X).mean(axis=1)
    return np.maximum(-20.0 * np.exp(-0.2 * s1) - np.exp(s2) + 20.0 + np.e, 0.0)


FUNCTIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "sphere": sphere,
    "rosenbrock": rosenbrock,
    "rastrigin": rastrigin,
    "ackley": ackley,
}
_ARGMIN = {"sphere": 0.0, "rosenbrock": 1.0, "rastrigin": 0.0, "ackley": 0.0}


@dataclass(frozen=True)
class ShiftedProblem:
    """``f(x - x_opt + argmin_f)`` on the box ``[-half_width, half_width]^dim``.

    Attributes
    ----------
    name : str
    space : SearchSpace
    x_opt : ndarray, shape (dim,)
        Location of the minimum (value 0).
    """

    name: str
    space: SearchSpace
    x_opt: np.ndarray

    def __call__(self, X: np.ndarray) -> np.ndarray:
        return FUNCTIONS[self.name](X - self.x_opt + _ARGMIN[self.name])


def shifted_problem(
    name: str,
    dim: int,
    seed: int,
    half_width: float = 5.0,
    min_offset: float = 0.2,
    max_offset: float = 0.35,
) -> ShiftedProblem:
    """A shifted benchmark whose optimum is far from the centre of the box.

    Each coordinate of the optimum lies ``min_offset .. max_offset`` box widths from the
    centre (random sign), drawn from ``numpy.random.default_rng(seed)``.
    """
    if name not in FUNCTIONS:
        raise UnknownNameError(f"unknown function {name!r}; valid: {sorted(FUNCTIONS)}")
    rng = np.random.default_rng(seed)
    width = 2.0 * half_width
    mag = rng.uniform(min_offset, max_offset, dim) * width
    sign = np.where(rng.random(dim) < 0.5, -1.0, 1.0)
    space = SearchSpace([-half_width] * dim, [half_width] * dim)
    return ShiftedProblem(name, space, sign * mag)
