"""Fractional-order PID (FOPID, Podlubny's PI^λD^μ) with the output filter of eq. 22.

Continuous controller, parameters ``kp, ki, lam, kd, mu`` (and ``tf`` when ``tf="free"``)::

    C(s) = (Kp + Ki s^-λ + Kd s^μ) / (Tf s + 1),          0 < λ < 2,  0 < μ < 2

so ``λ = μ = 1`` is exactly the parallel filtered PID of eq. 22 (:mod:`pidgym.controllers.pid`).
``Tf`` is fixed by the ``tf`` option (default the paper's 0.0041 s) or tuned (``tf="free"``);
eq. 23 does not apply. :meth:`FOPID.frequency_response` uses the exact ``(jω)^±λ``.

Realisation for simulation. The integer parts are split off exactly,
``s^-λ = s^-1 · s^(1-λ)`` and ``s^μ = s · s^(μ-1)``, so the integral action (and with it the
rejection of gravity's constant load) is a true integrator; only the fractional remainders
``s^α`` with ``|α| < 1`` are approximated, by Oustaloup's filter ``O_α``
(:mod:`pidgym.controllers.oustaloup`, order ``N``, band :func:`~pidgym.controllers.oustaloup.
default_band` around ``omega_c``). States ``x = [e_f, I, z_λ (M), z_μ (M)]``, ``M = 2N + 1``::

    e_f' = (e - e_f)/Tf                         filtered error
    z_λ  : O_{1-λ} driven by e_f,  w = its output,   I' = w
    z_μ  : O_{μ-1} driven by ė_f = (e - e_f)/Tf,   v = its output
    u    = Kp e_f + Ki I + Kd v

i.e. ``U/E = (Kp + Ki O_{1-λ}(s)/s + Kd s O_{μ-1}(s))/(Tf s + 1)``. An order equal to 1 drops
its filter (``O_0 = 1``). The continuous system is discretised with the bilinear transform
(``method="tustin"``, default, as the PID) or ZOH; rows with ``λ = μ = 1`` take the PID path
(:func:`pidgym.controllers.pid.discretize`) and give the PID's coefficients exactly. The
integrator ``I`` is the state held by conditional-integration anti-windup.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pidgym.controllers.oustaloup import DEFAULT_N, default_band, oustaloup_ss
from pidgym.controllers.structure_base import (
    N_IN,
    ControllerStructure,
    DiscreteController,
    Parameter,
    c2d_batch,
    check_ts,
    jomega,
    pid_parameter,
)
from pidgym.errors import ConfigError, GainError

__all__ = ["DEFAULT_OMEGA_C", "FOPID", "PAPER_TF", "pid_discrete_controller"]

PAPER_TF = 0.0041  #: the paper's derivative-filter time constant (s), eq. 32
DEFAULT_OMEGA_C = math.sqrt(50.0 * 150.0)
"""Default design crossover (rad/s) that centres the Oustaloup band: the geometric centre of
the paper's crossover specification ``[50, 150]`` rad/s, 86.6 rad/s."""


def pid_discrete_controller(coef: np.ndarray, ts: float, method: str) -> DiscreteController:
    """The packed PID coefficients ``(n, 7)`` of :func:`pidgym.controllers.pid.discretize` as a
    two-state :class:`DiscreteController` on the error input (``x = [e_f-like, I]``).

    The entries are copied, not recomputed, so the generic kernel reproduces the PID's
    arithmetic (``Ad[0, 1] = 0``, ``Ad[1, 1] = 1``; the integrator is state 1).
    """
    n = coef.shape[0]
    ad = np.zeros((n, 2, 2))
    ad[:, 0, 0] = coef[:, 0]
    ad[:, 1, 0] = coef[:, 1]
    ad[:, 1, 1] = 1.0
    bd = np.zeros((n, 2, N_IN))
    bd[:, 0, 0] = coef[:, 2]
    bd[:, 1, 0] = coef[:, 3]
    cd = np.stack([coef[:, 4], coef[:, 5]], axis=1)
    dd = np.zeros((n, N_IN))
    dd[:, 0] = coef[:, 6]
    integ = np.zeros((n, 2))
    integ[:, 1] = 1.0
    return DiscreteController(ad, bd, np.zeros((n, 2)), cd, dd, integ, float(ts), method)


