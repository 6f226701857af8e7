"""The ask/tell contract shared by every pidgym optimiser, and its bookkeeping.

Contract (identical for every algorithm, in *physical* units)
-------------------------------------------------------------
``ask() -> X``
    ``(n, dim)`` float64 array inside the bounds of the :class:`SearchSpace`; ``n`` may vary
    between calls (PSO-DE asks only for the personal bests that improved; BAS asks for three
    points). ``ask()`` twice without a ``tell()`` in between raises.
``tell(x, f, violation=None)``
    ``x`` are rows of the last ``ask()`` (all of them, in any order, or a subset: rows that are
    not told count as failed evaluations, ``f = violation = +inf``, and are *not* counted in
    ``n_evals``; :func:`pidgym.optimizers.minimize` uses this to truncate the last batch so the
    budget is never exceeded). ``f`` has shape ``(k,)`` and is minimised; NaN and ±inf rank as
    ``+inf`` and never become the best. ``violation`` is ``(k,)`` (total) or ``(k, m)`` (per
    constraint, each ``>= 0``; NaN counts as ``+inf``); rows are compared with Deb's rules
    (:mod:`pidgym.optimizers.feasibility`). NaN in ``x``, wrong shapes and rows that were not
    asked raise.
``result``
    :class:`OptimizeResult` with ``best_x``, ``best_f``, ``best_violation``, ``n_evals``,
    ``n_iters`` and ``history``. The best is tracked over *every* told row (for BAS/IBAS the
    antennae included), and only rows with a finite ``f`` can become the best.
``stop() -> list[str]``
    Reasons why the algorithm itself cannot usefully continue (empty while running). Budget,
    iteration limit and target belong to :func:`~pidgym.optimizers.minimize`.

Cheap constraints
-----------------
An optional ``constraint(X) -> violation`` callback (``(n,)`` or ``(n, m)``, each ``>= 0``) is
evaluated at ask time. With ``config.max_resample = N > 0`` infeasible proposals are re-drawn
by the algorithm's own operator up to ``N`` times (new ``r1, r2`` for PSO, new indices and
crossover masks for DE, new offspring for GA, a new direction for BAS/IBAS); whatever is
still infeasible is asked anyway and ranked with Deb's rules, so it can never displace a
feasible point. Its ask-time violation is added to any violation passed to ``tell``. This
bounds the papers' "repeat until feasible" loops, which can otherwise run forever.

Subclassing
-----------
Implement ``_init_state()``, ``_ask() -> U`` and ``_tell(U, f, v) -> bool`` in *unit*
coordinates (``[0, 1]^dim``, see :class:`SearchSpace`), optionally ``_resample(U, bad)`` and
``_stop()``, and list the per-run attributes in ``state_keys`` so that
:meth:`Optimizer.save_state` can persist them (numpy arrays, floats, ints, bools, strings).
All random draws must come from ``self.rng``.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import tempfile
import zipfile
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from pidgym.errors import ConfigError, ShapeError
from pidgym.optimizers.feasibility import best_index
from pidgym.optimizers.space import SearchSpace

ConstraintFn = Callable[[np.ndarray], Any]

STATE_FORMAT = "pidgym-optimizer-state"
STATE_VERSION = 1


class UnknownOptionError(ConfigError, TypeError):
    """An unknown configuration key (a ``ValueError`` *and* a ``TypeError``)."""


# --------------------------------------------------------------------------- config
def _check_int(name: str, value: Any, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ConfigError(f"{name} must be an int, got {value!r} ({type(value).__name__})")
    if value < minimum:
        raise ConfigError(f"{name} must be >= {minimum}, got {value}")


def _check_float(
    name: str,
    value: Any,
    low: float = -np.inf,
    high: float = np.inf,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ConfigError(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    v = float(value)
    ok = np.isfinite(v) or (v == high == np.inf and not high_open)
    lo_ok = v > low if low_open else v >= low
    hi_ok = v < high if high_open else v <= high
    if not (ok and lo_ok and hi_ok):
        lb = "(" if low_open else "["
        hb = ")" if high_open else "]"
        raise ConfigError(f"{name} must be a finite number in {lb}{low}, {high}{hb}, got {value!r}")


def _check_choice(name: str, value: Any, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ConfigError(f"{name} must be one of {list(choices)}, got {value!r}")


@dataclass(frozen=True)
class OptimizerConfig:
    """Settings every optimiser shares (subclasses add their own fields).

    Attributes
    ----------
    max_resample : int
        How many times an infeasible proposal (by the cheap ask-time constraint) is re-drawn
        before it is asked anyway and ranked by Deb's rules. ``0`` (default) never re-draws.
    tol_x : float
        :meth:`Optimizer.stop` reports ``"tol_x"`` once the algorithm's spread (population
        extent, or step size for BAS) falls below this, in unit coordinates.
    """

    max_resample: int = 0
    tol_x: float = 1e-12

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise :class:`ConfigError` for out-of-range values (subclasses extend it)."""
        _check_int("max_resample", self.max_resample, 0)
        _check_float("tol_x", self.tol_x, 0.0)

    def to_dict(self) -> dict[str, Any]:
        """Field name -> value (JSON-ready for the built-in configs)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


def make_config(config_cls: type[OptimizerConfig], algorithm: str, **overrides: Any):
    """Build ``config_cls(**overrides)``, rejecting unknown keys with a "did you mean"."""
    import difflib

    valid = [f.name for f in dataclasses.fields(config_cls)]
    unknown = [k for k in overrides if k not in valid]
    if unknown:
        hints = []
        for k in unknown:
            close = difflib.get_close_matches(k, valid, n=1)
            hints.append(f"{k!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
        raise UnknownOptionError(
            f"unknown config key(s) for optimizer {algorithm!r}: {', '.join(hints)}; "
            f"valid keys are {valid}"
        )
    return config_cls(**overrides)


# --------------------------------------------------------------------------- result
@dataclass(frozen=True)
class OptimizeResult:
    """The record of a run (a snapshot; later ask/tell calls do not change it).

    Attributes
    ----------
    best_x : ndarray, shape (dim,), or None
        Best point in physical units (``None`` until some row had a finite ``f``).
    best_f : float
        Its fitness (``inf`` while ``best_x`` is ``None``).
    best_violation : float
        Its total constraint violation (0 = feasible; ``inf`` while ``best_x`` is ``None``).
    n_evals : int
        Number of fitness evaluations told so far (rows of ``tell``).
    n_iters : int
        Number of completed iterations (generations) as the algorithm defines them.
    history : ndarray, shape (n_iters, 2)
        Per completed iteration: ``[n_evals so far, best_f so far]``.
    stop_reasons : tuple of str
        Why the run stopped (filled by :func:`~pidgym.optimizers.minimize`; otherwise the
        algorithm's own :meth:`Optimizer.stop`).
    optimizer : str
        Registry name of the algorithm.
    """

    best_x: np.ndarray | None
    best_f: float
    best_violation: float
    n_evals: int
    n_iters: int
    history: np.ndarray
    stop_reasons: tuple[str, ...] = ()
    optimizer: str = ""
    names: tuple[str, ...] = field(default=())

    @property
    def feasible(self) -> bool:
        """Whether the best point satisfies every constraint."""
        return self.best_x is not None and self.best_violation == 0.0

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (``best_x`` also as a name -> value mapping)."""
        bx = None if self.best_x is None else self.best_x.tolist()
        return {
            "optimizer": self.optimizer,
            "best_x": bx,
            "best_gains": None if bx is None else dict(zip(self.names, bx, strict=True)),
            "best_f": self.best_f,
            "best_violation": self.best_violation,
            "n_evals": self.n_evals,
            "n_iters": self.n_iters,
            "stop_reasons": list(self.stop_reasons),
            "history": self.history.tolist(),
        }


# --------------------------------------------------------------------------- base class
class Optimizer(ABC):
    """Base class: validation, best tracking, constraints, persistence (template methods).

    Parameters
    ----------
    space : SearchSpace
        The box to search (physical units).
    config : OptimizerConfig, optional
        An instance of ``config_cls``; default ``config_cls()`` (the registry defaults).
    seed : int, numpy.random.SeedSequence or None
        Seeds the one :class:`numpy.random.Generator` (PCG64) every draw comes from.
    constraint : callable, optional
        Cheap ask-time constraint ``(X (n, dim)) -> violation (n,) or (n, m)``, see module doc.
    """

    name: ClassVar[str] = ""
    config_cls: ClassVar[type[OptimizerConfig]] = OptimizerConfig
    state_keys: ClassVar[tuple[str, ...]] = ()

    def __init__(
        self,
        space: SearchSpace,
        config: OptimizerConfig | None = None,
        seed: int | np.random.SeedSequence | None = 0,
        constraint: ConstraintFn | None = None,
    ) -> None:
        if not isinstance(space, SearchSpace):
            raise TypeError(
                f"space must be a pidgym.optimizers.SearchSpace, got {type(space).__name__}; "
                "build one with SearchSpace(lower, upper)"
            )
        if config is None:
            config = self.config_cls()
        if not isinstance(config, self.config_cls):
            raise TypeError(
                f"{type(self).__name__} needs a {self.config_cls.__name__} config, "
                f"got {type(config).__name__}"
            )
        if constraint is not None and not callable(constraint):
            raise TypeError(f"constraint must be callable or None, got {type(constraint).__name__}")
        self.space = space
        self.config = config
        self.constraint = constraint
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.dim = space.dim
        self._lo = space.lower
        self._hi = space.upper
        self._width = space.width
        self._any_log = any(space.log)
        self.n_evals = 0
        self.n_iters = 0
        self.n_tells = 0
        self._best_x: np.ndarray | None = None
        self._best_f = np.inf
        self._best_v = np.inf
        self._hist: list[tuple[float, float]] = []
        self._pending: tuple[np.ndarray, np.ndarray, np.ndarray | None] | None = None
        self._init_state()

    # ------------------------------------------------------------ subclass hooks
    @abstractmethod
    def _init_state(self) -> None:
        """Create the per-run state attributes (listed in ``state_keys``)."""

    @abstractmethod
    def _ask(self) -> np.ndarray:
        """Return proposals in unit coordinates, shape ``(n, dim)``, each in ``[0, 1]``."""

    @abstractmethod
    def _tell(self, U: np.ndarray, f: np.ndarray, v: np.ndarray) -> bool:
        """Update the state; ``f, v`` of shape ``(n,)``; return True if an iteration ended."""

    def _resample(self, U: np.ndarray, bad: np.ndarray) -> np.ndarray | None:
        """Re-draw the proposals flagged in ``bad`` (shape ``(n,)``); ``None``: cannot."""
        return None

    def _stop(self) -> list[str]:
        """Algorithm-specific stop reasons (empty while it can continue)."""
        return []

    # ------------------------------------------------------------ conversions
    def _to_phys(self, U: np.ndarray) -> np.ndarray:
        if self._any_log:
            X = self.space.from_unit(U)
        else:
            X = self._lo + U * self._width
        return np.minimum(np.maximum(X, self._lo), self._hi)

    def _constraint_violation(self, X: np.ndarray) -> np.ndarray:
        assert self.constraint is not None
        try:
            raw = self.constraint(X)
        except Exception as exc:  # re-raise with context
            raise RuntimeError(
                f"the cheap constraint callback raised on {X.shape[0]} rows"
            ) from exc
        return _total_violation(raw, X.shape[0], "constraint(X)")

    # ------------------------------------------------------------ public API
    def ask(self) -> np.ndarray:
        """Propose the next batch, ``(n, dim)`` in physical units, inside the bounds."""
        if self._pending is not None:
            raise RuntimeError(
                f"ask() called again before tell(); {self._pending[0].shape[0]} rows from the "
                "previous ask() are still pending: evaluate them and call tell(x, f)"
            )
        U = self._ask()
        X = self._to_phys(U)
        av = None
        if self.constraint is not None:
            av = self._constraint_violation(X)
            tries = 0
            while tries < self.config.max_resample and bool((av > 0).any()):
                U2 = self._resample(U, av > 0)
                if U2 is None:
                    break
                U = U2
                X = self._to_phys(U)
                av = self._constraint_violation(X)
                tries += 1
            if not av.any():
                av = None
        self._pending = (X, U, av)
        return X.copy()

    def tell(self, x: Any, f: Any, violation: Any = None) -> None:
        """Report fitness (and optionally violation) for rows of the last ``ask()``."""
        if self._pending is None:
            raise RuntimeError("tell() without a pending ask(); call ask() first")
        X, U, av = self._pending
        x = np.asarray(x, dtype=float)
        n = X.shape[0]
        if x.ndim != 2 or x.shape[1] != self.dim:
            raise ShapeError(
                f"x has shape {x.shape}, expected (k, {self.dim}) with rows from the last ask() "
                f"({n} rows)"
            )
        if not np.all(np.isfinite(x)):
            raise ValueError("x contains NaN or inf; pass back the rows that ask() returned")
        k = x.shape[0]
        f = np.asarray(f, dtype=float)
        if f.shape != (k,):
            raise ShapeError(f"f has shape {f.shape}, expected ({k},): one fitness per row of x")
        if x.shape == X.shape and np.array_equal(x, X):
            idx = None
        else:
            idx = _match_rows(x, X)
        if not np.isfinite(f).all():
            f = np.where(np.isfinite(f), f, np.inf)
        v = np.zeros(k) if violation is None else _total_violation(violation, k, "violation")
        if idx is None:
            fF, vF = f, v
        else:
            fF = np.full(n, np.inf)
            vF = np.full(n, np.inf)
            fF[idx] = f
            vF[idx] = v
        if av is not None:
            vF = vF + av
        self._pending = None
        self.n_evals += k
        self.n_tells += 1
        self._update_best(X, fF, vF)
        if self._tell(U, fF, vF):
            self.n_iters += 1
            self._hist.append((float(self.n_evals), float(self._best_f)))

    def _update_best(self, X: np.ndarray, f: np.ndarray, v: np.ndarray) -> None:
        fin = np.isfinite(f)
        if not fin.all():
            if not fin.any():
                return
            v = np.where(fin, v, np.inf)
        i = best_index(f, v)
        if not np.isfinite(f[i]):
            return
        if v[i] < self._best_v or (v[i] == self._best_v and f[i] < self._best_f):
            self._best_x = X[i].copy()
            self._best_f = float(f[i])
            self._best_v = float(v[i])

    @property
    def result(self) -> OptimizeResult:
        """Snapshot of the best point so far and the counters."""
        hist = np.array(self._hist, dtype=float).reshape(-1, 2)
        return OptimizeResult(
            best_x=None if self._best_x is None else self._best_x.copy(),
            best_f=self._best_f,
            best_violation=self._best_v,
            n_evals=self.n_evals,
            n_iters=self.n_iters,
            history=hist,
            stop_reasons=tuple(self.stop()),
            optimizer=self.name or type(self).__name__,
            names=self.space.names,
        )

    def stop(self) -> list[str]:
        """Reasons the algorithm should stop (empty list while it can continue)."""
        return list(self._stop())

    @property
    def pending(self) -> bool:
        """Whether an ``ask()`` is waiting for its ``tell()``."""
        return self._pending is not None

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(dim={self.dim}, n_evals={self.n_evals}, "
            f"n_iters={self.n_iters}, best_f={self._best_f:g})"
        )

    # ------------------------------------------------------------ persistence
    def state_dict(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """The whole state as ``(meta, arrays)``: JSON-ready metadata and named arrays."""
        if self._pending is not None:
            raise RuntimeError(
                "cannot save the state while an ask() is pending; save between tell() and ask()"
            )
        arrays: dict[str, np.ndarray] = {}
        kinds: dict[str, str] = {}
        scalars: dict[str, Any] = {}
        for key in self.state_keys:
            value = getattr(self, key)
            if isinstance(value, np.ndarray):
                arrays[f"state.{key}"] = value
                kinds[key] = "array"
            elif isinstance(value, float | np.floating):
                arrays[f"state.{key}"] = np.array(value, dtype=np.float64)
                kinds[key] = "float"
            elif value is None or isinstance(value, bool | int | str | np.integer | np.bool_):
                scalars[key] = value.item() if isinstance(value, np.generic) else value
                kinds[key] = "json"
            else:
                raise TypeError(f"state attribute {key!r} has unsupported type {type(value)}")
        arrays["base.best_f"] = np.array(self._best_f)
        arrays["base.best_v"] = np.array(self._best_v)
        if self._best_x is not None:
            arrays["base.best_x"] = self._best_x
        arrays["base.history"] = np.array(self._hist, dtype=float).reshape(-1, 2)
        seed = seed_to_json(self.seed)
        meta = {
            "format": STATE_FORMAT,
            "version": STATE_VERSION,
            "optimizer": self.name,
            "class": f"{type(self).__module__}:{type(self).__qualname__}",
            "config": _jsonable_config(self.config),
            "space": self.space.to_config(),
            "seed": seed,
            "rng": self.rng.bit_generator.state,
            "counters": {"n_evals": self.n_evals, "n_iters": self.n_iters, "n_tells": self.n_tells},
            "kinds": kinds,
            "scalars": scalars,
        }
        return meta, arrays

    def save_state(self, path: str | os.PathLike[str]) -> Path:
        """Write the whole state to ``path`` (a ``.npz`` file; see :mod:`pidgym.optimizers`).

        Format: an uncompressed NumPy ``.npz`` zip (read with ``allow_pickle=False``) holding
        ``meta.json`` (UTF-8 JSON: format tag, version, registry name, class path, config,
        search space, seed, the PCG64 bit-generator state, counters) and one ``.npy`` array
        per state array (``state.<key>``, ``base.best_x``, ``base.best_f``, ``base.best_v``,
        ``base.history``). Floats are stored as float64 arrays, so restoring is bit-exact. The
        file is written to a temporary name and renamed, so it is never half-written.
        """
        meta, arrays = self.state_dict()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                with zipfile.ZipFile(fh, "w", compression=zipfile.ZIP_STORED) as zf:
                    zf.writestr("meta.json", json.dumps(meta, indent=1, allow_nan=False))
                    for key, arr in arrays.items():
                        buf = io.BytesIO()
                        np.lib.format.write_array(buf, np.asarray(arr), allow_pickle=False)
                        zf.writestr(f"{key}.npy", buf.getvalue())
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except BaseException:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
            raise
        return path

    @classmethod
    def load_state(
        cls, path: str | os.PathLike[str], constraint: ConstraintFn | None = None
    ) -> Optimizer:
        """Rebuild an optimiser saved by :meth:`save_state`; it continues bit-identically.

        Called on :class:`Optimizer` it returns an instance of the saved class; called on a
        subclass it also checks the file holds that class. The constraint callback is code,
        not state: pass it again.
        """
        meta, arrays = read_state_file(path)
        from pidgym.optimizers.registry import resolve_class

        klass = resolve_class(meta["optimizer"], meta["class"])
        if not issubclass(klass, cls):
            raise TypeError(f"{path} holds a {klass.__name__}, not a {cls.__name__}")
        space = SearchSpace.from_config(meta["space"])
        config = klass.config_cls(**_config_from_json(klass.config_cls, meta["config"]))
        seed = meta["seed"]
        if isinstance(seed, dict):
            seed = np.random.SeedSequence(seed["entropy"], spawn_key=tuple(seed["spawn_key"]))
        opt = klass(space, config=config, seed=seed, constraint=constraint)
        opt._restore(meta, arrays)
        return opt

    def _restore(self, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        for key, kind in meta["kinds"].items():
            if kind == "array":
                setattr(self, key, np.array(arrays[f"state.{key}"]))  # writable copy
            elif kind == "float":
                setattr(self, key, float(arrays[f"state.{key}"]))
            else:
                setattr(self, key, meta["scalars"][key])
        self.rng.bit_generator.state = meta["rng"]
        c = meta["counters"]
        self.n_evals, self.n_iters, self.n_tells = c["n_evals"], c["n_iters"], c["n_tells"]
        self._best_f = float(arrays["base.best_f"])
        self._best_v = float(arrays["base.best_v"])
        bx = arrays.get("base.best_x")
        self._best_x = None if bx is None else np.array(bx)
        self._hist = [(float(a), float(b)) for a, b in arrays["base.history"]]
        self._pending = None


def read_state_file(path: str | os.PathLike[str]) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read ``(meta, arrays)`` from a state file written by :meth:`Optimizer.save_state`."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path, "r") as zf:
            meta = json.loads(zf.read("meta.json").decode("utf-8"))
            arrays = {}
            for info in zf.infolist():
                if info.filename.endswith(".npy"):
                    with zf.open(info) as fh:
                        arr = np.lib.format.read_array(io.BytesIO(fh.read()), allow_pickle=False)
                    arrays[info.filename[:-4]] = arr
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path} is not a pidgym optimizer state file") from exc
    if meta.get("format") != STATE_FORMAT:
        raise ConfigError(f"{path} is not a pidgym optimizer state file (format tag missing)")
    if meta.get("version") != STATE_VERSION:
        raise ConfigError(
            f"{path} has state format version {meta.get('version')}, this pidgym reads "
            f"version {STATE_VERSION}"
        )
    return meta, arrays


def load_optimizer(
    path: str | os.PathLike[str], constraint: ConstraintFn | None = None
) -> Optimizer:
    """Rebuild any optimiser saved by :meth:`Optimizer.save_state` (see there)."""
    return Optimizer.load_state(path, constraint=constraint)


# --------------------------------------------------------------------------- helpers
def seed_to_json(seed: Any) -> Any:
    """JSON form of a seed: int, None, ``{"entropy", "spawn_key"}`` or a repr string."""
    if isinstance(seed, np.random.SeedSequence):
        return {"entropy": seed.entropy, "spawn_key": list(seed.spawn_key)}
    if isinstance(seed, np.integer):
        return int(seed)
    if seed is None or isinstance(seed, int):
        return seed
    return repr(seed)


def _jsonable_config(config: OptimizerConfig) -> dict[str, Any]:
    out = {}
    for k, v in config.to_dict().items():
        if isinstance(v, tuple):
            v = list(v)
        if isinstance(v, float) and not np.isfinite(v):
            v = {"float": repr(v)}
        out[k] = v
    return out


def _config_from_json(config_cls: type[OptimizerConfig], d: dict[str, Any]) -> dict[str, Any]:
    types = {f.name: f.type for f in dataclasses.fields(config_cls)}
    out = {}
    for k, v in d.items():
        if isinstance(v, dict) and set(v) == {"float"}:
            v = float(v["float"])
        elif isinstance(v, list) and "tuple" in str(types.get(k, "")):
            v = tuple(v)
        out[k] = v
    return out


def _total_violation(raw: Any, n: int, what: str) -> np.ndarray:
    v = np.asarray(raw, dtype=float)
    if v.ndim == 2 and v.shape[0] == n:
        bad = v < 0
        if bad.any():
            raise ValueError(
                f"{what} has negative entries (rows {np.unique(np.nonzero(bad)[0]).tolist()}); "
                "violations must be >= 0 (0 = satisfied): pass np.maximum(g, 0) for g(x) <= 0"
            )
        v = np.where(np.isnan(v), np.inf, v).sum(axis=1)
    elif v.shape == (n,):
        if (v < 0).any():
            raise ValueError(
                f"{what} has negative entries (rows {np.nonzero(v < 0)[0].tolist()}); "
                "violations must be >= 0 (0 = satisfied): pass np.maximum(g, 0) for g(x) <= 0"
            )
        v = np.where(np.isnan(v), np.inf, v)
    else:
        raise ShapeError(
            f"{what} has shape {v.shape}, expected ({n},) (total) or ({n}, m) (per constraint)"
        )
    return v


def _match_rows(x: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Indices into ``X`` of the rows of ``x`` (a subset, any order); raise for strangers."""
    free: dict[bytes, list[int]] = {}
    for i in range(X.shape[0] - 1, -1, -1):
        free.setdefault(X[i].tobytes(), []).append(i)
    idx = np.empty(x.shape[0], dtype=np.int64)
    for j in range(x.shape[0]):
        slots = free.get(x[j].tobytes())
        if not slots:
            raise ValueError(
                f"row {j} of x was not returned by the last ask() (or is told twice); tell() "
                f"accepts only rows of the pending batch of {X.shape[0]} points, unmodified"
            )
        idx[j] = slots.pop()
    return idx
