"""Frequency-domain figures of the loop ``L = C·P`` for a population of loop PI/PID controllers.

Loop (``analyze_loop(..., sampled=False)``, default): continuous ``C(jω)`` of
:mod:`pidgym.controllers.loop_pid` times ``P(jω) e^{-jωL}``. ``sampled=True``: the digital law
``C_d(e^{jωh})`` times the ZOH-sampled plant ``P_d(e^{jωh})`` (with the dead time), on
frequencies up to the Nyquist frequency ``π/h``. ``S = 1/(1 + L)``, ``T = L/(1 + L)``.

Definitions (all vectorised over the population ``(n,)``):

* **Grid**: ``n_grid`` log-spaced frequencies (default 2000) spanning three decades beyond the
  plant's nonzero poles, zeros and ``1/L`` (``1e-4..1e4`` rad/s if there are none); with dead
  time the upper end is capped where a grid step reaches π/8 rad of ``ωL`` (so every phase
  crossover is resolved); sampled: up to ``π/h``. Plant-only, so a row's figures do not depend
  on the rest of the population. ``omega`` overrides it.
* **Peaks** ``Ms = max|S|``, ``Mt = max|T|``, noise gain ``max|C S|`` and ``max|S − 1/2|`` (for
  the disk margin): the grid maximum, then golden-section search on ``log ω`` inside the
  bracket of the two neighbouring grid points (``n_refine`` = 12 steps, bracket shrunk by
  ``0.618^12 ≈ 3e-3``). A maximum at a grid end is not refined (the sup is at the end).
* **Gain margins**: every phase crossover (``Im L`` changes sign with ``Re L < 0``) refined by
  32 bisection steps on ``log ω`` (bracket ``2^-32`` of a grid step); ``GM = −1/Re L``.
  ``gm_upper_db`` is the smallest margin above 0 dB, ``gm_lower_db`` the largest below (a
  conditionally stable loop, typical with integral action and dead time); ``gain_margin_db``
  is the one closest to 0 dB (the choice of python-control's ``stability_margins``).
  No crossover: ``+inf`` (upper), ``-inf`` (lower).
* **Phase margin** and **gain crossover** ``ω_c``: every crossing of ``|L| = 1`` refined by
  bisection; ``PM = (∠L mod 360°) − 180°``; reported is the crossing with the smallest ``|PM|``
  (python-control's choice). No crossing: NaN with a reason.
* **Disk margin** (balanced, skew 0; Seiler, Packard & Gahinet 2020, *IEEE Control Systems
  Magazine* 40(3)): ``α = 1/max|S − 1/2|``.
* **Stability** (exact for the simulated loop): spectral radius ``ρ`` of the closed-loop matrix
  of the ZOH-sampled plant with its dead-time buffer and the digital law (no limits); stable
  iff ``ρ < 1`` (:mod:`pidgym.analysis.stability`: eigenvalues, or the Schur–Cohn
  test of the characteristic polynomial for long dead times). With ``ki = 0`` the undriven
  integrator mode (z = 1) is left out. The frequency figures are those
  of the frequency response whatever the stability; for an unstable row they are not norms
  and the reason string says so.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable, Collection
from dataclasses import dataclass

import numpy as np
import scipy.signal

from pidgym.analysis.lti import DiscretePlant, LTIPlant, discretize
from pidgym.analysis.peaks import GOLDEN, peaks_k
from pidgym.analysis.stability import (
    closed_loop_spectral_radius,
    idle_integrators,
    realisation_spectral_radius,
)
from pidgym.controllers.loop_pid import (
    LoopPIDConfig,
    controller_response,
    discrete_controller_response,
)
from pidgym.controllers.structure_base import ControllerStructure, DiscreteController, ss_response
from pidgym.errors import ConfigError

FIGURES = ("ms", "mt", "noise_gain", "disk", "margins")
"""Selectable figure groups of :func:`analyze_loop` (``margins``: gain and phase margins)."""


@dataclass(frozen=True, eq=False)
class LoopAnalysis:
    """Per-row frequency-domain figures (shape ``(n,)`` each; angles deg, frequencies rad/s).

    ``gm_all_db[i]`` lists every phase-crossover gain margin of row ``i`` (dB) at
    ``wpc_all[i]``; ``reasons[i]`` explains NaN/inf entries ("" when all are defined).
    """

    stable: np.ndarray
    spectral_radius: np.ndarray
    ms: np.ndarray
    ms_omega: np.ndarray
    mt: np.ndarray
    mt_omega: np.ndarray
    noise_gain: np.ndarray
    disk_margin: np.ndarray
    gain_margin_db: np.ndarray
    gm_upper_db: np.ndarray
    gm_lower_db: np.ndarray
    phase_crossover_rad_s: np.ndarray
    phase_margin_deg: np.ndarray
    crossover_rad_s: np.ndarray
    gm_all_db: tuple[np.ndarray, ...]
    wpc_all: tuple[np.ndarray, ...]
    reasons: tuple[str, ...]


@functools.lru_cache(maxsize=256)
def _plant_zpk(plant: LTIPlant | DiscretePlant) -> tuple[np.ndarray, np.ndarray, float]:
    """Zeros, poles, gain of the (delay-free) plant; cached per plant object (immutable)."""
    if isinstance(plant, LTIPlant):
        return plant.zpk()
    n = plant.nx  # [x; v_{k-1}] with input v_k, output y_k (z^{-m} applied separately)
    A = np.zeros((n + 1, n + 1))
    A[:n, :n] = plant.Phi
    A[:n, n] = plant.G1
    B = np.zeros(n + 1)
    B[:n] = plant.G0
    B[n] = 1.0
    C = np.append(plant.C, plant.D)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", scipy.signal.BadCoefficients)
        z, p, k = scipy.signal.ss2zpk(A, B[:, None], C[None, :], [[0.0]])
    return np.atleast_1d(z).astype(complex), np.atleast_1d(p).astype(complex), float(k)


class _PIDRows:
    """``C(ω)`` of loop PI/PID gain rows ``G (n, 4)`` (continuous or the digital law)."""

    def __init__(self, G: np.ndarray, filt: str, period: float, sampled: bool):
        self.G, self.filter, self.h, self.sampled = G, filt, period, sampled

    def __call__(self, rows: np.ndarray, w: np.ndarray) -> np.ndarray:
        G = self.G[rows]
        if self.sampled:
            return discrete_controller_response(G, w, self.h, self.filter)
        return controller_response(G, w, self.filter)


class _StructureRows:
    """``C(ω)`` of a structure's parameter rows: the exact ``C(jω)`` of the structure, or
    the sampled ``C_d(e^{jωh})`` of its discrete realisation (the one that is simulated)."""

    def __init__(
        self, structure: ControllerStructure, P: np.ndarray, dc: DiscreteController, sampled: bool
    ):
        self.structure, self.P, self.sampled, self.h = structure, P, sampled, dc.ts
        self.ss = dc.measurement_ss()

    def __call__(self, rows: np.ndarray, w: np.ndarray) -> np.ndarray:
        """``w`` is ``(1, m)`` (shared) or ``(k, m)`` (one grid per row of ``rows``)."""
        if self.sampled:
            ac, bc, cc, dc = (a[rows] for a in self.ss)
            return -ss_response(ac, bc, cc, dc, np.exp(1j * w * self.h))
        if w.shape[0] == 1:
            return self.structure.frequency_response(self.P[rows], w[0])
        return self.structure.response_per_row(self.P[rows], w)


class _LoopResponse:
    """``L(ω)``, ``C(ω)`` for row subsets at per-row frequencies (zpk plant evaluation)."""

    def __init__(
        self,
        plant: LTIPlant | DiscretePlant,
        controller: Callable[[np.ndarray, np.ndarray], np.ndarray],
        period: float,
        sampled: bool,
    ):
        self.ctrl = controller
        self.sampled = sampled
        self.h = period
        if sampled:
            self.dp = plant if isinstance(plant, DiscretePlant) else discretize(plant, self.h)
            self.z, self.p, self.k = _plant_zpk(self.dp)
        else:
            self.z, self.p, self.k = _plant_zpk(plant)
            self.delay = plant.delay

    def plant(self, w: np.ndarray) -> np.ndarray:
        s = np.exp(1j * w * self.h) if self.sampled else 1j * w
        out = np.full(w.shape, self.k, dtype=complex)
        for zi in self.z:
            out = out * (s - zi)
        for pi in self.p:
            out = out / (s - pi)
        if self.sampled:
            return out * s ** (-float(self.dp.m))
        return out * np.exp(-1j * w * self.delay)

    def controller(self, rows: np.ndarray, w: np.ndarray) -> np.ndarray:
        return self.ctrl(rows, w)

    def both(self, rows: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = self.controller(rows, w)
        return c, c * self.plant(w)


def frequency_grid(
    plant: LTIPlant, config: LoopPIDConfig, sampled: bool, n_grid: int = 2000
) -> np.ndarray:
    """The default log grid ``(n_grid,)`` rad/s of :func:`analyze_loop` (module docstring).

    It depends on the plant only (so a row's figures do not depend on the other rows).
    """
    f = plant.characteristic_frequencies() if not plant.is_discrete else np.zeros(0)
    lo = f.min() / 1e3 if f.size else 1e-4
    hi = f.max() * 1e3 if f.size else 1e4
    if plant.delay > 0:  # resolve the phase of e^{-jωL}: grid step < π/8 rad of ωL
        hi = min(hi, np.pi / 8 * n_grid / (plant.delay * np.log(hi / lo)))
    if sampled or plant.is_discrete:
        hi = np.pi / config.period * (1.0 - 1e-9)
        lo = min(lo, hi / 1e4)
    return np.logspace(np.log10(lo), np.log10(hi), int(n_grid))


@functools.lru_cache(maxsize=256)
def _default_grid(
    plant: LTIPlant, dp: DiscretePlant, sampled: bool, config: LoopPIDConfig, n_grid: int
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`frequency_grid` and the plant's response on it, cached (plant-only work)."""
    w = frequency_grid(plant, config, sampled, n_grid)
    resp = _LoopResponse(dp if sampled else plant, _PIDRows(np.zeros((0, 4)), "", 0.0, False),
                         config.period, sampled)  # fmt: skip
    Pg = np.ascontiguousarray(resp.plant(w))
    return w, Pg  # callers only read them


def _crossings(g: np.ndarray, extra_ok: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(row, left grid index) of every sign change of ``g (n, m)`` (where ``extra_ok``)."""
    sg = np.signbit(g)
    ch = (sg[:, 1:] != sg[:, :-1]) & np.isfinite(g[:, 1:]) & np.isfinite(g[:, :-1])
    if extra_ok is not None:
        ch &= extra_ok
    return np.nonzero(ch)


def _bisect(
    fun: Callable[[np.ndarray, np.ndarray], np.ndarray],
    rows: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    n_iter: int = 32,
) -> np.ndarray:
    """Root of ``fun(rows, exp(u))`` in ``u in [a, b]`` with a sign change, per entry."""
    fa = fun(rows, np.exp(a)[:, None])[:, 0]
    for _ in range(n_iter):
        mid = 0.5 * (a + b)
        fm = fun(rows, np.exp(mid)[:, None])[:, 0]
        same = np.signbit(fm) == np.signbit(fa)
        a = np.where(same, mid, a)
        fa = np.where(same, fm, fa)
        b = np.where(same, b, mid)
    return np.exp(0.5 * (a + b))


def analyze_loop(
    plant: LTIPlant,
    G: np.ndarray,
    config: LoopPIDConfig,
    *,
    sampled: bool = False,
    omega: np.ndarray | None = None,
    n_grid: int = 2000,
    n_refine: int = 12,
    dplant: DiscretePlant | None = None,
    figures: Collection[str] | None = None,
) -> LoopAnalysis:
    """Frequency-domain figures of ``L = C P`` for gains ``G (n, 4)`` (module docstring).

    Parameters
    ----------
    plant : LTIPlant
    G : ndarray, shape (n, 4)
        Parallel gains kp, ki, kd, tf (:func:`pidgym.controllers.loop_pid.parallel_gains`).
    config : LoopPIDConfig
    sampled : bool
        Analyse the sampled-data loop (digital law, ZOH plant) instead of the continuous one.
        A discrete plant is always analysed sampled.
    omega : ndarray, shape (m,), optional
        Frequency grid, rad/s (default :func:`frequency_grid`).
    dplant : DiscretePlant, optional
        The plant sampled at ``config.period`` (computed when omitted).
    n_refine : int
        Golden-section steps of every peak refinement.
    figures : collection of str, optional
        Subset of :data:`FIGURES` to compute (default all); the others are NaN ("not
        computed" in the reasons). Stability is always computed.
    """
    figs = _figure_set(figures)
    G = np.ascontiguousarray(G, dtype=float)
    n = G.shape[0]
    sampled = sampled or plant.is_discrete
    dp = dplant if dplant is not None else discretize(plant, config.period)
    rows = _PIDRows(G, config.filter, config.period, sampled)
    resp = _LoopResponse(dp if sampled else plant, rows, config.period, sampled)
    w, Pg = _grid(resp, plant, dp, sampled, config, omega, n_grid)

    def peaks(want: np.ndarray, vals: np.ndarray, wpk: np.ndarray) -> None:
        peaks_k(
            G, w, Pg, resp.z, resp.p, resp.k, 0.0 if sampled else resp.delay, sampled,
            config.period, dp.m if sampled else 0, config.filter == "output", want, n_refine,
            vals, wpk,
        )  # fmt: skip

    rho = closed_loop_spectral_radius(dp, G, config)
    return _figures(resp, w, Pg, n, figs, peaks, rho)


def analyze_structure_loop(
    plant: LTIPlant,
    structure: ControllerStructure,
    P: np.ndarray,
    config: LoopPIDConfig,
    *,
    sampled: bool = False,
    omega: np.ndarray | None = None,
    n_grid: int = 2000,
    n_refine: int = 12,
    dplant: DiscretePlant | None = None,
    figures: Collection[str] | None = None,
    controller: DiscreteController | None = None,
) -> LoopAnalysis:
    """The figures of :func:`analyze_loop` for any controller structure's rows ``P (n, k)``.

    Continuous (default): ``C(jω)`` is the structure's exact
    :meth:`~pidgym.controllers.structure_base.ControllerStructure.frequency_response` (FOPID's
    exact ``(jω)^α``, ADRC's and 2-DOF PID's linear feedback part). ``sampled=True``: the
    feedback response ``C_d(e^{jωh})`` of the discrete realisation (``controller``, default
    ``structure.discretize(P, config.period)``) — the one the loop simulator runs — times the
    ZOH plant. Peaks are refined by the same golden-section search as the PID's (in numpy),
    margins by the same bisection; stability is the spectral radius of the sampled plant
    closed by the realisation (:func:`pidgym.analysis.stability.realisation_spectral_radius`,
    eigenvalues). ``config`` gives the control period (its PI/PID fields are not used).
    """
    figs = _figure_set(figures)
    P = structure.check(P)
    n = P.shape[0]
    sampled = sampled or plant.is_discrete
    dp = dplant if dplant is not None else discretize(plant, config.period)
    dc = controller if controller is not None else structure.discretize(P, config.period)
    rows = _StructureRows(structure, P, dc, sampled)
    resp = _LoopResponse(dp if sampled else plant, rows, config.period, sampled)
    w, Pg = _grid(resp, plant, dp, sampled, config, omega, n_grid)

    def peaks(want: np.ndarray, vals: np.ndarray, wpk: np.ndarray) -> None:
        _peaks_numpy(resp, n, w, Pg, want, n_refine, vals, wpk)

    ac, bc, cc, dcc = dc.measurement_ss()
    idle = idle_integrators(ac, bc, cc, dc.integrator)
    rho = realisation_spectral_radius(dp, ac, bc, cc, dcc, idle)
    return _figures(resp, w, Pg, n, figs, peaks, rho)


def _figure_set(figures: Collection[str] | None) -> set[str]:
    figs = set(FIGURES if figures is None else figures)
    if figs - set(FIGURES):
        raise ConfigError(f"figures must be among {FIGURES}, got {sorted(figs - set(FIGURES))}")
    return figs


def _grid(
    resp: _LoopResponse,
    plant: LTIPlant,
    dp: DiscretePlant,
    sampled: bool,
    config: LoopPIDConfig,
    omega: np.ndarray | None,
    n_grid: int,
) -> tuple[np.ndarray, np.ndarray]:
    if omega is None:
        return _default_grid(plant, dp, sampled, config, int(n_grid))
    w = np.ascontiguousarray(omega, dtype=float)
    return w, np.ascontiguousarray(resp.plant(w))


def _figure_values(j: int, c: np.ndarray, lp: np.ndarray) -> np.ndarray:
    """Figure ``j`` (0 |S|, 1 |T|, 2 |C S|, 3 |S − 1/2|) from ``C`` and ``L = C P``."""
    sv = 1.0 / (1.0 + lp)
    return np.abs((sv, lp * sv, c * sv, sv - 0.5)[j])


def _peaks_numpy(
    resp: _LoopResponse,
    n: int,
    w: np.ndarray,
    Pg: np.ndarray,
    want: np.ndarray,
    n_refine: int,
    vals: np.ndarray,
    wpk: np.ndarray,
) -> None:
    """:func:`pidgym.analysis.peaks.peaks_k`'s grid maximum and golden-section refinement,
    vectorised over the rows, for any controller response."""
    rows = np.arange(n)
    c = resp.controller(rows, w[None, :])
    lp = c * Pg[None, :]
    ng = w.shape[0]
    for j in range(4):
        vals[:, j] = np.nan
        wpk[:, j] = np.nan
        if not want[j]:
            continue
        f = _figure_values(j, c, lp)
        f = np.where(np.isnan(f), -np.inf, f)
        q = np.argmax(f, axis=1)
        best = f[rows, q]
        ok = np.isfinite(best) | (best == np.inf)
        vals[ok, j] = best[ok]
        wpk[ok, j] = w[q[ok]]
        ref = ok & (q > 0) & (q < ng - 1) & (n_refine > 0)
        if not ref.any():
            continue
        r = rows[ref]
        a = np.log(w[q[ref] - 1])
        b = np.log(w[q[ref] + 1])

        def fig(u: np.ndarray, r: np.ndarray = r, j: int = j) -> np.ndarray:
            cc, ll = resp.both(r, np.exp(u)[:, None])
            return _figure_values(j, cc, ll)[:, 0]

        cu = b - GOLDEN * (b - a)
        du = a + GOLDEN * (b - a)
        fc, fd = fig(cu), fig(du)
        for _ in range(n_refine):
            left = fc > fd
            b = np.where(left, du, b)
            a = np.where(left, a, cu)
            nu = np.where(left, b - GOLDEN * (b - a), a + GOLDEN * (b - a))
            fn = fig(nu)
            cu, du = np.where(left, nu, du), np.where(left, cu, nu)
            fc, fd = np.where(left, fn, fd), np.where(left, fc, fn)
        for u, fv in ((cu, fc), (du, fd)):
            better = fv > vals[r, j]
            vals[r[better], j] = fv[better]
            wpk[r[better], j] = np.exp(u[better])


def _figures(
    resp: _LoopResponse,
    w: np.ndarray,
    Pg: np.ndarray,
    n: int,
    figs: set[str],
    peaks: Callable[[np.ndarray, np.ndarray, np.ndarray], None],
    rho: np.ndarray,
) -> LoopAnalysis:
    """Peaks (``peaks`` fills ``vals, wpk (n, 4)``), margins and reasons of one population."""
    logw = np.log(w)
    want = np.array([f in figs for f in ("ms", "mt", "noise_gain", "disk")])
    vals = np.empty((n, 4))
    wpk = np.empty((n, 4))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        peaks(want, vals, wpk)
        ms, mt, ng, disk = vals[:, 0], vals[:, 1], vals[:, 2], 1.0 / vals[:, 3]
        ms_w, mt_w = wpk[:, 0], wpk[:, 1]
        empty = np.zeros(0, np.int64)
        nan = np.zeros(0)
        ri, wpc, gm, rg, wgc, pm = empty, nan, nan, empty, nan, nan
        if "margins" in figs:
            L = resp.controller(np.arange(n), w[None, :]) * Pg[None, :]
            # phase crossovers: Im L = 0 with Re L < 0
            neg = (L.real[:, 1:] < 0) & (L.real[:, :-1] < 0)
            ri, ci = _crossings(L.imag, neg)
            wpc = _bisect(lambda r, ww: resp.both(r, ww)[1].imag, ri, logw[ci], logw[ci + 1])
            gm = -1.0 / resp.both(ri, wpc[:, None])[1][:, 0].real
            # gain crossovers: |L| = 1
            rg, cg = _crossings(np.log(np.abs(L)), None)
            wgc = _bisect(
                lambda r, ww: np.log(np.abs(resp.both(r, ww)[1])), rg, logw[cg], logw[cg + 1]
            )
            lc = resp.both(rg, wgc[:, None])[1][:, 0]
            pm = np.remainder(np.angle(lc, deg=True), 360.0) - 180.0
    stable = rho < 1.0

    gm_db = 20.0 * np.log10(np.where(gm > 0, gm, np.nan))
    gm_all = tuple(gm_db[ri == i] for i in range(n))
    wpc_all = tuple(wpc[ri == i] for i in range(n))
    gm_sel = np.full(n, np.inf)
    wpc_sel = np.full(n, np.nan)
    gm_up = np.full(n, np.inf)
    gm_lo = np.full(n, -np.inf)
    pm_sel = np.full(n, np.nan)
    wc_sel = np.full(n, np.nan)
    reasons = []
    for i in range(n):
        why = []
        g = gm_all[i]
        if g.size:
            k = int(np.argmin(np.abs(g)))
            gm_sel[i], wpc_sel[i] = g[k], wpc_all[i][k]
            if (g > 0).any():
                gm_up[i] = g[g > 0].min()
            if (g <= 0).any():
                gm_lo[i] = g[g <= 0].max()
        elif "margins" not in figs:
            gm_sel[i] = gm_up[i] = gm_lo[i] = np.nan
        else:
            why.append("no phase crossover on the grid (gain margin inf)")
        sel = rg == i
        if sel.any():
            p = pm[sel]
            k = int(np.argmin(np.abs(p)))
            pm_sel[i], wc_sel[i] = p[k], wgc[sel][k]
        elif "margins" not in figs:
            pass
        else:
            why.append("no gain crossover on the grid (|L| never 1): phase margin, ω_c NaN")
        if not stable[i]:
            why.append(f"closed loop unstable (spectral radius {rho[i]:.6g}): peaks are not norms")
        skipped = [f for f in FIGURES if f not in figs]
        if skipped:
            why.append("not computed: " + ", ".join(skipped))
        reasons.append("; ".join(why))
    return LoopAnalysis(
        stable=stable,
        spectral_radius=rho,
        ms=ms,
        ms_omega=ms_w,
        mt=mt,
        mt_omega=mt_w,
        noise_gain=ng,
        disk_margin=disk,
        gain_margin_db=gm_sel,
        gm_upper_db=gm_up,
        gm_lower_db=gm_lo,
        phase_crossover_rad_s=wpc_sel,
        phase_margin_deg=pm_sel,
        crossover_rad_s=wc_sel,
        gm_all_db=gm_all,
        wpc_all=wpc_all,
        reasons=tuple(reasons),
    )