def merge_rows(parts: list[tuple[np.ndarray, DiscreteController]], n: int) -> DiscreteController:
    """Scatter row groups ``(row indices, controllers)`` into one padded controller of ``n``."""
    nx = max(p.nx for _, p in parts)
    parts = [(i, p.padded(nx)) for i, p in parts]  # padded() fills init with zeros
    first = parts[0][1]
    out = {
        k: np.zeros((n,) + getattr(first, k).shape[1:])
        for k in ("ad", "bd", "bu", "cd", "dd", "integrator", "init")
    }
    for idx, p in parts:
        for k in out:
            out[k][idx] = getattr(p, k)
    return DiscreteController(ts=first.ts, method=first.method, **out)


class FOPID(ControllerStructure):
    """FOPID structure (see the module docstring).

    Parameters
    ----------
    tf : float or "free"
        Filter time constant (s), default :data:`PAPER_TF`; ``"free"`` adds a sixth column.
    order : int
        Oustaloup ``N`` (``2N + 1`` pole-zero pairs per fractional branch), default 4.
    omega_c : float
        Crossover around which the Oustaloup band is centred (rad/s), default 86.6.
    band : (float, float), optional
        Explicit Oustaloup band ``(ω_b, ω_h)`` rad/s, overriding ``omega_c``.
    method : {"tustin", "zoh"}
        Discretisation, default ``"tustin"``.
    """

    name = "fopid"

    def __init__(
        self,
        tf: float | str = PAPER_TF,
        order: int = DEFAULT_N,
        omega_c: float = DEFAULT_OMEGA_C,
        band: tuple[float, float] | None = None,
        method: str = "tustin",
    ) -> None:
        if tf != "free" and not (isinstance(tf, int | float) and tf > 0 and math.isfinite(tf)):
            raise ConfigError(f"tf must be a positive time constant in s or 'free', got {tf!r}")
        if method not in ("tustin", "zoh"):
            raise ConfigError(f"method must be 'tustin' or 'zoh' for fopid, got {method!r}")
        if not (isinstance(order, int) and order >= 1):
            raise ConfigError(f"order must be an integer >= 1 (Oustaloup N), got {order!r}")
        if not (omega_c > 0 and math.isfinite(omega_c)):
            raise ConfigError(f"omega_c must be a positive frequency in rad/s, got {omega_c!r}")
        if band is not None and not (0 < band[0] < band[1]):
            raise ConfigError(
                f"band must be (omega_b, omega_h) with 0 < omega_b < omega_h, got {band}"
            )
        self.tf = tf
        self.order = order
        self.omega_c = float(omega_c)
        self.band = band
        self.method = method

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        orders = dict(domain=(0.0, 2.0), open_domain=True)
        ps = (
            pid_parameter("kp", "1/s^2", "proportional gain"),
            pid_parameter("ki", "1/s^(2+lam)", "integral gain"),
            Parameter("lam", "-", 0.5, 1.5, False, "integral order λ", **orders),
            pid_parameter("kd", "1/s^(2-mu)", "derivative gain"),
            Parameter("mu", "-", 0.5, 1.5, False, "derivative order μ", **orders),
        )
        if self.tf == "free":
            ps = ps + (pid_parameter("tf", "s", "output filter time constant"),)
        return ps

    def unpack(self, P: Any) -> tuple[np.ndarray, ...]:
        """Checked ``(kp, ki, lam, kd, mu, tf)`` columns, each ``(n,)``."""
        P = self.check(P)
        self.positive(P, "kp")
        kp, ki, lam, kd, mu = (self.column(P, c) for c in ("kp", "ki", "lam", "kd", "mu"))
        for nm, col in (("ki", ki), ("kd", kd)):
            if np.any(col < 0):
                i = int(np.argmax(col < 0))
                raise GainError(f"{nm}[{i}] = {col[i]} must be >= 0 for fopid")
        for nm, col in (("lam", lam), ("mu", mu)):
            bad = (col <= 0) | (col >= 2)
            if bad.any():
                i = int(np.argmax(bad))
                raise GainError(f"{nm}[{i}] = {col[i]} must lie in (0, 2) for fopid")
        if self.tf == "free":
            self.positive(P, "tf")
            tf = self.column(P, "tf")
        else:
            tf = np.full(P.shape[0], float(self.tf))
        return kp, ki, lam, kd, mu, tf

    def frequency_response(self, P: Any, omega: Any) -> np.ndarray:
        """Exact ``C(jω) = (Kp + Ki (jω)^-λ + Kd (jω)^μ)/(1 + j Tf ω)`` ``(n, m)``."""
        kp, ki, lam, kd, mu, tf = (c[:, None] for c in self.unpack(P))
        jw = jomega(omega)
        return (kp + ki * jw ** (-lam) + kd * jw**mu) / (1.0 + tf * jw)

    def oustaloup_band(self, ts: float) -> tuple[float, float]:
        """The band ``(ω_b, ω_h)`` (rad/s) used at control period ``ts``."""
        return self.band if self.band is not None else default_band(self.omega_c, ts)

    def continuous_ss(
        self, P: Any, ts: float = 1e-3
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The rational realisation ``(A (n, nx, nx), B (n, nx), C (n, nx), D (n,))`` from the
        error to ``u`` (module docstring), with both Oustaloup branches (``nx = 2 + 2M``;
        an integer order gives a decoupled branch, ``O_0 = 1`` exactly)."""
        kp, ki, lam, kd, mu, tf = self.unpack(P)
        wb, wh = self.oustaloup_band(ts)
        al, bl, cl, dl = oustaloup_ss(1.0 - lam, wb, wh, self.order)
        am, bm, cm, dm = oustaloup_ss(mu - 1.0, wb, wh, self.order)
        n, m = bl.shape
        nx = 2 + 2 * m
        A = np.zeros((n, nx, nx))
        B = np.zeros((n, nx))
        C = np.zeros((n, nx))
        itf = 1.0 / tf
        sl = slice(2, 2 + m)
        sm = slice(2 + m, 2 + 2 * m)
        A[:, 0, 0] = -itf
        B[:, 0] = itf
        # integral branch: z_l' = Al z_l + Bl e_f ; I' = Cl z_l + Dl e_f
        A[:, sl, sl] = al
        A[:, sl, 0] = bl
        A[:, 1, sl] = cl
        A[:, 1, 0] = dl
        # derivative branch driven by d = (e - e_f)/Tf ; v = Cm z_m + Dm d
        A[:, sm, sm] = am
        A[:, sm, 0] = -bm * itf[:, None]
        B[:, sm] = bm * itf[:, None]
        C[:, 0] = kp - kd * dm * itf
        C[:, 1] = ki
        C[:, sm] = kd[:, None] * cm
        D = kd * dm * itf
        return A, B, C, D

    def discretize(self, P: Any, ts: float) -> DiscreteController:
        """Per-row discrete FOPID; ``λ = μ = 1`` rows are the PID's exact coefficients."""
        from pidgym.controllers.pid import PIDGains, discretize

        ts = check_ts(ts)
        P = self.check(P)
        kp, ki, lam, kd, mu, tf = self.unpack(P)
        n = P.shape[0]
        integer = (lam == 1.0) & (mu == 1.0)
        parts: list[tuple[np.ndarray, DiscreteController]] = []
        if integer.any():
            idx = np.nonzero(integer)[0]
            g = PIDGains.parallel(kp[idx], ki[idx], kd[idx], tf[idx])
            parts.append(
                (idx, pid_discrete_controller(discretize(g, ts, self.method).coef, ts, self.method))
            )
        if (~integer).any():
            idx = np.nonzero(~integer)[0]
            A, B, C, D = self.continuous_ss(P[idx], ts)
            ad, bd, cd, dd = c2d_batch(
                A, B[:, :, None], C[:, None, :], D[:, None, None], ts, self.method
            )
            k = idx.size
            nx = A.shape[1]
            bfull = np.zeros((k, nx, N_IN))
            bfull[:, :, 0] = bd[:, :, 0]
            dfull = np.zeros((k, N_IN))
            dfull[:, 0] = dd[:, 0, 0]
            integ = np.zeros((k, nx))
            integ[:, 1] = 1.0
            parts.append(
                (
                    idx,
                    DiscreteController(
                        ad, bfull, np.zeros((k, nx)), cd[:, 0, :], dfull, integ, ts, self.method
                    ),
                )
            )
        return merge_rows(parts, n)
