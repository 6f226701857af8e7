"""Frequency-domain (Monje) specifications of the CTC + PID loop ``L(s) = C(s)/s²`` (eq. 20).

Independent implementations of the same figures:

* :func:`monje_evaluate` — a whole population: by default the compiled block of
  :mod:`pidgym.systems.delta.monje_kernel` (one scalar pass per candidate; the path optimisers
  call; glue in :mod:`~pidgym.systems.delta.monje_compiled`), or with ``engine="numpy"`` the
  vectorised numpy block (:mod:`~pidgym.systems.delta.monje_numpy`), from the closed forms of
  docs/notes/delta.md §2 (magnitude, unwrapped phase, dφ/dω), a log grid, and a vectorised
  safeguarded Newton refinement of every crossing. Both agree to 1e-10.
* :func:`monje_evaluate_control` — one controller through python-control
  (``stability_margins``, ``frequency_response``, ``feedback``/``poles``) and scipy quadrature
  (:mod:`~pidgym.systems.delta.monje_reference`); the test suite checks that it agrees with
  both.

This module is the public face: it holds :func:`monje_evaluate` (input checks, dispatch to a
path) and re-exports the names of :mod:`~pidgym.systems.delta.monje_spec` (spec, result,
violation names, Routh stability), :func:`loop_response`, the python-control reference and
:func:`sampled_margins` (:mod:`~pidgym.systems.delta.monje_sampled`, the sampled-data loop).

Definitions (docs/notes/delta.md §4.3; where the paper is silent the choice is a :class:`MonjeSpec`
field):

* **Loop** ``L = C·G``, ``C(s) = Kp (1 + 1/(Ti s) + Td s)/(Tf s + 1)``, ``G = 1/s²``;
  ``S = 1/(1 + L)``, ``T = L/(1 + L)``. With ``r = 1/Ti`` (0 for no integral action)::

      |L(jω)| = Kp √((r - Td ω²)² + ω²) / (ω³ √(1 + Tf² ω²))
      φ(ω)    = -3π/2 + atan2(ω, r - Td ω²) - atan(Tf ω)          (continuous, unwrapped)

* **Gain crossover** ``ω_cg``: every sign change of ``ln|L|`` on the log grid
  ``[omega_min, omega_max]`` is refined to machine precision. If there are several crossings,
  the reported one is the crossing with the smallest ``|PM|`` (python-control's convention);
  ``n_crossings`` reports how many there were. **PM** ``= φ(ω_cg) + π`` in degrees (in
  ``[-180, 180)``).
* **No crossover on the grid** (``|L|`` above or below 1 on the whole grid; essentially
  impossible for the default grid and the search box of docs/notes/delta.md §4.6):
  ``crossover_found`` is
  False, ω_cg is clamped to the grid end it lies beyond, and every figure is computed there
  (finite), so the (b) violation is large and positive.
* **Flat-phase cost J** (eq. 24): ``J = ∫ (φ(ω) - (φ_m - π))² dω`` over the band of total
  width ``flat_band_decades`` centred geometrically on ω_cg
  (``ω_cg·10^(∓w/2)``), Simpson's rule on ``n_flat`` points, φ in rad. ``φ_m`` is the
  candidate's own PM (``flat_reference="own"``, docs/notes/delta.md §4.3; ``"spec"`` uses
  ``phase_margin_deg``). ``measure="linear"`` integrates over ω (rad²·rad/s, as printed),
  ``"log"`` over log10 ω (rad²·decade). J is computed for unstable loops too (finite).
* **sup |T| for ω ≥ ω_t** and **sup |S| for ω ≤ ω_s** (dB): maximum over the grid points in
  range plus the exact end point ω_t (ω_s), refined by a vectorised zoom search.
  Eqs. 27-28 are treated as inequalities (docs/notes/delta.md §4.2).
* **Gain margin**: at every phase crossover (φ = -π, i.e. L real negative), ``GM = 1/|L|``.
  ``gain_margin_db`` is the one closest to 0 dB (python-control's choice); for these loops
  with integral action it is the *lower* gain margin (negative dB: the gain may drop by that
  much before instability — conditionally stable loops). ``gain_margin_upper_db`` /
  ``gain_margin_lower_db`` give the smallest margin above / below 0 dB (+inf / -inf if none).
* **Peaks** ``Ms``, ``Mt`` (dB) and their frequencies: maxima of |S| and |T| over the grid,
  refined by the same zoom search. Evaluated on the frequency response whatever the
  stability (for an unstable loop they are not H∞ norms).
* **Delay margin** (s): ``min_i PM_i/ω_i`` over all gain crossovers, 0 if any PM ≤ 0.
* **Stability** (docs/notes/delta.md §2, Routh on ``Tf s⁴ + s³ + Kp Td s² + Kp s + Kp/Ti``): stable
iff
  ``Td > Tf`` and ``Kp Ti (Td - Tf) > 1`` (for ``Ti = inf`` only ``Td > Tf``).

**Violations** ``(n, 6)``, columns :data:`VIOLATION_NAMES`, each ``>= 0`` and exactly 0 when met:

0. ``stability`` (dB): if ``Td > Tf``, the gain increase ``20 log10(1/(Kp Ti (Td - Tf)))``
   needed to stabilise (Routh), floored at 1e-9 dB when unstable (so the marginal case is not
   0); if ``Td <= Tf`` no gain stabilises and it is ``20 + 20 log10(Tf/Td)`` (capped at 400).
1. ``pm`` (deg): ``max(0, phase_margin_deg_spec - PM)``.
2. ``wcg_below`` (rad/s): ``max(0, ω_cgl - ω_cg)``.
3. ``wcg_above`` (rad/s): ``max(0, ω_cg - ω_cgh)``.
4. ``t_noise`` (dB): ``max(0, sup|T| - M_t)``.
5. ``s_disturbance`` (dB): ``max(0, sup|S| - M_s)``.
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any

import numpy as np

from pidgym.controllers.pid_gains import PIDGains, check_gain, gain_array, tf_eq23
from pidgym.errors import ConfigError, ShapeError
from pidgym.systems.delta.monje_compiled import _evaluate_kernel
from pidgym.systems.delta.monje_numpy import _evaluate_block, loop_response
from pidgym.systems.delta.monje_reference import (
    closed_loop_poles,
    loop_transfer_function,
    monje_evaluate_control,
)
from pidgym.systems.delta.monje_sampled import sampled_margins
from pidgym.systems.delta.monje_spec import (
    VIOLATION_NAMES,
    MonjeResult,
    MonjeSpec,
    routh_stable,
)

__all__ = [
    "VIOLATION_NAMES",
    "MonjeResult",
    "MonjeSpec",
    "closed_loop_poles",
    "loop_response",
    "loop_transfer_function",
    "monje_evaluate",
    "monje_evaluate_control",
    "monje_evaluate_gains",
    "routh_stable",
    "sampled_margins",
]


def _validate_population(kp, ti, td, tf):
    kp_a = np.atleast_1d(gain_array("kp", kp))
    ti_a = np.atleast_1d(gain_array("ti", ti))
    td_a = np.atleast_1d(gain_array("td", td))
    tf_a = tf_eq23(ti_a, td_a) if tf is None else np.atleast_1d(gain_array("tf", tf))
    # one cheap pass for valid populations; the detailed checks only to name the culprit
    # (NaN makes min/max NaN and every comparison False)
    valid = all(a.size for a in (kp_a, ti_a, td_a, tf_a)) and bool(
        kp_a.min() > 0.0
        and kp_a.max() < math.inf
        and ti_a.min() > 0.0
        and td_a.min() >= 0.0
        and td_a.max() < math.inf
        and tf_a.min() > 0.0
        and tf_a.max() < math.inf
    )
    if not valid:
        check_gain("kp", kp_a, positive=True)
        check_gain("ti", ti_a, positive=True, allow_inf=True)
        check_gain("td", td_a, positive=False)
        check_gain("tf", tf_a, positive=True)
    if kp_a.shape == ti_a.shape == td_a.shape == tf_a.shape:
        arrs = [kp_a, ti_a, td_a, tf_a]
    else:
        try:
            arrs = np.broadcast_arrays(kp_a, ti_a, td_a, tf_a)
        except ValueError as exc:
            raise ShapeError(
                f"kp, ti, td, tf must broadcast to one (n,) shape, got {kp_a.shape}, "
                f"{ti_a.shape}, {td_a.shape}, {tf_a.shape}"
            ) from exc
    if arrs[0].ndim != 1:
        raise ShapeError(f"monje_evaluate takes 1-D candidate arrays (n,), got {arrs[0].shape}")
    return [np.ascontiguousarray(a) for a in arrs]


def monje_evaluate(
    kp: Any,
    ti: Any,
    td: Any,
    tf: Any = None,
    spec: MonjeSpec | None = None,
    n_grid: int | None = None,
    chunk: int = 1024,
    engine: str = "kernel",
) -> MonjeResult:
    """Evaluate the Monje specifications for a population.

    Parameters
    ----------
    kp, ti, td : array_like, shape (n,)
        Standard-form gains (``ti`` in s, ``inf`` = no integral action; ``td`` in s).
    tf : array_like, shape (n,), optional
        Filter time constant (s); default eq. 23 ``min(Ti, Td)/10``.
    spec : MonjeSpec, optional
        Specifications and grid settings (default :class:`MonjeSpec()`).
    n_grid : int, optional
        Overrides ``spec.n_grid`` (2000).
    chunk : int
        Candidates per block (the numpy engine holds ~``chunk·n_grid`` complex numbers).
    engine : {"kernel", "numpy"}
        ``"kernel"`` (default): the compiled block of :mod:`pidgym.systems.delta.monje_kernel`
        (one scalar pass per candidate, no per-call allocation beyond the result); ``"numpy"``:
        the vectorised numpy block, an independent implementation of the same definitions
        kept as a cross-check and for benchmarks. Both agree to 1e-10 relative.

    Returns
    -------
    MonjeResult
        ``(n,)`` arrays; see the module docstring. Never NaN for valid gains.

    Raises
    ------
    GainError
        Non-finite or out-of-range gains (names the gain and the index).
    """
    spec = MonjeSpec() if spec is None else spec
    if n_grid is not None and n_grid != spec.n_grid:
        spec = MonjeSpec(
            **{**{f.name: getattr(spec, f.name) for f in fields(spec)}, "n_grid": n_grid}
        )
    if engine not in ("kernel", "numpy"):
        raise ConfigError(f"engine must be 'kernel' or 'numpy', got {engine!r}")
    kp_a, ti_a, td_a, tf_a = _validate_population(kp, ti, td, tf)
    n = kp_a.shape[0]
    if n == 0:
        raise ShapeError("monje_evaluate needs at least one candidate, got empty arrays")
    if engine == "kernel":
        return _evaluate_kernel(kp_a, ti_a, td_a, tf_a, spec)
    parts = [
        _evaluate_block(
            kp_a[s : s + chunk], ti_a[s : s + chunk], td_a[s : s + chunk], tf_a[s : s + chunk], spec
        )
        for s in range(0, n, max(int(chunk), 1))
    ]
    return parts[0] if len(parts) == 1 else MonjeResult.concatenate(parts)


def monje_evaluate_gains(gains: PIDGains, spec: MonjeSpec | None = None) -> MonjeResult:
    """:func:`monje_evaluate` for a :class:`PIDGains` (flattened to ``(gains.kp.size,)``)."""
    return monje_evaluate(
        gains.kp.ravel(), gains.ti.ravel(), gains.td.ravel(), gains.tf.ravel(), spec=spec
    )
