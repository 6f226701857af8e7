"""The Åström–Hägglund test batches of PID-control plants, as data.

Two published collections of linear, single-input single-output plants ``G(s) e^{-sL}`` are
provided as *plant families*: a rational part ``num(s)/den(s)`` (coefficients in descending
powers of ``s``) times a pure delay ``L`` (s), swept over the parameter values listed in the
publications.

``amigo_p1`` … ``amigo_p9``
    The test batch of Åström & Hägglund (2004), "Revisiting the Ziegler–Nichols step response
    method for PID control", J. Process Control 14, 635–650 (the batch used to derive the
    AMIGO rules; also in Åström & Hägglund, *Advanced PID Control*, ISA 2006, Chapter 7).
    Nine families P1–P9, 133 plants. The delays are normalised so that the dominant dynamics
    have time scale 1.
``bench_*``
    Åström & Hägglund (2000), "Benchmark systems for PID control", IFAC Workshop on Digital
    Control, Past, Present and Future of PID Control (PID'00), Terrassa; system ``n`` is
    eq. ``(n)`` of the paper. Systems 1–5 are parametric; 6 (heat conduction ``e^{-sqrt(s)}``,
    not rational) and 10–11 are omitted; 7 (fast and slow modes), 8 (conditionally stable)
    and 9 (oscillatory) are included.

``docs/benchmark_batch.md`` lists every family, its parameter values and where each value was
checked; it also reports the AMIGO/SIMC sensitivity peaks over the batch.

Usage::

    from pidgym.systems.loop import ah_batch
    ah_batch.families()                      # ('amigo_p1', ..., 'bench_oscillatory')
    for label, num, den, delay, params in ah_batch.family("amigo_p1").members():
        ...
    ah_batch.family("amigo_p4").member(n=5)  # one member by its parameter value

All transfer functions have unit static gain (``G(0) = 1``) except ``amigo_p7`` (``G(0) = T``),
``bench_fast_slow`` (``G(0) = 11``) and the integrating ones (``amigo_p6``,
``bench_conditional``), whose velocity gain ``lim s G(s)`` is 1.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from pidgym.errors import ConfigError, UnknownNameError

Rational = tuple[np.ndarray, np.ndarray, float]

AMIGO_2004 = (
    "Åström & Hägglund (2004), Revisiting the Ziegler-Nichols step response method for PID "
    "control, J. Process Control 14, 635-650, test batch"
)
BENCH_2000 = (
    "Åström & Hägglund (2000), Benchmark systems for PID control, IFAC PID'00, Terrassa, eq. ({})"
)


class Member(NamedTuple):
    """One plant of a family: ``G(s) = num(s)/den(s) · e^{-s delay}``.

    Attributes
    ----------
    label : str
        Unique label, e.g. ``"amigo_p1[T=0.5]"``.
    num, den : ndarray, shape (m,), (n,)
        Polynomial coefficients in descending powers of ``s`` (``n > m``: strictly proper).
    delay : float
        Pure time delay ``L`` (s), ``>= 0``.
    params : dict
        The family parameter values of this member, e.g. ``{"T": 0.5}``.
    """

    label: str
    num: np.ndarray
    den: np.ndarray
    delay: float
    params: dict[str, float]

    def tf(self) -> Any:
        """The rational part as a ``control.TransferFunction`` (the delay is ``.delay``)."""
        import control

        return control.tf(self.num, self.den)

    def frequency_response(self, w: np.ndarray) -> np.ndarray:
        """``G(jω) e^{-jωL}`` on ``w (n_w,)`` rad/s, the delay exact (no Padé)."""
        w = np.asarray(w, dtype=float)
        s = 1j * w
        return np.polyval(self.num, s) / np.polyval(self.den, s) * np.exp(-s * self.delay)


@dataclass(frozen=True)
class Family:
    """A parametric family of plants with its published parameter values.

    Attributes
    ----------
    name : str
        Registry name, e.g. ``"amigo_p1"``.
    formula : str
        The transfer function as printed, e.g. ``"e^{-s}/(1+sT)"``.
    source : str
        Citation (publication, section/equation).
    values : tuple of dict
        The published parameter values, one dict per member.
    build : callable
        ``build(**params) -> (num, den, delay)``.
    integrating : bool
        Whether the plant has a pole at ``s = 0``.
    """

    name: str
    formula: str
    source: str
    values: tuple[dict[str, float], ...]
    build: Callable[..., Rational] = field(repr=False)
    integrating: bool = False

    def members(self) -> list[Member]:
        """All members, in the publication's order."""
        return [self._member(p) for p in self.values]

    def member(self, **params: float) -> Member:
        """The member with these parameter values (any values, not only the listed ones)."""
        try:
            return self._member(dict(params))
        except TypeError as e:
            raise ConfigError(
                f"family {self.name!r} takes parameters {sorted(self.values[0])}, got "
                f"{sorted(params)}; pass e.g. {self.values[0]}"
            ) from e

    def _member(self, p: dict[str, float]) -> Member:
        num, den, delay = self.build(**p)
        label = f"{self.name}[" + ",".join(f"{k}={_fmt(v)}" for k, v in p.items()) + "]"
        return Member(label, num, den, float(delay), dict(p))


