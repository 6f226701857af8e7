"""Batched step-response and error metrics with explicit reasons for undefined values.

Shapes: times ``t (n_samples,)`` s, responses ``y (batch, n_samples, n_axes)`` (batch leads),
initial values ``y0`` and step targets ``target`` ``(batch, n_axes)``; results are
``(batch, n_axes)``. An optional ``valid (batch, n_samples)`` mask keeps only the samples that
count (e.g. those before a divergence). A metric that is undefined is NaN and
:class:`StepMetrics` carries, per row, ``{metric: reason}``; :mod:`pidgym.jsonio` writes such
values as ``null`` with a ``<key>_reason``.

Definitions (per axis, with the step ``D = target - y0`` and ``r(t) = (y(t) - y0) / D``):

* **overshoot** ``max(0, max_t r - 1) * 100`` % — relative to the commanded step ``D`` (the
  reference's final value, not the response's own final value);
* **rise time** ``t90 - t10``, the first times ``r`` reaches 0.1 and 0.9 (linear interpolation
  between samples); undefined if ``r`` never reaches 0.9;
* **settling time**: the time after which ``|y - target| <= band |D|`` for good (``band`` =
  2 %), interpolated at the last exit from the band; undefined if the response is outside the
  band at the end of the record;
* **MAE / RMSE / max error** of an error signal, and the **peak** of ``|current|``.

For the unit-gain responses used in the tests these coincide with python-control's
``step_info`` (which uses the response's final value and no interpolation).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pidgym.errors import ShapeError

OVERSHOOT = "overshoot_pct"
RISE = "rise_time_s"
SETTLING = "settling_time_s"


@dataclass
class StepMetrics:
    """Step metrics ``(batch, n_axes)`` and, per row, ``{metric key: reason}`` for NaNs."""

    overshoot_pct: np.ndarray
    rise_time_s: np.ndarray
    settling_time_s: np.ndarray
    reasons: list[dict[str, str]] = field(default_factory=list)

    def as_dict(self) -> dict[str, np.ndarray]:
        """``{overshoot_pct, rise_time_s, settling_time_s}``."""
        return {
            OVERSHOOT: self.overshoot_pct,
            RISE: self.rise_time_s,
            SETTLING: self.settling_time_s,
        }


def _check(t: Any, y: Any, y0: Any, target: Any, valid: Any) -> tuple[np.ndarray, ...]:
    tt = np.asarray(t, dtype=float)
    yy = np.asarray(y, dtype=float)
    if yy.ndim != 3:
        raise ShapeError(f"y must have shape (batch, n_samples, n_axes), got {yy.shape}")
    b, n, a = yy.shape
    if tt.shape != (n,):
        raise ShapeError(f"t must have shape ({n},), got {tt.shape}")
    if n >= 2 and np.any(np.diff(tt) <= 0):
        raise ValueError("t must increase strictly")
    y00 = np.broadcast_to(np.asarray(y0, dtype=float), (b, a))
    tg = np.broadcast_to(np.asarray(target, dtype=float), (b, a))
    if valid is None:
        vv = np.isfinite(yy).all(axis=2)
    else:
        vv = np.asarray(valid, dtype=bool)
        if vv.shape != (b, n):
            raise ShapeError(f"valid must have shape ({b}, {n}), got {vv.shape}")
        vv = vv & np.isfinite(yy).all(axis=2)
    return tt, yy, y00, tg, vv


def _first_crossing(t: np.ndarray, r: np.ndarray, level: float) -> float:
    """First time ``r`` reaches ``level`` (linear interpolation), NaN if never."""
    idx = np.nonzero(r >= level)[0]
    if idx.size == 0:
        return float("nan")
    k = int(idx[0])
    if k == 0:
        return float(t[0])
    r0, r1 = r[k - 1], r[k]
    frac = (level - r0) / (r1 - r0) if r1 != r0 else 1.0
    return float(t[k - 1] + frac * (t[k] - t[k - 1]))


def step_metrics(
    t: Any,
    y: Any,
    y0: Any,
    target: Any,
    *,
    band: float = 0.02,
    valid: Any = None,
    axis_names: tuple[str, ...] | None = None,
) -> StepMetrics:
    """Overshoot (%), 10-90 % rise time (s) and settling time (s) of a batch of step responses.

    Parameters
    ----------
    t : (n_samples,)
        Sample times, s (the step is applied at ``t[0]``'s origin: times are reported as is).
    y : (batch, n_samples, n_axes)
        Responses.
    y0, target : (batch, n_axes) or broadcastable
        Value before the step and commanded final value.
    band : float
        Settling band as a fraction of ``|D|`` (default 0.02).
    valid : (batch, n_samples) bool, optional
        Samples that count (default: the finite ones).
    axis_names : tuple of str, optional
        Names used in the reasons (default ``joint 1``, ``joint 2``, ...).
    """
    tt, yy, y00, tg, vv = _check(t, y, y0, target, valid)
    b, _, a = yy.shape
    names = axis_names or tuple(f"joint {k + 1}" for k in range(a))
    ov = np.full((b, a), np.nan)
    tr = np.full((b, a), np.nan)
    ts = np.full((b, a), np.nan)
    reasons: list[dict[str, str]] = []
    for i in range(b):
        why: dict[str, list[str]] = {OVERSHOOT: [], RISE: [], SETTLING: []}
        sel = vv[i]
        ti = tt[sel]
        for j in range(a):
            d = tg[i, j] - y00[i, j]
            if ti.size == 0:
                for key in why:
                    why[key].append(f"{names[j]}: no valid sample")
                continue
            if abs(d) < 1e-12:
                for key in why:
                    why[key].append(f"{names[j]}: zero step amplitude")
                continue
            r = (yy[i, sel, j] - y00[i, j]) / d
            ov[i, j] = max(0.0, float(r.max()) - 1.0) * 100.0
            t10 = _first_crossing(ti, r, 0.1)
            t90 = _first_crossing(ti, r, 0.9)
            if np.isnan(t90):
                why[RISE].append(
                    f"{names[j]}: never reaches 90 % of the step (max {100 * r.max():.1f} %)"
                )
            else:
                tr[i, j] = t90 - t10
            err = np.abs(r - 1.0)
            outside = np.nonzero(err > band)[0]
            if outside.size == 0:
                ts[i, j] = float(ti[0])
            elif outside[-1] == r.size - 1:
                why[SETTLING].append(
                    f"{names[j]}: not within ±{100 * band:g} % of the step at the end of the "
                    f"record (final error {100 * err[-1]:.1f} %)"
                )
            else:
                k = int(outside[-1])
                e0, e1 = err[k], err[k + 1]
                frac = (e0 - band) / (e0 - e1) if e0 != e1 else 1.0
                ts[i, j] = float(ti[k] + frac * (ti[k + 1] - ti[k]))
        reasons.append({key: "; ".join(v) for key, v in why.items() if v})
    return StepMetrics(ov, tr, ts, reasons)


def undefined_step_metrics(batch: int, n_axes: int, reason: str) -> StepMetrics:
    """All-NaN step metrics with one reason (e.g. ``"not a step test"``)."""
    nan = np.full((batch, n_axes), np.nan)
    rs = [{OVERSHOOT: reason, RISE: reason, SETTLING: reason} for _ in range(batch)]
    return StepMetrics(nan.copy(), nan.copy(), nan.copy(), rs)


def _masked_err(err: Any, valid: Any) -> tuple[np.ndarray, np.ndarray]:
    e = np.asarray(err, dtype=float)
    if e.ndim != 3:
        raise ShapeError(f"errors must have shape (batch, n_samples, n_axes), got {e.shape}")
    v = (
        np.isfinite(e)
        if valid is None
        else np.asarray(valid, dtype=bool)[:, :, None] & np.isfinite(e)
    )
    return e, v


def mae(err: Any, valid: Any = None) -> np.ndarray:
    """Mean absolute error over time, ``(batch, n_axes)`` (NaN for rows with no valid sample)."""
    e, v = _masked_err(err, valid)
    n = v.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(v, np.abs(e), 0.0).sum(axis=1) / np.where(n > 0, n, np.nan)


def rmse(err: Any, valid: Any = None) -> np.ndarray:
    """Root-mean-square error over time, ``(batch, n_axes)``."""
    e, v = _masked_err(err, valid)
    n = v.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sqrt(np.where(v, e * e, 0.0).sum(axis=1) / np.where(n > 0, n, np.nan))


def max_error(err: Any, valid: Any = None) -> np.ndarray:
    """Largest absolute error over time, ``(batch, n_axes)``."""
    e, v = _masked_err(err, valid)
    out = np.where(v, np.abs(e), -np.inf).max(axis=1)
    return np.where(np.isfinite(out), out, np.nan)


def peak_abs(x: Any, valid: Any = None) -> np.ndarray:
    """Peak ``|x|`` over time (e.g. motor current, A), ``(batch, n_axes)``."""
    return max_error(x, valid)
