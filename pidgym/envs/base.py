"""Shared machinery of the gain-tuning environments: tasks, episode batches, Gymnasium wrappers.

A **task** pairs a plant with its gain search space, its scenario ("context") distribution
and its one episode-cost function. It evaluates a whole population of gain sets in one
batched simulation call. The same :meth:`Task.evaluate` is what optimisers minimise
(through :func:`make_fitness`) and what RL agents are rewarded with (reward = -cost), so
metaheuristics and RL are scored by exactly the same function.

The Gymnasium environments only wrap a task:

* :class:`GainTuningEnv`: one-step episodes. ``reset`` draws a context (seeded from
  ``self.np_random``) and a noise seed, the observation describes the context; ``step(action)``
  maps the action in ``[-1, 1]^dim`` to gains through ``task.space.from_action``, simulates the
  whole episode, returns ``reward = -cost``, ``terminated=True`` and every metric in ``info``.
* :class:`GainTuningVectorEnv`: ``num_envs`` such episodes simulated in one batched call,
  sub-env ``i`` seeded with ``seed + i`` (so it equals ``num_envs`` single envs), autoreset
  mode ``SAME_STEP``: the observations returned by ``step`` are already those of the next
  episode, and ``info["final_obs"]``/``info["final_info"]`` hold the finished ones.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode

from pidgym.errors import ShapeError
from pidgym.optimizers.space import SearchSpace

NOISE_SEED_HIGH = 2**31 - 1
"""Per-episode noise seeds are drawn uniformly from ``[0, NOISE_SEED_HIGH)``."""


@dataclass
class EpisodeBatch:
    """Results of ``n`` simulated episodes.

    Attributes
    ----------
    cost : ndarray, shape (n,)
        The episode cost (finite: diverged runs carry the task's documented penalty).
    diverged : ndarray of bool, shape (n,)
        Whether the simulation of the row diverged (and was stopped early).
    metrics : dict of str -> ndarray
        Every metric, each with leading axis ``n``. NaN means "undefined"; the reason is in
        :attr:`reasons`.
    reasons : list of dict
        Per row, metric key -> why it is undefined (empty dict when all are defined).
    extra : dict
        Task-specific per-row arrays that are not metrics (e.g. time series for plots).
    """

    cost: np.ndarray
    diverged: np.ndarray
    metrics: dict[str, np.ndarray] = field(default_factory=dict)
    reasons: list[dict[str, str]] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.cost = np.asarray(self.cost, dtype=float)
        self.diverged = np.asarray(self.diverged, dtype=bool)
        n = self.cost.shape[0]
        if self.cost.shape != (n,) or self.diverged.shape != (n,):
            raise ShapeError(
                f"cost and diverged must both have shape (n,), got {self.cost.shape} "
                f"and {self.diverged.shape}"
            )
        if not np.all(np.isfinite(self.cost)):
            raise ValueError("episode costs must be finite (diverged rows carry a finite penalty)")
        for key, value in self.metrics.items():
            if np.shape(value)[:1] != (n,):
                raise ShapeError(f"metric {key!r} has shape {np.shape(value)}, expected ({n}, ...)")
        if not self.reasons:
            self.reasons = [{} for _ in range(n)]

    def __len__(self) -> int:
        return int(self.cost.shape[0])

    def info(self, i: int) -> dict[str, Any]:
        """Row ``i`` as a flat info dict: cost, diverged, every metric and the reasons.

        A metric that is undefined (NaN anywhere in it) is ``None``, with its reason under
        ``"<key>_reason"``.
        """
        out: dict[str, Any] = {"cost": float(self.cost[i]), "diverged": bool(self.diverged[i])}
        for key, value in self.metrics.items():
            v = value[i]
            if isinstance(v, np.ndarray):
                # undefined (NaN) metrics become None, as in JSON: NaN != NaN would make
                # identical episodes look different to equality checks
                out[key] = None if v.dtype.kind == "f" and not np.all(np.isfinite(v)) else v.copy()
            else:
                v = v.item() if hasattr(v, "item") else v
                out[key] = None if isinstance(v, float) and not np.isfinite(v) else v
        for key, reason in self.reasons[i].items():
            out[f"{key}_reason"] = reason
        return out

    def select(self, index: Sequence[int] | np.ndarray) -> EpisodeBatch:
        """A new batch with the given rows."""
        idx = np.asarray(index, dtype=int)
        extra = {
            k: (v[idx] if isinstance(v, np.ndarray) and v.shape[:1] == self.cost.shape else v)
            for k, v in self.extra.items()
        }
        return EpisodeBatch(
            cost=self.cost[idx],
            diverged=self.diverged[idx],
            metrics={k: v[idx] for k, v in self.metrics.items()},
            reasons=[self.reasons[i] for i in idx],
            extra=extra,
        )


@runtime_checkable
class Task(Protocol):
    """What an environment, an optimiser's fitness and an RL evaluator need from a plant."""

    space: SearchSpace
    observation_space: gym.spaces.Box

    def draw_context(
        self, rng: np.random.Generator, options: Mapping[str, Any] | None = None
    ) -> Any:
        """Draw one episode's scenario ("context")."""
        ...

    def observe(self, context: Any) -> np.ndarray:
        """float32 observation describing ``context`` (inside ``observation_space``)."""
        ...

    def default_context(self) -> Any:
        """The fixed context used for tuning (no randomisation)."""
        ...

    def evaluate(
        self, gains: np.ndarray, contexts: Sequence[Any], noise_seeds: Sequence[int] | np.ndarray
    ) -> EpisodeBatch:
        """Simulate ``gains`` ``(n, dim)`` (physical units) in one batched call."""
        ...


def make_fitness(
    task: Task, context: Any | None = None, noise_seed: int = 0
) -> Callable[[np.ndarray], np.ndarray]:
    """Batched fitness ``f(X (n, dim)) -> cost (n,)`` with one fixed context and noise seed.

    Every candidate sees the same scenario and the same noise sample path, so differences in
    cost come from the gains alone (common random numbers).
    """
    ctx = task.default_context() if context is None else context

    def fitness(x: np.ndarray) -> np.ndarray:
        arr = task.space.check(x, "gains")
        arr = np.atleast_2d(arr)
        n = arr.shape[0]
        return task.evaluate(arr, [ctx] * n, np.full(n, int(noise_seed))).cost

    return fitness


def _check_action(space: SearchSpace, action: Any, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(action, dtype=float)
    if arr.shape != shape:
        raise ShapeError(f"action has shape {arr.shape}, expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(
            "action contains NaN or inf; actions must be finite values in [-1, 1] "
            f"(mapped to gains {space.names})"
        )
    return arr


class GainTuningEnv(gym.Env[np.ndarray, np.ndarray]):
    """One-step gain-tuning episode over a :class:`Task` (see the module docstring).

    Actions outside ``[-1, 1]`` are clipped to the box (documented, not an error); NaN/inf
    actions raise ``ValueError``.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, task: Task) -> None:
        self.task = task
        dim = task.space.dim
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(dim,), dtype=np.float32)
        self.observation_space = task.observation_space
        self._context: Any = None
        self._noise_seed: int = 0
        self._obs: np.ndarray | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._context = self.task.draw_context(self.np_random, options)
        self._noise_seed = int(self.np_random.integers(0, NOISE_SEED_HIGH))
        self._obs = self.task.observe(self._context)
        return self._obs.copy(), {"noise_seed": self._noise_seed}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        a = _check_action(self.task.space, action, self.action_space.shape)
        gains = self.task.space.from_action(a)[None, :]
        batch = self.task.evaluate(gains, [self._context], np.array([self._noise_seed]))
        info = batch.info(0)
        info["gains"] = gains[0].copy()
        info["noise_seed"] = self._noise_seed
        return self._obs.copy(), float(-batch.cost[0]), True, False, info


class GainTuningVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` one-step episodes simulated in one batched call (see module docstring)."""

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, task: Task, num_envs: int) -> None:
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.task = task
        self.num_envs = int(num_envs)
        dim = task.space.dim
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, shape=(dim,), dtype=np.float32)
        self.single_observation_space = task.observation_space
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self.observation_space = gym.vector.utils.batch_space(
            self.single_observation_space, self.num_envs
        )
        self._rngs = [seeding.np_random(None)[0] for _ in range(self.num_envs)]
        self._contexts: list[Any] = [None] * self.num_envs
        self._noise_seeds = np.zeros(self.num_envs, dtype=np.int64)
        self._obs: np.ndarray | None = None

    def _reset_one(self, i: int, options: Mapping[str, Any] | None) -> None:
        self._contexts[i] = self.task.draw_context(self._rngs[i], options)
        self._noise_seeds[i] = int(self._rngs[i].integers(0, NOISE_SEED_HIGH))

    def _observe_all(self) -> np.ndarray:
        return np.stack([self.task.observe(c) for c in self._contexts]).astype(np.float32)

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            seeds = (
                [int(seed) + i for i in range(self.num_envs)]
                if isinstance(seed, int | np.integer)
                else list(seed)
            )
            if len(seeds) != self.num_envs:
                raise ValueError(f"got {len(seeds)} seeds for {self.num_envs} environments")
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
        for i in range(self.num_envs):
            self._reset_one(i, options)
        self._obs = self._observe_all()
        return self._obs.copy(), {"noise_seed": self._noise_seeds.copy()}

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        a = _check_action(self.task.space, actions, (self.num_envs, self.task.space.dim))
        gains = self.task.space.from_action(a)
        batch = self.task.evaluate(gains, list(self._contexts), self._noise_seeds.copy())
        final_obs = self._obs.copy()
        final_info = _stack_infos([batch.info(i) for i in range(self.num_envs)], self.num_envs)
        final_info["gains"] = gains.copy()
        final_info["_gains"] = np.ones(self.num_envs, dtype=bool)
        final_info["noise_seed"] = self._noise_seeds.copy()
        final_info["_noise_seed"] = np.ones(self.num_envs, dtype=bool)
        for i in range(self.num_envs):  # SAME_STEP autoreset: every episode ended
            self._reset_one(i, None)
        self._obs = self._observe_all()
        infos: dict[str, Any] = {
            "final_obs": final_obs,
            "_final_obs": np.ones(self.num_envs, dtype=bool),
            "final_info": final_info,
            "_final_info": np.ones(self.num_envs, dtype=bool),
        }
        rewards = -batch.cost.astype(np.float64)
        terminations = np.ones(self.num_envs, dtype=bool)
        truncations = np.zeros(self.num_envs, dtype=bool)
        return self._obs.copy(), rewards, terminations, truncations, infos


def _stack_infos(rows: list[dict[str, Any]], n: int) -> dict[str, Any]:
    """Stack per-row info dicts into Gymnasium's vector-info layout (arrays plus ``_key`` masks)."""
    keys: list[str] = []
    for row in rows:
        for k in row:
            if k not in keys:
                keys.append(k)
    out: dict[str, Any] = {}
    for k in keys:
        present = np.array([k in row for row in rows], dtype=bool)
        values = [row.get(k) for row in rows]
        if all(isinstance(v, str) or v is None for v in values):
            arr: np.ndarray = np.array(values, dtype=object)
        else:
            try:
                filled = [v if v is not None else np.nan for v in values]
                arr = np.asarray(filled)
                if arr.dtype == object:
                    raise ValueError
            except ValueError:
                arr = np.empty(n, dtype=object)
                for i, v in enumerate(values):
                    arr[i] = v
        out[k] = arr
        out[f"_{k}"] = present
    return out
