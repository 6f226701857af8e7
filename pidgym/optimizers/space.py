"""The bounded, optionally log-scaled gain box shared by optimisers, environments and RL.

Conventions
-----------
* Physical coordinates ``x``: shape ``(dim,)`` or ``(n, dim)``, in the units of each gain.
* Unit coordinates ``u = to_unit(x)`` in ``[0, 1]^dim``: linear in ``x`` for linear dimensions
  and linear in ``log(x)`` for log dimensions.
* Action coordinates ``a = 2u - 1`` in ``[-1, 1]^dim``: what a Gymnasium agent outputs. For a
  log dimension this is the mapping ``a -> lo * (hi/lo) ** ((a + 1) / 2)``.

Every optimiser sees the box through this object, and so does every environment's action
space, so RL and metaheuristics search exactly the same set.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from pidgym.errors import ConfigError, ShapeError

RepairMode = Literal["clip", "reflect"]


def _as_float_vector(value: Any, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = arr[None]
    if arr.ndim != 1:
        raise ShapeError(f"{name} must be a 1-D sequence, got an array of shape {arr.shape}")
    return arr


def repair_unit(u: Any, mode: RepairMode = "clip") -> np.ndarray:
    """Bring unit coordinates back into ``[0, 1]`` (the optimisers' internal repair).

    Parameters
    ----------
    u : array_like, any shape
        Unit coordinates; must be finite.
    mode : {"clip", "reflect"}
        ``clip`` projects each coordinate onto ``[0, 1]``; ``reflect`` mirrors the overshoot
        back in, folded repeatedly (``u -> |((u + 1) mod 2) - 1|``, a triangle wave), so any
        finite value lands inside and values already inside are returned bit for bit.

    Returns
    -------
    ndarray
        A new float array of the same shape with every entry in ``[0, 1]``.
    """
    arr = np.asarray(u, dtype=float)
    if mode == "clip":
        return np.clip(arr, 0.0, 1.0)
    if mode == "reflect":
        out = arr.copy()
        bad = (arr < 0.0) | (arr > 1.0)
        if bool(bad.any()):
            v = np.mod(arr[bad], 2.0)
            out[bad] = np.where(v > 1.0, 2.0 - v, v)
        return out
    raise ConfigError(f"unknown repair mode {mode!r}; valid modes are 'clip', 'reflect'")


@dataclass(frozen=True, eq=False)
class SearchSpace:
    """A box ``lower <= x <= upper`` with per-dimension names and log scaling.

    Parameters
    ----------
    lower, upper : array_like, shape (dim,)
        Finite bounds with ``lower < upper`` in every dimension.
    names : sequence of str, optional
        One name per dimension (default ``x0, x1, ...``); names must be unique.
    log : bool or sequence of bool
        Log scaling per dimension (or one flag for all). A log dimension needs ``lower > 0``.

    Raises
    ------
    ConfigError
        For ``lower >= upper``, non-finite bounds, log scaling of a non-positive range,
        duplicate names or mismatched lengths.
    """

    lower: np.ndarray
    upper: np.ndarray
    names: tuple[str, ...] = field(default=())
    log: tuple[bool, ...] = field(default=())

    def __init__(
        self,
        lower: Any,
        upper: Any,
        names: Sequence[str] | None = None,
        log: bool | Sequence[bool] = False,
    ) -> None:
        lo = _as_float_vector(lower, "lower")
        hi = _as_float_vector(upper, "upper")
        if lo.shape != hi.shape:
            raise ConfigError(
                f"lower and upper must have the same length, got {lo.shape[0]} and {hi.shape[0]}"
            )
        dim = lo.shape[0]
        if dim == 0:
            raise ConfigError("a search space needs at least one dimension")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ConfigError(f"bounds must be finite, got lower={lo.tolist()} upper={hi.tolist()}")
        if names is None:
            names_t = tuple(f"x{i}" for i in range(dim))
        else:
            names_t = tuple(str(n) for n in names)
        if len(names_t) != dim:
            raise ConfigError(f"got {len(names_t)} names for {dim} dimensions")
        if len(set(names_t)) != dim:
            raise ConfigError(f"dimension names must be unique, got {names_t}")
        bad = [names_t[i] for i in range(dim) if not lo[i] < hi[i]]
        if bad:
            raise ConfigError(
                "every lower bound must be strictly below its upper bound; violated for "
                + ", ".join(f"{n} ({lo[names_t.index(n)]} >= {hi[names_t.index(n)]})" for n in bad)
            )
        if isinstance(log, bool | np.bool_):
            log_t = (bool(log),) * dim
        else:
            log_t = tuple(bool(v) for v in log)
        if len(log_t) != dim:
            raise ConfigError(f"got {len(log_t)} log flags for {dim} dimensions")
        bad_log = [names_t[i] for i in range(dim) if log_t[i] and lo[i] <= 0.0]
        if bad_log:
            raise ConfigError(
                f"log scaling needs a positive range; lower bound <= 0 for {', '.join(bad_log)}"
            )
        lo.setflags(write=False)
        hi.setflags(write=False)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "names", names_t)
        object.__setattr__(self, "log", log_t)
        mask = np.array(log_t, dtype=bool)
        object.__setattr__(self, "_log_mask", mask)
        t_lo = np.where(mask, np.log(np.where(mask, lo, 1.0)), lo)
        t_hi = np.where(mask, np.log(np.where(mask, hi, 1.0)), hi)
        object.__setattr__(self, "_t_lo", t_lo)
        object.__setattr__(self, "_t_span", t_hi - t_lo)

    # ------------------------------------------------------------------ basics
    @property
    def dim(self) -> int:
        """Number of dimensions."""
        return int(self.lower.shape[0])

    @property
    def width(self) -> np.ndarray:
        """``upper - lower`` in physical units, shape ``(dim,)``."""
        return self.upper - self.lower

    def __repr__(self) -> str:
        dims = ", ".join(
            f"{n}=[{lo:g}, {hi:g}]{' log' if lg else ''}"
            for n, lo, hi, lg in zip(self.names, self.lower, self.upper, self.log, strict=True)
        )
        return f"SearchSpace({dims})"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SearchSpace):
            return NotImplemented
        return (
            self.names == other.names
            and self.log == other.log
            and np.array_equal(self.lower, other.lower)
            and np.array_equal(self.upper, other.upper)
        )

    def __hash__(self) -> int:
        return hash((self.names, self.log, self.lower.tobytes(), self.upper.tobytes()))

    # ------------------------------------------------------------ validation
    def check(self, x: Any, name: str = "x", *, inside: bool = False) -> np.ndarray:
        """Return ``x`` as a float array of shape ``(dim,)`` or ``(n, dim)``, or raise.

        Raises :class:`ShapeError` for a wrong trailing dimension and ``ValueError`` for
        NaN/inf entries, or (``inside=True``) for points outside the box.
        """
        arr = np.asarray(x, dtype=float)
        if arr.ndim not in (1, 2) or arr.shape[-1] != self.dim:
            raise ShapeError(
                f"{name} has shape {arr.shape}, expected ({self.dim},) or (n, {self.dim}) "
                f"for the space {self.names}"
            )
        if not np.all(np.isfinite(arr)):
            rows = np.unique(np.nonzero(~np.isfinite(np.atleast_2d(arr)))[0])
            raise ValueError(f"{name} contains NaN or inf (rows {rows.tolist()})")
        if inside and not bool(np.all(self.contains(arr))):
            rows = np.nonzero(~np.atleast_1d(self.contains(arr)))[0]
            raise ValueError(f"{name} rows {rows.tolist()} lie outside the bounds of {self!r}")
        return arr

    def contains(self, x: Any, tol: float = 0.0) -> np.ndarray | bool:
        """Whether each point lies inside the box (``tol`` relative to the width)."""
        arr = np.asarray(x, dtype=float)
        slack = tol * self.width
        ok = np.all((arr >= self.lower - slack) & (arr <= self.upper + slack), axis=-1)
        return bool(ok) if np.ndim(ok) == 0 else ok

    # -------------------------------------------------------------- mappings
    def to_unit(self, x: Any) -> np.ndarray:
        """Physical -> unit coordinates in ``[0, 1]`` (log dims linear in ``log x``)."""
        arr = np.asarray(x, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(self._log_mask, np.log(np.where(self._log_mask, arr, 1.0)), arr)
        return (t - self._t_lo) / self._t_span

    def from_unit(self, u: Any) -> np.ndarray:
        """Unit -> physical coordinates; the inverse of :meth:`to_unit`.

        Endpoints map exactly onto ``lower`` and ``upper``.
        """
        arr = np.asarray(u, dtype=float)
        t = self._t_lo + arr * self._t_span
        x = np.where(self._log_mask, np.exp(np.where(self._log_mask, t, 0.0)), t)
        x = np.where(arr == 0.0, self.lower, x)
        x = np.where(arr == 1.0, self.upper, x)
        return x

    def from_action(self, a: Any) -> np.ndarray:
        """Action in ``[-1, 1]`` -> physical gains: ``lo*(hi/lo)**((a+1)/2)`` for log dims.

        Actions outside ``[-1, 1]`` are clipped first (SB3 policies may overshoot); NaN
        actions raise ``ValueError``.
        """
        arr = np.asarray(a, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise ValueError("action contains NaN or inf; expected values in [-1, 1]")
        return self.from_unit((np.clip(arr, -1.0, 1.0) + 1.0) / 2.0)

    def to_action(self, x: Any) -> np.ndarray:
        """Physical gains -> action in ``[-1, 1]``; the inverse of :meth:`from_action`."""
        return 2.0 * self.to_unit(x) - 1.0

    # ---------------------------------------------------------------- repair
    def repair(self, x: Any, mode: RepairMode = "clip") -> np.ndarray:
        """Bring points back into the box, in unit coordinates.

        ``clip`` projects onto the nearest face; ``reflect`` mirrors the overshoot back in
        (folded repeatedly, so any finite point lands inside). Points already inside are
        returned unchanged (bit for bit). On a log dimension a value ``<= 0`` (no logarithm)
        is mapped onto the lower bound in both modes, instead of a silent NaN.
        """
        arr = np.asarray(x, dtype=float)
        inside = (arr >= self.lower) & (arr <= self.upper)
        if bool(np.all(inside)):
            return arr.copy()
        u = self.to_unit(arr)
        u = np.where(self._log_mask & ~(arr > 0.0), 0.0, u)
        if mode == "clip":
            v = np.clip(u, 0.0, 1.0)
        elif mode == "reflect":
            v = np.mod(u, 2.0)
            v = np.where(v > 1.0, 2.0 - v, v)
        else:
            raise ConfigError(f"unknown repair mode {mode!r}; valid modes are 'clip', 'reflect'")
        return np.where(inside, arr, self.from_unit(v))

    def repair_unit(self, u: Any, mode: RepairMode = "clip") -> np.ndarray:
        """Repair points given in unit coordinates (see :func:`repair_unit`)."""
        return repair_unit(u, mode)

    # -------------------------------------------------------------- sampling
    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` points uniform in unit coordinates (log-uniform on log dims), ``(n, dim)``."""
        return self.from_unit(rng.random((int(n), self.dim)))

    @property
    def center(self) -> np.ndarray:
        """Centre of the box in physical coordinates: ``(lower + upper) / 2``."""
        return (self.lower + self.upper) / 2.0

    # --------------------------------------------------------- conversions
    def as_dict(self, x: Any) -> dict[str, float] | list[dict[str, float]]:
        """Name -> value mapping of one point (or a list of them for a batch)."""
        arr = self.check(x)
        if arr.ndim == 1:
            return {n: float(v) for n, v in zip(self.names, arr, strict=True)}
        return [{n: float(v) for n, v in zip(self.names, row, strict=True)} for row in arr]

    def from_mapping(self, values: Mapping[str, float]) -> np.ndarray:
        """Vector from a name -> value mapping; unknown or missing names raise."""
        unknown = sorted(set(values) - set(self.names))
        if unknown:
            raise ConfigError(f"unknown dimension(s) {unknown}; valid names are {list(self.names)}")
        missing = [n for n in self.names if n not in values]
        if missing:
            raise ConfigError(f"missing value(s) for {missing}")
        return np.array([float(values[n]) for n in self.names])

    def to_config(self) -> dict[str, Any]:
        """A JSON-ready description (inverse: :meth:`from_config`)."""
        return {
            "names": list(self.names),
            "lower": self.lower.tolist(),
            "upper": self.upper.tolist(),
            "log": list(self.log),
        }

    @classmethod
    def from_config(cls, config: Mapping[str, Any]) -> SearchSpace:
        """Rebuild a space written by :meth:`to_config`."""
        allowed = {"names", "lower", "upper", "log"}
        extra = sorted(set(config) - allowed)
        if extra:
            raise ConfigError(
                f"unknown search-space key(s) {extra}; valid keys are {sorted(allowed)}"
            )
        return cls(
            config["lower"],
            config["upper"],
            names=config.get("names"),
            log=config.get("log", False),
        )
