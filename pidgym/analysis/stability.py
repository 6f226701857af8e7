"""Exact stability of the digital loop: spectral radius of the closed loop with its dead time.

Two exact methods, same number:

* ``"eig"``: eigenvalues of the closed-loop matrix of the ZOH-sampled plant, its dead-time
  buffer (``m + 1`` states) and the digital law (3 states); ``O((nx + m)^3)`` per row.
* ``"schur"``: the closed-loop characteristic polynomial
  ``χ(z) = Dc(z) Dp(z) z^m + Nc(z) Np(z)`` (controller ``C_d = Nc/Dc`` of
  :mod:`pidgym.controllers.loop_pid`, delay-free sampled plant ``Np/Dp``) and the
  Schur–Cohn recursion (Marden, *Geometry of Polynomials*, 1966, sec. 42): all roots of
  ``p(z) = Σ a_j z^j`` lie in ``|z| < 1`` iff ``|a_0| < |a_N|`` and the same holds, recursively,
  for ``(a_N p(z) − a_0 p*(z))/z``. The spectral radius is the smallest ``r`` for which
  ``p(r z)`` passes, found by 30 bisection steps (step 1e-9; capped at 1e3);
  ``O((nx + m)^2)`` per step, compiled. Rows with ``ki = 0`` use ``"eig"``.

``"auto"`` (default) uses ``"schur"`` when the dead time spans more than 16 samples.
With ``ki = 0`` the undriven integrator mode (z = 1) is left out (it stays at zero).
"""

from __future__ import annotations

import functools
import warnings

import numpy as np
import scipy.signal

from pidgym.analysis.lti import DiscretePlant
from pidgym.controllers.loop_pid import LoopPIDConfig, discrete_controller_ss
from pidgym.errors import ConfigError
from pidgym.jit import kernel

AUTO_SCHUR_MIN_DELAY = 16
"""``"auto"`` switches to the Schur–Cohn path above this many dead-time samples."""
R_MAX = 1e3


def _eig_radius(dplant: DiscretePlant, G: np.ndarray, config: LoopPIDConfig) -> np.ndarray:
    Ac, Bc, Cc, Dc = discrete_controller_ss(G, dplant.h, config.filter)
    idle = np.zeros(Bc.shape, bool)
    idle[:, 0] = G[:, 1] == 0.0  # ki = 0: undriven integrator
    return realisation_spectral_radius(dplant, Ac, Bc, Cc, Dc, idle)


def realisation_spectral_radius(
    dplant: DiscretePlant,
    Ac: np.ndarray,
    Bc: np.ndarray,
    Cc: np.ndarray,
    Dc: np.ndarray,
    idle: np.ndarray | None = None,
) -> np.ndarray:
    """Spectral radius ``(n,)`` of the sampled plant (with its dead-time buffer) closed by any
    discrete controllers ``x+ = Ac x + Bc y``, ``u = Cc x + Dc y`` (``(n, nc, nc)``,
    ``(n, nc)``, ``(n, nc)``, ``(n,)``; e.g. :meth:`pidgym.controllers.structure_base.
    DiscreteController.measurement_ss`), by eigenvalues.

    ``idle (n, nc)`` marks controller states with ``Ac[i, i] = 1`` that the loop never
    drives or never sees (an integrator with a zero gain): their mode ``z = 1`` is moved to
    ``z = 0`` (it stays constant and does not act on the loop).
    """
    Ap, Bp, Cp = dplant.augmented()
    n, nc = Bc.shape
    nz = Ap.shape[0]
    A = np.zeros((n, nz + nc, nz + nc))
    A[:, :nz, :nz] = Ap + Dc[:, None, None] * np.outer(Bp, Cp)
    A[:, :nz, nz:] = Bp[None, :, None] * Cc[:, None, :]
    A[:, nz:, :nz] = Bc[:, :, None] * Cp[None, None, :]
    A[:, nz:, nz:] = Ac
    if idle is not None:
        rows, states = np.nonzero(idle)
        A[rows, nz + states, nz + states] = 0.0
    ok = np.all(np.isfinite(A), axis=(1, 2))
    rho = np.full(n, np.inf)
    if ok.any():
        rho[ok] = np.abs(np.linalg.eigvals(A[ok])).max(axis=1)
    return rho


def idle_integrators(
    Ac: np.ndarray, Bc: np.ndarray, Cc: np.ndarray, integrator: np.ndarray
) -> np.ndarray:
    """``(n, nc)`` mask of the integrator states (``integrator`` flags, ``Ac[i, i] = 1``)
    that are undriven (zero input and no other state feeding them) or unseen (zero output
    weight and feeding no other state): the ``idle`` argument of
    :func:`realisation_spectral_radius`."""
    nc = Bc.shape[1]
    off = ~np.eye(nc, dtype=bool)
    diag = np.diagonal(Ac, axis1=1, axis2=2)
    undriven = (Bc == 0.0) & ~np.any((Ac != 0.0) & off[None], axis=2)
    unseen = (Cc == 0.0) & ~np.any((Ac != 0.0) & off[None], axis=1)
    return (integrator != 0.0) & (diag == 1.0) & (undriven | unseen)


