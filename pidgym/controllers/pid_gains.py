"""Gains of the filtered PID of eq. 22: :class:`PIDGains`, Tf of eq. 23, the ref. [2] design
and the published gain sets.

Continuous controller (paper eq. 22, "ideal"/standard form, and the parallel form of ref. [2])::

    C(s) = Kp (1 + 1/(Ti s) + Td s) / (Tf s + 1) = (Kp + Ki/s + Kd s) / (Tf s + 1)

with ``Ki = Kp/Ti`` and ``Kd = Kp Td``. :class:`PIDGains` stores the **parallel** gains
``kp, ki, kd, tf`` (``ki = 0`` is a PD controller, ``Ti = inf``). ``tf=None`` applies eq. 23,
``Tf = min(Ti, Td)/10``, to the *time constants* (for ref. [2] that is ``Ti = Kp/Ki``,
``Td = Kd/Kp``; docs/notes/delta.md §3.2), which reproduces both papers' printed Tf.

The discrete realisation is in :mod:`pidgym.controllers.pid_discrete`, its kernels in
:mod:`pidgym.controllers.pid_kernels`; :mod:`pidgym.controllers.pid` re-exports every public
name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pidgym.errors import ConfigError, GainError, ShapeError

__all__ = [
    "PAPER_GAINS",
    "PAPER_GAINS_TD10",
    "REF2_PRINTED",
    "PIDGains",
    "ref2_gains",
    "tf_eq23",
]


def tf_eq23(ti: Any, td: Any) -> np.ndarray:
    """Derivative-filter time constant of eq. 23, ``Tf = min(Ti, Td)/10`` (s).

    Parameters
    ----------
    ti, td : array_like
        Integral and derivative time constants (s); ``ti = inf`` (no integral action) gives
        ``Td/10``.

    Returns
    -------
    numpy.ndarray
        ``Tf`` broadcast to the common shape of ``ti`` and ``td``.
    """
    return np.minimum(np.asarray(ti, dtype=np.float64), np.asarray(td, dtype=np.float64)) / 10.0


def _where(x: np.ndarray, mask: np.ndarray) -> str:
    """Human-readable location of the first True entry of ``mask`` (row = batch index)."""
    if x.ndim == 0:
        return ""
    idx = tuple(int(i) for i in np.argwhere(mask)[0])
    return "[" + ", ".join(str(i) for i in idx) + "]"


def _describe(x: np.ndarray) -> str:
    return "(scalar)" if x.ndim == 0 else f"(shape {x.shape}; index = [row, joint] for 2-D)"


def check_gain(name: str, x: np.ndarray, *, positive: bool, allow_inf: bool = False) -> None:
    """Raise :class:`~pidgym.errors.GainError` naming ``name`` (and the row) when ``x`` is not
    finite (``inf`` allowed with ``allow_inf``) or not positive (``positive``) / negative."""
    bad = np.isnan(x) | (np.isinf(x) & ~np.asarray(allow_inf))
    if bad.any():
        loc = _where(x, bad)
        raise GainError(
            f"{name}{loc} = {x[tuple(np.argwhere(bad)[0])] if x.ndim else float(x)} is not finite "
            f"{_describe(x)}; every gain must be a finite number"
            + (" (inf is allowed for ti: no integral action)" if allow_inf else "")
        )
    neg = (x <= 0) if positive else (x < 0)
    if neg.any():
        loc = _where(x, neg)
        val = x[tuple(np.argwhere(neg)[0])] if x.ndim else float(x)
        need = "> 0" if positive else ">= 0"
        raise GainError(f"{name}{loc} = {val} is not {need} {_describe(x)}")


def gain_array(name: str, x: Any) -> np.ndarray:
    """``x`` as a float64 array; :class:`~pidgym.errors.GainError` naming ``name`` if it is
    not numeric."""
    try:
        arr = np.array(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise GainError(f"{name} must be a number or an array of numbers, got {x!r}") from exc
    return arr


@dataclass(frozen=True, eq=False)
class PIDGains:
    """Gains of the filtered PID of eq. 22, stored in parallel form.

    ``C(s) = (kp + ki/s + kd s)/(tf s + 1)``. All four fields are float64 arrays of one
    common (broadcast) shape: scalars, ``(n_joints,)`` or ``(batch, n_joints)``. Build with
    :meth:`standard` (Kp, Ti, Td) or :meth:`parallel` (Kp, Ki, Kd); the plain constructor is
    the parallel form.

    Attributes
    ----------
    kp : numpy.ndarray
        Proportional gain, 1/s² (the plant of eq. 20 is ``1/s²`` in rad per (rad/s²)), > 0.
    ki : numpy.ndarray
        Integral gain ``Kp/Ti`` (1/s³), >= 0; 0 means no integral action (``Ti = inf``).
    kd : numpy.ndarray
        Derivative gain ``Kp·Td`` (1/s), >= 0.
    tf : numpy.ndarray
        Derivative/output filter time constant (s), > 0. ``None`` at construction applies
        eq. 23 to the time constants: ``Tf = min(Ti, Td)/10``.

    Raises
    ------
    GainError
        NaN/inf, ``kp <= 0``, negative ``ki``/``kd``, ``tf <= 0`` (also when eq. 23 gives 0
        because ``kd = 0``), or shapes that do not broadcast. The message names the gain and
        the ``[row, joint]`` index of the first offending entry.
    """

    kp: np.ndarray
    ki: np.ndarray
    kd: np.ndarray
    tf: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        kp = gain_array("kp", self.kp)
        ki = gain_array("ki", self.ki)
        kd = gain_array("kd", self.kd)
        check_gain("kp", kp, positive=True)
        check_gain("ki", ki, positive=False)
        check_gain("kd", kd, positive=False)
        try:
            kp, ki, kd = np.broadcast_arrays(kp, ki, kd)
        except ValueError as exc:
            raise GainError(
                f"gain shapes do not broadcast: kp {kp.shape}, ki {ki.shape}, kd {kd.shape}"
            ) from exc
        if self.tf is None:
            with np.errstate(divide="ignore"):
                ti = np.where(ki > 0, kp / np.where(ki > 0, ki, 1.0), np.inf)
            tf = tf_eq23(ti, kd / kp)
            if np.any(tf <= 0):
                loc = _where(tf, tf <= 0)
                raise GainError(
                    f"tf{loc}: eq. 23 gives Tf = min(Ti, Td)/10 = 0 because kd (Td) is 0; "
                    "pass tf explicitly for a PI controller"
                )
        else:
            tf = gain_array("tf", self.tf)
            check_gain("tf", tf, positive=True)
        try:
            kp, ki, kd, tf = np.broadcast_arrays(kp, ki, kd, tf)
        except ValueError as exc:
            raise GainError(
                f"gain shapes do not broadcast: kp {kp.shape}, ki {ki.shape}, kd {kd.shape}, "
                f"tf {np.shape(tf)}"
            ) from exc
        for name, arr in (("kp", kp), ("ki", ki), ("kd", kd), ("tf", tf)):
            arr = np.array(arr, dtype=np.float64)  # own, contiguous copy
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    # -- constructors ---------------------------------------------------------------
    @classmethod
    def parallel(cls, kp: Any, ki: Any, kd: Any, tf: Any = None) -> PIDGains:
        """Parallel form ``(Kp + Ki/s + Kd s)/(Tf s + 1)``; ``tf=None`` applies eq. 23."""
        return cls(kp, ki, kd, tf)

    @classmethod
    def standard(cls, kp: Any, ti: Any, td: Any, tf: Any = None) -> PIDGains:
        """Standard (ideal) form ``Kp (1 + 1/(Ti s) + Td s)/(Tf s + 1)`` of eq. 22.

        Parameters
        ----------
        kp : array_like
            Proportional gain (> 0).
        ti : array_like
            Integral time constant (s), > 0; ``inf`` means no integral action.
        td : array_like
            Derivative time constant (s), >= 0.
        tf : array_like, optional
            Filter time constant (s), > 0; default eq. 23 ``min(Ti, Td)/10``.
        """
        kp_a = gain_array("kp", kp)
        ti_a = gain_array("ti", ti)
        td_a = gain_array("td", td)
        check_gain("kp", kp_a, positive=True)
        check_gain("ti", ti_a, positive=True, allow_inf=True)
        check_gain("td", td_a, positive=False)
        if tf is None:
            tf_a = tf_eq23(ti_a, td_a)
            if np.any(tf_a <= 0):
                loc = _where(tf_a, tf_a <= 0)
                raise GainError(
                    f"tf{loc}: eq. 23 gives Tf = min(Ti, Td)/10 = 0 because td is 0; "
                    "pass tf explicitly for a PI controller"
                )
        else:
            tf_a = tf
        return cls(kp_a, kp_a / ti_a, kp_a * td_a, tf_a)

    # -- views ----------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, ...]:
        """Common shape of the gain arrays."""
        return self.kp.shape

    @property
    def ti(self) -> np.ndarray:
        """Integral time constant ``Kp/Ki`` (s); ``inf`` where ``ki = 0``."""
        with np.errstate(divide="ignore"):
            return np.where(self.ki > 0, self.kp / np.where(self.ki > 0, self.ki, 1.0), np.inf)

    @property
    def td(self) -> np.ndarray:
        """Derivative time constant ``Kd/Kp`` (s)."""
        return self.kd / self.kp

    def as_standard(self) -> dict[str, Any]:
        """``{"kp", "ti", "td", "tf"}``; floats for scalar gains, arrays otherwise."""
        return {"kp": _out(self.kp), "ti": _out(self.ti), "td": _out(self.td), "tf": _out(self.tf)}

    def as_dict(self) -> dict[str, Any]:
        """``{"kp", "ki", "kd", "tf"}`` (parallel form); floats for scalar gains."""
        return {"kp": _out(self.kp), "ki": _out(self.ki), "kd": _out(self.kd), "tf": _out(self.tf)}

    def broadcast(self, batch: int, n_joints: int) -> PIDGains:
        """The same gains broadcast to ``(batch, n_joints)``.

        Raises
        ------
        ShapeError
            If the gains' shape does not broadcast to ``(batch, n_joints)``.
        """
        try:
            arrs = [np.broadcast_to(a, (batch, n_joints)) for a in (self.kp, self.ki, self.kd)]
            tf = np.broadcast_to(self.tf, (batch, n_joints))
        except ValueError as exc:
            raise ShapeError(
                f"gains of shape {self.shape} do not broadcast to (batch, n_joints) = "
                f"({batch}, {n_joints})"
            ) from exc
        return PIDGains(arrs[0], arrs[1], arrs[2], tf)

    def __repr__(self) -> str:
        d = self.as_dict()
        return "PIDGains(" + ", ".join(f"{k}={v!r}" for k, v in d.items()) + ")"


def _out(x: np.ndarray) -> Any:
    return float(x) if x.ndim == 0 else np.array(x)


def ref2_gains(zeta: float = 0.9, settling_time: float = 0.3, beta: float = 15.0) -> PIDGains:
    """Pole-placement PID of ref. [2] (Angel & Viola 2018), reconstructed in docs/notes/delta.md
    §3.2.

    The error dynamics ``s³ + Kd s² + Kp s + Ki`` are matched to
    ``(s² + 2ζωₙ s + ωₙ²)(s + β)`` with ``ωₙ = -ln(0.05 √(1-ζ²))/(ζ tₛ)`` (5 % envelope
    including the √(1-ζ²) factor), so ``Kd = 2ζωₙ + β``, ``Kp = ωₙ² + 2ζωₙβ``,
    ``Ki = ωₙ² β``, and ``Tf`` follows eq. 23 on ``Ti = Kp/Ki``, ``Td = Kd/Kp``.

    Parameters
    ----------
    zeta : float
        Damping ratio of the dominant pair (default 0.9).
    settling_time : float
        5 % settling time tₛ (s), default 0.3.
    beta : float
        Location of the real pole (rad/s), default 15.

    Returns
    -------
    PIDGains
        Exact computed gains (Kp = 583.4195, Ki = 3012.145, Kd = 40.50732,
        Tf = 0.0069431); :data:`REF2_PRINTED` holds the values as the paper prints them.
    """
    if not (0.0 < zeta < 1.0):
        raise ConfigError(f"zeta must lie in (0, 1) for this settling-time rule, got {zeta}")
    if not (settling_time > 0 and math.isfinite(settling_time)):
        raise ConfigError(
            f"settling_time must be a positive number of seconds, got {settling_time}"
        )
    if not (beta > 0 and math.isfinite(beta)):
        raise ConfigError(f"beta must be a positive pole location in rad/s, got {beta}")
    wn = -math.log(0.05 * math.sqrt(1.0 - zeta**2)) / (zeta * settling_time)
    kd = 2.0 * zeta * wn + beta
    kp = wn**2 + 2.0 * zeta * wn * beta
    ki = wn**2 * beta
    return PIDGains.parallel(kp, ki, kd)


#: ref. [2] controller as printed in the paper (parallel form, docs/notes/delta.md §3): Kp, Ki, Kd,
#: Tf.
REF2_PRINTED = PIDGains.parallel(583.42, 3012.1, 40.5073, 0.0069)
#: The paper's PSO-DE robust PID (standard form, as printed): Kp, Ti, Td, Tf = 0.0041.
PAPER_GAINS = PIDGains.standard(1853.4, 1073.7, 0.0413, 0.0041)
#: The paper's gains with Tf = Td/10 from eq. 23 (0.00413; reproduces PM 54.90°).
PAPER_GAINS_TD10 = PIDGains.standard(1853.4, 1073.7, 0.0413)
