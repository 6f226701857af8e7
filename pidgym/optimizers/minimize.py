"""``minimize``: the one optimisation loop (ask, evaluate, tell, stop, checkpoint) for all.

Example
-------
>>> import numpy as np
>>> from pidgym.optimizers import SearchSpace, minimize
>>> space = SearchSpace([-5, -5, -5], [5, 5, 5])
>>> res = minimize(lambda X: ((X - 1.0) ** 2).sum(axis=1), space, "psode", budget=2000)
>>> res.best_f < 1e-3
True
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.errors import ConfigError, ShapeError
from pidgym.optimizers.base import (
    Optimizer,
    read_state_file,
    seed_to_json,
)
from pidgym.optimizers.registry import load_optimizer, make_optimizer
from pidgym.optimizers.resampling import ConstraintFn
from pidgym.optimizers.result import OptimizeResult
from pidgym.optimizers.scalarize import weighted_sum
from pidgym.optimizers.space import SearchSpace

FitnessFn = Callable[[np.ndarray], Any]
Callback = Callable[[Optimizer], Any]


def _evaluate(fitness: FitnessFn, X: np.ndarray, multi: bool = False) -> tuple[np.ndarray, Any]:
    out = fitness(X)
    viol = None
    if isinstance(out, tuple):
        if len(out) != 2:
            raise ShapeError(
                f"fitness returned a tuple of length {len(out)}; expected f or (f, violation)"
            )
        out, viol = out
    f = np.asarray(out, dtype=float)
    n = X.shape[0]
    if multi and f.ndim == 2 and f.shape[0] == n and f.shape[1] >= 1:
        return f, viol
    if f.ndim == 2 and f.shape[0] == n and f.shape[1] >= 2:
        raise ShapeError(
            f"fitness returned {f.shape[1]} objectives (shape {f.shape}) for a single-objective "
            "optimizer; use 'nsga2' or 'smsemoa', or pass objective_weights=[...] (weighted "
            "sum) or wrap the fitness with pidgym.optimizers.scalarize"
        )
    if f.shape != (n,):
        raise ShapeError(
            f"fitness returned shape {f.shape} for a batch X of shape {X.shape}; "
            f"expected ({n},): one value per row (fitness gets the whole batch)"
            + (f", or ({n}, m) for m objectives" if multi else "")
        )
    return f, viol


def minimize(
    fitness: FitnessFn,
    space: SearchSpace,
    optimizer: str | Optimizer,
    budget: int,
    *,
    max_iters: int | None = None,
    target: float | None = None,
    seed: int | np.random.SeedSequence | None = 0,
    config: Mapping[str, Any] | None = None,
    progress: bool | None = None,
    checkpoint: str | os.PathLike[str] | None = None,
    checkpoint_every: int = 10,
    callbacks: Iterable[Callback] = (),
    constraint: ConstraintFn | None = None,
    resume: bool = False,
    ref_point: Any = None,
    hv_every: int | None = None,
    objective_weights: Any = None,
) -> OptimizeResult:
    """Minimise a batched ``fitness`` over ``space`` with any registered optimiser.

    Parameters
    ----------
    fitness : callable
        ``fitness(X)`` with ``X`` of shape ``(n, dim)`` (physical units) returns ``f`` of
        shape ``(n,)`` or ``(f, violation)`` with violation ``(n,)`` or ``(n, c)``, ``>= 0``.
        For a multi-objective optimizer (``"nsga2"``, ``"smsemoa"``) ``f`` may be ``(n, m)``;
        the result then carries the Pareto archive (``pareto_x``, ``pareto_f``).
    space : SearchSpace
    optimizer : str or Optimizer
        A registry name (built with ``seed``, ``config`` and ``constraint``) or a ready
        optimiser object (then ``config`` must be ``None``; its space must equal ``space``).
    budget : int
        Maximum number of fitness evaluations (rows). Counted exactly: if a batch would
        overshoot, only its first ``budget - n_evals`` rows are evaluated and told (the rest
        count as failed, unevaluated proposals); the run then stops with reason ``"budget"``.
    max_iters : int, optional
        Stop after this many completed iterations (generations; 1 BAS iteration = 3 evals).
    target : float, optional
        Stop as soon as a *feasible* best with ``best_f <= target`` is found.
    seed : int or SeedSequence
        Seed of the optimiser when ``optimizer`` is a name.
    config : mapping, optional
        Config overrides when ``optimizer`` is a name (unknown keys raise).
    progress : bool, optional
        Show a tqdm bar over evaluations; default: only when stderr is a terminal.
    checkpoint : path, optional
        Save the optimiser state (see :meth:`Optimizer.save_state`) every
        ``checkpoint_every`` completed iterations and at the end.
    checkpoint_every : int
        Iterations between checkpoints (>= 1).
    callbacks : iterable of callables
        Each called as ``cb(optimizer)`` after every ``tell``; a truthy return value stops
        the run (reason ``"callback"``).
    constraint : callable, optional
        Cheap ask-time constraint ``(X) -> violation``, see :class:`Optimizer`.
    resume : bool
        If ``checkpoint`` exists, continue from it (it must hold the same optimiser, space
        and config); the final result equals that of an uninterrupted run for a
        deterministic fitness. A checkpoint of a finished run returns at once. Without
        ``resume`` an existing checkpoint is overwritten.
    ref_point : array_like, shape (m,), optional
        Record the hypervolume of the feasible Pareto archive against this point in
        ``result.hypervolume`` (``[n_evals, hv]`` rows, see ``hv_every``, plus the end).
    hv_every : int, optional
        Evaluations between hypervolume records (default ``max(1, budget // 200)``).
    objective_weights : array_like, shape (m,), optional
        Minimise the weighted sum ``F @ w`` of an ``(n, m)`` fitness
        (:func:`pidgym.optimizers.scalarize.weighted_sum`), so any optimizer applies.

    Returns
    -------
    OptimizeResult
        With ``stop_reasons`` among ``"budget"``, ``"max_iters"``, ``"target"``,
        ``"callback"`` and the algorithm's own (e.g. ``"tol_x"``, ``"max_iter"``).
        ``target`` never fires with ``m >= 2`` objectives (there is no single best).
    """
    if not isinstance(space, SearchSpace):
        raise TypeError(f"space must be a SearchSpace, got {type(space).__name__}")
    if isinstance(budget, bool) or not isinstance(budget, int | np.integer) or budget < 1:
        raise ConfigError(f"budget must be a positive int (evaluations), got {budget!r}")
    if max_iters is not None and (not isinstance(max_iters, int | np.integer) or max_iters < 1):
        raise ConfigError(f"max_iters must be a positive int or None, got {max_iters!r}")
    if not isinstance(checkpoint_every, int | np.integer) or checkpoint_every < 1:
        raise ConfigError(f"checkpoint_every must be a positive int, got {checkpoint_every!r}")
    callbacks = tuple(callbacks)
    if objective_weights is not None:
        fitness = weighted_sum(fitness, objective_weights)

    if isinstance(optimizer, Optimizer):
        if config:
            raise ConfigError("pass config only with an optimizer name, not with an object")
        if optimizer.space != space:
            raise ConfigError(f"the optimizer searches {optimizer.space!r}, not {space!r}")
        opt = optimizer
        if constraint is not None:
            opt.constraint = constraint
    elif isinstance(optimizer, str):
        opt = make_optimizer(
            optimizer, space, seed=seed, constraint=constraint, **dict(config or {})
        )
    else:
        raise TypeError(f"optimizer must be a registry name or an Optimizer, got {optimizer!r}")

    ckpt = Path(checkpoint) if checkpoint is not None else None
    if ckpt is not None and resume and ckpt.exists():
        opt = _resume(ckpt, opt, constraint if constraint is not None else opt.constraint)
    if ref_point is not None:
        every = max(1, int(budget) // 200) if hv_every is None else hv_every
        opt.set_reference_point(ref_point, every=every)

    if progress is None:
        progress = bool(getattr(sys.stderr, "isatty", lambda: False)())
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(
            total=int(budget),
            initial=min(opt.n_evals, budget),
            unit="eval",
            desc=opt.name or type(opt).__name__,
            leave=False,
        )

    reasons: list[str] = []
    last_ckpt_iter = opt.n_iters
    try:
        while True:
            reasons = _reasons(opt, budget, max_iters, target)
            if reasons:
                break
            X = opt.ask()
            remaining = int(budget) - opt.n_evals
            if X.shape[0] > remaining:
                X = X[:remaining]
            f, viol = _evaluate(fitness, X, opt.multi_objective)
            before = opt.n_evals
            opt.tell(X, f, viol)
            if bar is not None:
                bar.update(opt.n_evals - before)
                bar.set_postfix(best=f"{opt._best_f:.4g}", refresh=False)
            stop_cb = False
            for cb in callbacks:
                if cb(opt):
                    stop_cb = True
            if ckpt is not None and opt.n_iters - last_ckpt_iter >= checkpoint_every:
                opt.save_state(ckpt)
                last_ckpt_iter = opt.n_iters
            if stop_cb:
                reasons = ["callback"] + _reasons(opt, budget, max_iters, target)
                break
    finally:
        if bar is not None:
            bar.close()
    if ref_point is not None and not opt.pending:
        opt.record_hypervolume()
    if ckpt is not None and not opt.pending:
        opt.save_state(ckpt)
    return replace(opt.result, stop_reasons=tuple(dict.fromkeys(reasons)))


def _reasons(opt: Optimizer, budget: int, max_iters: int | None, target: float | None) -> list[str]:
    out = []
    if opt.n_evals >= budget:
        out.append("budget")
    if max_iters is not None and opt.n_iters >= max_iters:
        out.append("max_iters")
    if target is not None and opt._best_v == 0.0 and opt._best_f <= target:
        out.append("target")
    out.extend(opt.stop())
    return out


def _resume(path: Path, fresh: Optimizer, constraint: ConstraintFn | None) -> Optimizer:
    meta, _ = read_state_file(path)
    if meta.get("optimizer") != fresh.name:
        raise ConfigError(
            f"checkpoint {path} holds optimizer {meta.get('optimizer')!r}, this run uses "
            f"{fresh.name!r}; use another checkpoint path or resume=False"
        )
    if meta.get("seed") != seed_to_json(fresh.seed):
        raise ConfigError(
            f"checkpoint {path} was written with seed {meta.get('seed')!r}, this run uses "
            f"{seed_to_json(fresh.seed)!r}; use another checkpoint path or resume=False"
        )
    saved = load_optimizer(path, constraint=constraint)
    if saved.space != fresh.space:
        raise ConfigError(f"checkpoint {path} was written for {saved.space!r}, not {fresh.space!r}")
    if saved.config != fresh.config:
        raise ConfigError(
            f"checkpoint {path} was written with config {saved.config}, this run uses "
            f"{fresh.config}; use another checkpoint path or resume=False"
        )
    return saved
