"""Types of the Monje frequency figures: the specifications, the result and the violation vector.

:class:`MonjeSpec` (specs (a)-(e) of paper §4.1 and the grid settings), :class:`MonjeResult`
(the figures of ``n`` candidates), :data:`VIOLATION_NAMES`, Routh stability
(:func:`routh_stable`) and the helpers every evaluation path shares to build the ``(n, 6)``
violation vector (``_stability_violation``, ``_violations``). The definitions are in the
docstring of :mod:`pidgym.systems.delta.monje`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from pidgym.errors import ConfigError

__all__ = ["VIOLATION_NAMES", "MonjeResult", "MonjeSpec", "routh_stable"]

VIOLATION_NAMES: tuple[str, ...] = (
    "stability",
    "pm",
    "wcg_below",
    "wcg_above",
    "t_noise",
    "s_disturbance",
)
_DB = 20.0 / math.log(10.0)  # dB per neper


@dataclass(frozen=True)
class MonjeSpec:
    """Frequency-domain specifications (a)-(e) of paper §4.1 and the evaluation settings.

    Attributes
    ----------
    phase_margin_deg : float
        (a) minimum phase margin φ_m (deg), 45.
    crossover_band : tuple of float
        (b) ``(ω_cgl, ω_cgh)`` (rad/s), (50, 150).
    flat_band_decades : float
        (c) total width of the flat-phase band (decades), 0.25, centred geometrically on ω_cg.
    omega_t, mt_db : float
        (d) ``|T(jω)| <= M_t`` dB for ω >= ω_t: 350 rad/s, -15 dB.
    omega_s, ms_db : float
        (e) ``|S(jω)| <= M_s`` dB for ω <= ω_s: 10 rad/s, -15 dB.
    measure : {"linear", "log"}
        J integrated over ω ("linear", as printed in eq. 24) or over log10 ω ("log").
    flat_reference : {"own", "spec"}
        φ_m inside J: the candidate's own PM (default, docs/notes/delta.md §4.3) or
        ``phase_margin_deg``.
    omega_min, omega_max : float
        Log grid limits (rad/s), 1e-3 … 1e5.
    n_grid : int
        Grid points, 2000 (250 per decade).
    n_flat : int
        Simpson points across the flat band (odd), 201.
    """

    phase_margin_deg: float = 45.0
    crossover_band: tuple[float, float] = (50.0, 150.0)
    flat_band_decades: float = 0.25
    omega_t: float = 350.0
    mt_db: float = -15.0
    omega_s: float = 10.0
    ms_db: float = -15.0
    measure: str = "linear"
    flat_reference: str = "own"
    omega_min: float = 1e-3
    omega_max: float = 1e5
    n_grid: int = 2000
    n_flat: int = 201

    def __post_init__(self) -> None:
        lo, hi = self.crossover_band
        if not (0 < lo < hi):
            raise ConfigError(
                f"crossover_band must satisfy 0 < low < high, got {self.crossover_band}"
            )
        if self.measure not in ("linear", "log"):
            raise ConfigError(f"measure must be 'linear' or 'log', got {self.measure!r}")
        if self.flat_reference not in ("own", "spec"):
            raise ConfigError(
                f"flat_reference must be 'own' or 'spec', got {self.flat_reference!r}"
            )
        if not (0 < self.omega_min < self.omega_s and self.omega_t < self.omega_max):
            raise ConfigError(
                "need 0 < omega_min < omega_s and omega_t < omega_max, got "
                f"omega_min={self.omega_min}, omega_s={self.omega_s}, omega_t={self.omega_t}, "
                f"omega_max={self.omega_max}"
            )
        if self.n_grid < 10 or self.n_flat < 3 or self.n_flat % 2 == 0:
            raise ConfigError("n_grid must be >= 10 and n_flat odd and >= 3")
        if not self.flat_band_decades > 0:
            raise ConfigError(f"flat_band_decades must be > 0, got {self.flat_band_decades}")


@dataclass(frozen=True, eq=False)
class MonjeResult:
    """Frequency-domain figures of ``n`` candidates; every field is an ``(n,)`` array.

    See :mod:`pidgym.systems.delta.monje` for the definitions. Angles in degrees,
    frequencies in rad/s, magnitudes in dB, delay margin in s, J in rad²·rad/s
    (``measure="linear"``) or rad²·dec.
    ``violations`` is ``(n, 6)`` (columns :data:`VIOLATION_NAMES`).
    """

    phase_margin_deg: np.ndarray
    crossover_rad_s: np.ndarray
    n_crossings: np.ndarray
    crossover_found: np.ndarray
    flat_phase_j: np.ndarray
    max_t_db: np.ndarray
    max_s_db: np.ndarray
    t_at_omega_t_db: np.ndarray
    s_at_omega_s_db: np.ndarray
    gain_margin_db: np.ndarray
    phase_crossover_rad_s: np.ndarray
    gain_margin_upper_db: np.ndarray
    gain_margin_lower_db: np.ndarray
    peak_s_db: np.ndarray
    peak_s_rad_s: np.ndarray
    peak_t_db: np.ndarray
    peak_t_rad_s: np.ndarray
    delay_margin_s: np.ndarray
    stable: np.ndarray
    violations: np.ndarray

    @property
    def feasible(self) -> np.ndarray:
        """``(n,)`` bool: every violation is 0."""
        return np.all(self.violations == 0.0, axis=1)

    def __len__(self) -> int:
        return int(self.phase_margin_deg.shape[0])

    def row(self, i: int) -> dict[str, Any]:
        """Candidate ``i`` as a dict of Python scalars (``violations`` a list), for JSON/info."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)[i]
            out[f.name] = v.tolist() if isinstance(v, np.ndarray) else v.item()
        out["feasible"] = bool(self.feasible[i])
        return out

    @staticmethod
    def concatenate(parts: list[MonjeResult]) -> MonjeResult:
        """Join results along the candidate axis."""
        return MonjeResult(
            **{
                f.name: np.concatenate([getattr(p, f.name) for p in parts])
                for f in fields(MonjeResult)
            }
        )