@functools.lru_cache(maxsize=256)
def plant_polynomials(dplant: DiscretePlant) -> tuple[np.ndarray, np.ndarray]:
    """``Np, Dp`` (descending powers of z) of the sampled plant without its ``z^{-m}``.

    Cached per plant object (immutable); callers must not modify the arrays.
    """
    n = dplant.nx
    A = np.zeros((n + 1, n + 1))
    A[:n, :n] = dplant.Phi
    A[:n, n] = dplant.G1
    B = np.zeros(n + 1)
    B[:n] = dplant.G0
    B[n] = 1.0
    C = np.append(dplant.C, dplant.D)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", scipy.signal.BadCoefficients)
        num, den = scipy.signal.ss2tf(A, B[:, None], C[None, :], [[0.0]])
    return np.atleast_1d(num[0]), np.atleast_1d(den)


def _batched_polymul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise product of polynomials ``a (n, p)`` and one ``b (q,)``: ``(n, p + q - 1)``."""
    out = np.zeros((a.shape[0], a.shape[1] + b.size - 1))
    for j in range(a.shape[1]):
        out[:, j : j + b.size] += a[:, j : j + 1] * b[None, :]
    return out


def characteristic_polynomial(
    dplant: DiscretePlant, G: np.ndarray, config: LoopPIDConfig
) -> np.ndarray:
    """``χ(z)`` per row, ascending powers, shape ``(n, deg + 1)`` (module docstring).

    All rows at once: every factor has a fixed degree, with descending-power coefficients
    linear in ``kp, ki, kd`` (``tf`` enters the filter pole only).
    """
    num_p, den_p = plant_polynomials(dplant)
    num_p = np.trim_zeros(num_p, "f") if np.any(num_p) else np.zeros(1)
    h, m = dplant.h, dplant.m
    G = np.asarray(G, dtype=float)
    kp, ki, kd, tf = (G[:, j : j + 1] for j in range(4))
    zero = np.zeros_like(kp)
    pole = np.hstack([tf + h, -tf])  # (tf + h) z - tf
    dc = np.hstack([tf + h, -(tf + h) - tf, tf])  # (z - 1) * pole
    d2 = np.array([1.0, -2.0, 1.0])[None, :] * kd  # kd (z - 1)^2
    if config.filter == "derivative":
        nc = kp * dc + np.hstack([zero, ki * h * pole]) + d2
    else:
        nc = np.hstack([kp * h, -kp * h + ki * h * h, zero]) + d2
    left = np.hstack([_batched_polymul(dc, den_p), np.zeros((G.shape[0], m))])  # times z^m
    right = _batched_polymul(nc, num_p)
    width = max(left.shape[1], right.shape[1])
    chi = np.zeros((G.shape[0], width))
    chi[:, width - left.shape[1] :] += left
    chi[:, width - right.shape[1] :] += right
    return np.ascontiguousarray(chi[:, ::-1])


@kernel
def _schur_stable(a: np.ndarray, r: float, w: np.ndarray, t: np.ndarray) -> bool:
    """Whether every root of ``Σ a_j (r z)^j`` lies strictly inside the unit circle."""
    deg = a.shape[0] - 1
    while deg > 0 and a[deg] == 0.0:
        deg -= 1
    if r > 1.0:  # a_j r^(j - deg): no overflow
        for j in range(deg + 1):
            w[j] = a[j] * r ** (j - deg)
    else:
        for j in range(deg + 1):
            w[j] = a[j] * r**j
    while deg > 0:
        an = w[deg]
        a0 = w[0]
        if not (abs(a0) < abs(an)):
            return False
        s = 0.0
        for j in range(1, deg + 1):
            t[j - 1] = an * w[j] - a0 * w[deg - j]
            s = max(s, abs(t[j - 1]))
        deg -= 1
        if not (s > 0.0):
            return False
        for j in range(deg + 1):
            w[j] = t[j] / s
    return True


@kernel
def schur_radius_k(coef: np.ndarray, n_iter: int, r_max: float) -> np.ndarray:
    """Spectral radius ``(n,)`` of the ascending polynomials ``coef (n, N + 1)`` by bisection."""
    n, m = coef.shape
    out = np.empty(n)
    w = np.empty(m)
    t = np.empty(m)
    for i in range(n):
        a = coef[i]
        lo = 0.0
        hi = 1.0
        while not _schur_stable(a, hi, w, t):
            lo = hi
            hi *= 2.0
            if hi > r_max:
                break
        if hi > r_max:
            out[i] = r_max
            continue
        for _ in range(n_iter):
            mid = 0.5 * (lo + hi)
            if _schur_stable(a, mid, w, t):
                hi = mid
            else:
                lo = mid
        out[i] = hi
    return out


def closed_loop_spectral_radius(
    dplant: DiscretePlant, G: np.ndarray, config: LoopPIDConfig, method: str = "auto"
) -> np.ndarray:
    """Spectral radius ``(n,)`` of the digital closed loop (module docstring for ``method``)."""
    if method not in ("auto", "eig", "schur"):
        raise ConfigError(f"method must be 'auto', 'eig' or 'schur', got {method!r}")
    G = np.asarray(G, dtype=float)
    use_schur = method == "schur" or (method == "auto" and dplant.m > AUTO_SCHUR_MIN_DELAY)
    rho = np.empty(G.shape[0])
    sch = (G[:, 1] > 0.0) & np.all(np.isfinite(G), axis=1) if use_schur else np.zeros(0, bool)
    if use_schur and sch.any():
        coef = np.ascontiguousarray(characteristic_polynomial(dplant, G[sch], config))
        rho[sch] = schur_radius_k(coef, 30, R_MAX)
    rest = ~sch if use_schur else np.ones(G.shape[0], bool)
    if rest.any():
        rho[rest] = _eig_radius(dplant, G[rest], config)
    return rho
