"""Batched tracking-error metrics over sampled signals.

All functions take errors of shape ``(batch, n_samples, n_axes)`` (batch leads, time second)
and return ``(batch, n_axes)``. ``valid`` optionally masks samples ``(batch, n_samples)`` that
count (e.g. only those before a divergence); rows with no valid sample give NaN, which the
caller reports as undefined with a reason.
"""

from __future__ import annotations

import numpy as np


def _masked(err: np.ndarray, valid: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    err = np.asarray(err, dtype=float)
    if err.ndim != 3:
        raise ValueError(f"errors must have shape (batch, n_samples, n_axes), got {err.shape}")
    if valid is None:
        w = np.ones(err.shape[:2], dtype=float)
    else:
        w = np.asarray(valid, dtype=float)
        if w.shape != err.shape[:2]:
            raise ValueError(f"valid has shape {w.shape}, expected {err.shape[:2]}")
    return err, w[:, :, None]


def rms(err: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """Root mean square over time, ``sqrt(mean(e**2))``, per batch row and axis."""
    e, w = _masked(err, valid)
    n = w.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sqrt(np.where(w > 0, e * e, 0.0).sum(axis=1) / n)


def max_abs(err: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """Largest absolute error over time, per batch row and axis."""
    e, w = _masked(err, valid)
    out = np.where(w > 0, np.abs(e), -np.inf).max(axis=1)
    return np.where(np.isfinite(out), out, np.nan)


def iae(err: np.ndarray, dt: float, valid: np.ndarray | None = None) -> np.ndarray:
    """Integral of absolute error (rectangle rule at the sample period ``dt`` in s)."""
    e, w = _masked(err, valid)
    out = np.where(w > 0, np.abs(e), 0.0).sum(axis=1) * dt
    return np.where(w.sum(axis=1) > 0, out, np.nan)


def ise(err: np.ndarray, dt: float, valid: np.ndarray | None = None) -> np.ndarray:
    """Integral of squared error (rectangle rule at the sample period ``dt`` in s)."""
    e, w = _masked(err, valid)
    out = np.where(w > 0, e * e, 0.0).sum(axis=1) * dt
    return np.where(w.sum(axis=1) > 0, out, np.nan)