def _fmt(v: float) -> str:
    f = float(v)
    return str(int(f)) if f == int(f) else f"{f:g}"


def _poly(*factors: Iterable[float]) -> np.ndarray:
    """Product of polynomials given as coefficient sequences (descending powers)."""
    out = np.array([1.0])
    for f in factors:
        out = np.polymul(out, np.asarray(list(f), dtype=float))
    return np.trim_zeros(out, "f")  # a zero time constant (T1 = 0) lowers the degree


def _lag(tau: float) -> list[float]:
    """``1 + s tau`` in descending powers."""
    return [float(tau), 1.0]


def _positive(name: str, **kw: float) -> None:
    for k, v in kw.items():
        if not (np.isfinite(v) and v > 0):
            raise ConfigError(f"{name}: parameter {k} must be finite and > 0, got {v}")


# --- Åström & Hägglund (2004) test batch ------------------------------------------------------


def p1(T: float) -> Rational:
    """``e^{-s}/(1+sT)``: first order with unit delay (AMIGO batch P1), ``T`` (s)."""
    _positive("amigo_p1", T=T)
    return np.array([1.0]), _poly(_lag(T)), 1.0


def p2(T: float) -> Rational:
    """``e^{-s}/(1+sT)^2``: double lag with unit delay (AMIGO batch P2), ``T`` (s)."""
    _positive("amigo_p2", T=T)
    return np.array([1.0]), _poly(_lag(T), _lag(T)), 1.0


def p3(T: float) -> Rational:
    """``1/((s+1)(1+sT)^2)`` (AMIGO batch P3), ``T`` (s)."""
    _positive("amigo_p3", T=T)
    return np.array([1.0]), _poly(_lag(1.0), _lag(T), _lag(T)), 0.0


def p4(n: float) -> Rational:
    """``1/(s+1)^n``: ``n`` equal lags (AMIGO batch P4; benchmark system 1)."""
    if int(n) != n or n < 1:
        raise ConfigError(f"amigo_p4: n must be a positive integer, got {n}")
    return np.array([1.0]), _poly(*[_lag(1.0)] * int(n)), 0.0


def p5(alpha: float) -> Rational:
    """``1/((1+s)(1+αs)(1+α²s)(1+α³s))`` (AMIGO batch P5; benchmark system 2)."""
    _positive("amigo_p5", alpha=alpha)
    a = float(alpha)
    return np.array([1.0]), _poly(_lag(1.0), _lag(a), _lag(a**2), _lag(a**3)), 0.0


def p6(L1: float) -> Rational:
    """``e^{-sL1}/(s(1+sT1))`` with ``T1 + L1 = 1``: integrating (AMIGO batch P6), ``L1`` (s)."""
    if not (0.0 < L1 <= 1.0):
        raise ConfigError(f"amigo_p6: L1 must be in (0, 1] (T1 = 1 - L1), got {L1}")
    T1 = 1.0 - float(L1)
    return np.array([1.0]), _poly(_lag(T1), [1.0, 0.0]), float(L1)