def routh_stable(kp: Any, ti: Any, td: Any, tf: Any) -> np.ndarray:
    """Closed-loop stability by Routh (docs/notes/delta.md §2): ``Td > Tf`` and ``Kp Ti (Td - Tf) >
    1``."""
    kp, ti, td, tf = (np.asarray(a, dtype=np.float64) for a in (kp, ti, td, tf))
    r = 1.0 / ti
    return (td > tf) & (kp * (td - tf) > r)


def _stability_violation(kp, r, td, tf):
    with np.errstate(divide="ignore", invalid="ignore"):
        gap = td - tf
        need = np.where(gap > 0, r / (kp * np.where(gap > 0, gap, 1.0)), np.inf)
        v_gain = np.where(r > 0, _DB * np.log(np.where(r > 0, need, 1.0)), -np.inf)
        v_gap = 20.0 + 20.0 * np.log10(tf / np.maximum(td, 1e-300))
    stable = (gap > 0) & (kp * gap > r)
    v = np.where(gap > 0, np.maximum(v_gain, 0.0), np.minimum(v_gap, 400.0))
    v = np.where(stable, 0.0, np.maximum(v, 1e-9))
    return stable, v


def _violations(spec: MonjeSpec, stab_v, pm, wc, max_t, max_s) -> np.ndarray:
    lo, hi = spec.crossover_band
    return np.stack(
        [
            stab_v,
            np.maximum(0.0, spec.phase_margin_deg - pm),
            np.maximum(0.0, lo - wc),
            np.maximum(0.0, wc - hi),
            np.maximum(0.0, max_t - spec.mt_db),
            np.maximum(0.0, max_s - spec.ms_db),
        ],
        axis=1,
    )
