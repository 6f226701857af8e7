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
    ``+inf`` and never become the best. Multi-objective optimisers (``multi_objective =
    True``: ``nsga2``, ``smsemoa``) also take ``f`` of shape ``(k, m)``, ``m`` objectives all
    minimised (fixed for the run; ``(k, 1)`` is the same as ``(k,)``); single-objective ones
    refuse ``m >= 2`` (scalarise with :mod:`pidgym.optimizers.scalarize`). ``violation`` is
    ``(k,)`` (total) or ``(k, c)`` (per constraint, each ``>= 0``; NaN counts as ``+inf``);
    rows are compared with Deb's rules (:mod:`pidgym.optimizers.feasibility`; with several
    objectives, constraint domination, :mod:`pidgym.optimizers.pareto`). NaN in ``x``, wrong
    shapes and rows that were not asked raise.
``result``
    :class:`OptimizeResult` with ``best_x``, ``best_f``, ``best_violation``, ``n_evals``,
    ``n_iters`` and ``history``. The best is tracked over *every* told row (for BAS/IBAS the
    antennae included), and only rows with a finite ``f`` can become the best. With ``m >= 2``
    objectives there is no single best (``best_x`` stays ``None``); the result carries the
    Pareto archive instead (``pareto_x``, ``pareto_f``, ``pareto_violation``, see
    :mod:`pidgym.optimizers.archive`) and, after :meth:`Optimizer.set_reference_point`, a
    ``hypervolume`` history.
``stop() -> list[str]``
    Reasons why the algorithm itself cannot usefully continue (empty while running). Budget,
    iteration limit and target belong to :func:`~pidgym.optimizers.minimize`.

Cheap constraints
-----------------
An optional ``constraint(X) -> violation`` callback is evaluated at ask time, and with
``config.max_resample = N > 0`` infeasible proposals are re-drawn in at most ``N`` batched
rounds of ``config.resample_candidates`` candidates per row by the algorithm's own operator;
whatever is still infeasible is asked anyway and ranked with Deb's rules (details:
:mod:`pidgym.optimizers.resampling`).

Subclassing
-----------
Implement ``_init_state()``, ``_ask() -> U`` and ``_tell(U, f, v) -> bool`` in *unit*
coordinates (``[0, 1]^dim``, see :class:`SearchSpace`), optionally ``_stop()`` and the
re-sampling hooks, and list the per-run attributes in ``state_keys`` so that
:meth:`Optimizer.save_state` can persist them (numpy arrays, floats, ints, bools, strings).
All random draws must come from ``self.rng``. Re-sampling: ``_resample_rows(rows)`` draws
fresh proposals for the pending rows ``rows`` (repeats allowed: one entry per candidate) and
per-candidate side arrays (e.g. PSO's velocities); ``_adopt_resampled(rows, U, side)`` stores
the side arrays of the candidates chosen; an operator whose candidates replace several rows
together (BAS: one direction, two antennae) overrides ``_resample_candidates`` and sets
``resample_jointly``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from pidgym.errors import ShapeError
from pidgym.optimizers.archive import ParetoArchive
from pidgym.optimizers.config import (  # noqa: F401  (re-exported for subclasses)
    OptimizerConfig,
    UnknownOptionError,
    _check_choice,
    _check_float,
    _check_int,
    make_config,
)
from pidgym.optimizers.feasibility import best_index
from pidgym.optimizers.objectives import MultiObjectiveMixin
from pidgym.optimizers.persistence import (  # noqa: F401  (re-exported)
    STATE_FORMAT,
    STATE_VERSION,
    config_from_json,
    config_to_json,
    read_state_file,
    seed_to_json,
    write_state_file,
)
from pidgym.optimizers.resampling import ConstraintFn, ResamplingMixin, _total_violation
from pidgym.optimizers.result import OptimizeResult
from pidgym.optimizers.space import SearchSpace
from pidgym.optimizers.state import StateMixin

__all__ = [
    "STATE_FORMAT",
    "STATE_VERSION",
    "ConstraintFn",
    "OptimizeResult",
    "Optimizer",
    "OptimizerConfig",
    "UnknownOptionError",
    "config_from_json",
    "config_to_json",
    "make_config",
    "read_state_file",
    "seed_to_json",
    "write_state_file",
]


# --------------------------------------------------------------------------- base class
class Optimizer(MultiObjectiveMixin, ResamplingMixin, StateMixin, ABC):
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
    multi_objective: ClassVar[bool] = False
    """Whether ``_tell`` takes ``f`` of shape ``(n, m)`` (always 2-D, also for ``m = 1``)."""
    resample_jointly: ClassVar[bool] = False
    """Whether a candidate's rows are accepted only together (all feasible), e.g. BAS."""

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
        self.n_obj = 0  # objectives per row, fixed by the first tell
        self._archive: ParetoArchive | None = None
        self._ref_point: np.ndarray | None = None
        self._hv_every = 1
        self._hv_next = 0
        self._hv_hist: list[tuple[float, float]] = []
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
            if self.config.max_resample > 0 and bool((av > 0).any()):
                U, X, av = self._resample_infeasible(U, X, av)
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
        m = self._n_objectives(f, k)
        if m == 1 and f.ndim == 2:
            f = f.reshape(k)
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
            fF = np.full((n, m) if m > 1 else n, np.inf)
            vF = np.full(n, np.inf)
            fF[idx] = f
            vF[idx] = v
        if av is not None:
            vF = vF + av
        self._pending = None
        self.n_evals += k
        self.n_tells += 1
        self.n_obj = m
        if m == 1:
            self._update_best(X, fF, vF)
        else:
            if self._archive is None:
                self._archive = ParetoArchive(self.dim, m)
            self._archive.update(X, fF, vF)
        if self.multi_objective and m == 1:
            fF = fF[:, None]
        if self._tell(U, fF, vF):
            self.n_iters += 1
            self._hist.append((float(self.n_evals), float(self._best_f)))
            if self._ref_point is not None and self.n_evals >= self._hv_next:
                self.record_hypervolume()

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
        px, pf, pv = self.pareto_front()
        hv = None
        if self._ref_point is not None:
            hv = np.array(self._hv_hist, dtype=float).reshape(-1, 2)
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
            n_objectives=self.n_obj,
            pareto_x=px,
            pareto_f=pf,
            pareto_violation=pv,
            hypervolume=hv,
            ref_point=None if self._ref_point is None else self._ref_point.copy(),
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