def p7(T: float, L1: float) -> Rational:
    """``T e^{-sL1}/((1+sT)(1+sT1))`` with ``T1 + L1 = 1`` (AMIGO batch P7), ``T, L1`` (s).

    The numerator ``T`` makes the high-frequency behaviour independent of ``T``; the static
    gain is ``T``.
    """
    _positive("amigo_p7", T=T)
    if not (0.0 < L1 <= 1.0):
        raise ConfigError(f"amigo_p7: L1 must be in (0, 1] (T1 = 1 - L1), got {L1}")
    T1 = 1.0 - float(L1)
    return np.array([float(T)]), _poly(_lag(T), _lag(T1)), float(L1)


def p8(alpha: float) -> Rational:
    """``(1-αs)/(s+1)^3``: right-half-plane zero (AMIGO batch P8; benchmark system 3)."""
    _positive("amigo_p8", alpha=alpha)
    return np.array([-float(alpha), 1.0]), _poly(*[_lag(1.0)] * 3), 0.0


def p9(T: float) -> Rational:
    """``1/((s+1)((sT)^2 + 1.4 sT + 1))``: lag and a pair with ζ = 0.7 (AMIGO batch P9)."""
    _positive("amigo_p9", T=T)
    return np.array([1.0]), _poly(_lag(1.0), [T * T, 1.4 * T, 1.0]), 0.0


# --- Åström & Hägglund (2000) benchmark systems ------------------------------------------------


def delay_lag(T: float) -> Rational:
    """``e^{-s}/(1+sT)`` (benchmark system 4), ``T`` (s)."""
    _positive("bench_delay_lag", T=T)
    return np.array([1.0]), _poly(_lag(T)), 1.0


def delay_double_lag(T: float) -> Rational:
    """``e^{-s}/(1+sT)^2`` (benchmark system 5), ``T`` (s)."""
    _positive("bench_delay_double_lag", T=T)
    return np.array([1.0]), _poly(_lag(T), _lag(T)), 1.0


def fast_slow() -> Rational:
    """``100/(s+10)^2 · (1/(s+1) + 0.5/(s+0.05))`` (benchmark system 7, fast and slow modes).

    Expanded: ``100 (1.5 s + 0.55) / ((s+10)^2 (s+1)(s+0.05))``; static gain
    ``G(0) = (100/100) (1 + 0.5/0.05) = 11``.
    """
    num = 100.0 * np.array([1.5, 0.55])
    den = _poly([1.0, 10.0], [1.0, 10.0], [1.0, 1.0], [1.0, 0.05])
    return num, den, 0.0


def conditional() -> Rational:
    """``(s+6)^2/(s(s+1)^2(s+36))``: conditionally stable (benchmark system 8)."""
    num = _poly([1.0, 6.0], [1.0, 6.0])
    den = _poly([1.0, 0.0], [1.0, 1.0], [1.0, 1.0], [1.0, 36.0])
    return num, den, 0.0


def oscillatory(w0: float, zeta: float = 0.1) -> Rational:
    """``ω0²/((s+1)(s² + 2ζω0 s + ω0²))``: lightly damped (benchmark system 9), ``ω0`` rad/s."""
    _positive("bench_oscillatory", w0=w0, zeta=zeta)
    w0 = float(w0)
    return np.array([w0 * w0]), _poly([1.0, 1.0], [1.0, 2.0 * zeta * w0, w0 * w0]), 0.0


def _vals(name: str, xs: Iterable[float]) -> tuple[dict[str, float], ...]:
    return tuple({name: float(x)} for x in xs)


_T_P1 = (0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1, 1.3, 1.5, 2, 4, 6, 8, 10, 20, 50, 100, 200,
         500, 1000)  # fmt: skip
_T_P2 = (0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1, 1.3, 1.5, 2, 4, 6, 8, 10, 20, 50, 100,
         200, 500)  # fmt: skip
_T_P3 = (0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 2, 5, 10)
_L1 = (0.01, 0.02, 0.05, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0)
_ALPHA_P5 = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
_ALPHA_P8 = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1)
_T_P9 = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
_T_BENCH = (0.1, 0.2, 0.5, 2, 5, 10)

