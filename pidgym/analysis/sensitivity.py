"""Maximum sensitivity ``Ms`` of a PID loop around ``G(s) e^{-sL}``, the delay exact.

``Ms = max_ω |1/(1 + C(jω) G(jω) e^{-jωL})|`` over a dense logarithmic grid, where ``G`` is
evaluated by python-control (``control.TransferFunction`` at ``s = jω``) and the delay is the
exact factor ``e^{-jωL}`` (no Padé approximant). ``C(s) = kp + ki/s + kd s/(1 + s Tf)``.

A finite peak of ``|S|`` does not imply a stable loop, so closed-loop stability is checked
with the Nyquist criterion on the same grid: for an open loop with no right-half-plane poles
and ``m`` poles at ``s = 0``, the loop is stable iff the argument of ``1 + L(jω)`` increases
by exactly ``m π/2`` from ``ω = 0+`` to ``ω = ∞`` (D-contour indented to the right of the
origin). Unstable loops get ``Ms = inf``.

The frequency grid (``10^-6 … 10^4`` rad/s, ``10^4`` points per decade by default) suits plants
whose time scales lie between ``~10^-3`` and ``~10^4`` s, which covers the Åström–Hägglund
batches of :mod:`pidgym.systems.loop.ah_batch`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.optimize

from pidgym.errors import ConfigError, ShapeError

DEFAULT_W = np.logspace(-6, 4, 100_001)


def loop_gain(
    num: np.ndarray,
    den: np.ndarray,
    delay: float,
    kp: np.ndarray,
    ki: np.ndarray,
    kd: np.ndarray,
    tf: np.ndarray | float = 0.0,
    w: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``L(jω) = C(jω) G(jω) e^{-jωL}`` for a population of PIDs.

    Parameters
    ----------
    num, den : array_like
        ``G(s)`` coefficients, descending powers of ``s``.
    delay : float
        Dead time (s).
    kp, ki, kd, tf : array_like, shape (n,) or scalar
        Parallel gains and derivative filter time constant (s, 0 = ideal derivative).
    w : ndarray, shape (n_w,), optional
        Frequencies (rad/s); :data:`DEFAULT_W` when omitted.

    Returns
    -------
    w : ndarray, shape (n_w,)
    L : ndarray, shape (n, n_w), complex
    """
    import control

    w = DEFAULT_W if w is None else np.asarray(w, dtype=float)
    kp, ki, kd, tf = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (kp, ki, kd, tf))
    try:
        kp, ki, kd, tf = np.broadcast_arrays(kp, ki, kd, tf)
    except ValueError as e:
        raise ShapeError(f"kp, ki, kd, tf must broadcast to one (n,) shape: {e}") from e
    if kp.ndim != 1:
        raise ShapeError(f"gains must be scalars or (n,) arrays, got shape {kp.shape}")
    if not (np.isfinite(delay) and delay >= 0):
        raise ConfigError(f"delay must be finite and >= 0 s, got {delay}")
    s = 1j * w
    g = np.asarray(control.tf(num, den)(s)).reshape(-1) * np.exp(-s * delay)
    c = kp[:, None] + ki[:, None] / s + kd[:, None] * s / (1.0 + s * tf[:, None])
    return w, c * g


def _open_loop_poles(num: np.ndarray, den: np.ndarray, ki: float) -> tuple[int, int]:
    """``(m, p)``: poles of ``C G`` at the origin and in the open right half plane."""
    poles = np.roots(np.trim_zeros(np.asarray(den, dtype=float), "f"))
    origin = np.abs(poles) <= 1e-10
    return int(origin.sum()) + (1 if ki != 0 else 0), int(np.sum(poles[~origin].real > 1e-10))


def sensitivity_peak(
    num: np.ndarray,
    den: np.ndarray,
    delay: float,
    kp: np.ndarray,
    ki: np.ndarray,
    kd: np.ndarray,
    tf: np.ndarray | float = 0.0,
    w: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``Ms`` and closed-loop stability for a population of PIDs (see module docstring).

    Returns
    -------
    ms : ndarray, shape (n,)
        Peak of ``|S(jω)|`` on the grid; ``inf`` for an unstable loop.
    stable : ndarray of bool, shape (n,)

    Raises
    ------
    ConfigError
        If the plant has right-half-plane poles (the simple criterion used assumes none).
    """
    w, L = loop_gain(num, den, delay, kp, ki, kd, tf, w)
    n = L.shape[0]
    ki_arr = np.broadcast_to(np.atleast_1d(np.asarray(ki, dtype=float)), (n,))
    gains = [np.broadcast_to(np.atleast_1d(np.asarray(v, dtype=float)), (n,))
             for v in (kp, ki, kd, tf)]  # fmt: skip
    mag = np.abs(1.0 / (1.0 + L))
    ms = np.max(mag, axis=1)
    for r in range(n):  # refine the grid maximum between its neighbours (golden section)
        i = int(np.argmax(mag[r]))
        lo, hi = np.log(w[max(i - 1, 0)]), np.log(w[min(i + 1, w.size - 1)])
        if hi > lo:
            g = [v[r] for v in gains]

            def neg(lw: float, g: list[np.ndarray] = g) -> float:
                Lw = loop_gain(num, den, delay, *g, w=np.array([np.exp(lw)]))[1]
                return -float(np.abs(1.0 / (1.0 + Lw[0, 0])))

            res = scipy.optimize.minimize_scalar(neg, bounds=(lo, hi), method="bounded",
                                                 options={"xatol": 1e-10})  # fmt: skip
            ms[r] = max(ms[r], -res.fun)
    stable = np.empty(L.shape[0], dtype=bool)
    for r in range(L.shape[0]):
        m, p = _open_loop_poles(num, den, float(ki_arr[r]))
        if p:
            raise ConfigError("sensitivity_peak assumes a plant without right-half-plane poles")
        arg = np.unwrap(np.angle(1.0 + L[r]))
        turns = (arg[-1] - arg[0] - m * np.pi / 2) / (2 * np.pi)
        stable[r] = abs(turns) < 0.25 and np.abs(L[r, -1]) < 0.5
    return np.where(stable, ms, np.inf), stable


def survey(
    members: list[Any],
    rule: str = "amigo",
    structure: str = "pi",
    filter_n: float | None = 10.0,
    **opts: Any,
) -> list[dict[str, Any]]:
    """Apply ``rule`` to every plant ``members`` (``ah_batch.Member``) and compute ``Ms``.

    For PID the derivative is filtered with ``Tf = Td/filter_n`` (``None``: ideal). Returns
    one dict per member with ``label, kp, ki, kd, ms, stable`` (``ms = inf`` if unstable) or
    ``error`` (the rule's one-line reason, e.g. zero delay for SIMC or AMIGO).
    """
    from pidgym.controllers.tuning_rules import apply_rule

    out: list[dict[str, Any]] = []
    for m in members:
        try:
            g = apply_rule(rule, m.num, m.den, m.delay, structure, **opts)
        except ConfigError as e:
            out.append({"label": m.label, "error": str(e)})
            continue
        tf = g["Td"] / filter_n if (structure == "pid" and filter_n) else 0.0
        ms, st = sensitivity_peak(m.num, m.den, m.delay, g["kp"], g["ki"], g["kd"], tf)
        out.append({"label": m.label, "kp": g["kp"], "ki": g["ki"], "kd": g["kd"],
                    "ms": float(ms[0]), "stable": bool(st[0])})  # fmt: skip
    return out