_REGISTRY: dict[str, Family] = {
    f.name: f
    for f in (
        Family("amigo_p1", "e^{-s}/(1+sT)", AMIGO_2004, _vals("T", _T_P1), p1),
        Family("amigo_p2", "e^{-s}/(1+sT)^2", AMIGO_2004, _vals("T", _T_P2), p2),
        Family("amigo_p3", "1/((s+1)(1+sT)^2)", AMIGO_2004, _vals("T", _T_P3), p3),
        Family("amigo_p4", "1/(s+1)^n", AMIGO_2004, _vals("n", range(3, 9)), p4),
        Family(
            "amigo_p5",
            "1/((1+s)(1+as)(1+a^2 s)(1+a^3 s))",
            AMIGO_2004,
            _vals("alpha", _ALPHA_P5),
            p5,
        ),
        Family(
            "amigo_p6",
            "e^{-sL1}/(s(1+sT1)), T1 = 1 - L1",
            AMIGO_2004,
            _vals("L1", _L1),
            p6,
            integrating=True,
        ),
        Family(
            "amigo_p7",
            "T e^{-sL1}/((1+sT)(1+sT1)), T1 = 1 - L1",
            AMIGO_2004,
            tuple({"T": float(T), "L1": L1} for T in (1, 2, 5, 10) for L1 in _L1),
            p7,
        ),
        Family("amigo_p8", "(1-as)/(s+1)^3", AMIGO_2004, _vals("alpha", _ALPHA_P8), p8),
        Family("amigo_p9", "1/((s+1)((sT)^2+1.4sT+1))", AMIGO_2004, _vals("T", _T_P9), p9),
        Family(
            "bench_equal_poles", "1/(s+1)^n", BENCH_2000.format(1), _vals("n", (1, 2, 3, 4, 8)), p4
        ),
        Family(
            "bench_fourth_order",
            "1/((1+s)(1+as)(1+a^2 s)(1+a^3 s))",
            BENCH_2000.format(2),
            _vals("alpha", (0.1, 0.2, 0.5, 1)),
            p5,
        ),
        Family(
            "bench_rhp_zero",
            "(1-as)/(s+1)^3",
            BENCH_2000.format(3),
            _vals("alpha", (0.1, 0.2, 0.5, 1, 2, 5)),
            p8,
        ),
        Family(
            "bench_delay_lag",
            "e^{-s}/(1+sT)",
            BENCH_2000.format(4),
            _vals("T", _T_BENCH),
            delay_lag,
        ),  # fmt: skip
        Family(
            "bench_delay_double_lag",
            "e^{-s}/(1+sT)^2",
            BENCH_2000.format(5),
            _vals("T", _T_BENCH),
            delay_double_lag,
        ),
        Family(
            "bench_fast_slow",
            "100/(s+10)^2 (1/(s+1) + 0.5/(s+0.05))",
            BENCH_2000.format(7),
            ({},),
            fast_slow,
        ),
        Family(
            "bench_conditional",
            "(s+6)^2/(s(s+1)^2(s+36))",
            BENCH_2000.format(8),
            ({},),
            conditional,
            integrating=True,
        ),
        Family(
            "bench_oscillatory",
            "w0^2/((s+1)(s^2+2 zeta w0 s+w0^2)), zeta = 0.1",
            BENCH_2000.format(9),
            _vals("w0", (1, 2, 5, 10)),
            oscillatory,
        ),
    )
}


def families() -> tuple[str, ...]:
    """Names of every registered family, AMIGO batch first."""
    return tuple(_REGISTRY)


def family(name: str) -> Family:
    """The family called ``name`` (see :func:`families`)."""
    try:
        return _REGISTRY[name]
    except KeyError:
        import difflib

        close = difflib.get_close_matches(name, _REGISTRY, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise UnknownNameError(
            f"unknown plant family {name!r}; valid: {', '.join(_REGISTRY)}.{hint}"
        ) from None


def amigo_batch() -> list[Member]:
    """Every member of the AMIGO test batch P1–P9 (133 plants), in order."""
    return [m for n in _REGISTRY if n.startswith("amigo_") for m in _REGISTRY[n].members()]


def all_members() -> list[Member]:
    """Every member of every family."""
    return [m for f in _REGISTRY.values() for m in f.members()]
