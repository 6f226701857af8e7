"""The Gymnasium environments of every problem: one-step gain-tuning episodes, native vector env.

The environments only wrap a :class:`~pidgym.problems.base.Problem` (by registry name or
instance; keyword arguments are the problem's typed options, so ``gym.make("DeltaPID-v0",
randomize="false")`` is an error naming the option, not a randomised env). The reward is
``-score(batch, problem)`` (:func:`pidgym.problems.score`), the number the optimisers
minimise, so metaheuristics and RL are scored by exactly the same function.

* :class:`GainTuningEnv`: one-step episodes. ``reset`` draws a context (seeded from
  ``self.np_random``) and a noise seed, the observation describes the context; ``step(action)``
  maps the action in ``[-1, 1]^dim`` to gains through ``problem.space.from_action``, simulates
  the whole episode, returns ``reward = -score``, ``terminated=True`` and every metric in
  ``info``. Actions must be real numbers (bool, str and complex actions are rejected).
* :class:`GainTuningVectorEnv`: ``num_envs`` such episodes simulated in one batched call,
  sub-env ``i`` seeded with ``seed + i`` (so it equals ``num_envs`` single envs), autoreset
  mode ``SAME_STEP``: the observations returned by ``step`` are already those of the next
  episode, and ``info["final_obs"]``/``info["final_info"]`` hold the finished ones.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode

from pidgym.errors import ConfigError, ShapeError
from pidgym.optimizers.space import SearchSpace
from pidgym.problems import Problem, make_problem, score
from pidgym.problems.heldout import NOISE_SEED_HIGH


def build_problem(problem: str | Problem, options: Mapping[str, Any]) -> Problem:
    """The env's problem: a registered name with typed options, or a built instance."""
    return make_problem(problem, **dict(options))


def sub_env_rngs(seed: int | Sequence[int | None], num_envs: int) -> list[np.random.Generator]:
    """Generators of ``num_envs`` sub-envs: seed ``seed + i`` for an int, else one seed each
    (as ``num_envs`` single envs reset with those seeds would have)."""
    seeds = (
        [int(seed) + i for i in range(num_envs)]
        if isinstance(seed, int | np.integer)
        else list(seed)
    )
    if len(seeds) != num_envs:
        raise ValueError(f"got {len(seeds)} seeds for {num_envs} environments")
    return [seeding.np_random(s)[0] for s in seeds]


def _check_action(space: SearchSpace, action: Any, shape: tuple[int, ...]) -> np.ndarray:
    raw = np.asarray(action)
    if raw.dtype.kind not in "fiu":
        raise ShapeError(
            f"action must be an array of real numbers in [-1, 1], got dtype {raw.dtype} "
            f"(mapped to gains {space.names})"
        )
    arr = raw.astype(float)
    if arr.shape != shape:
        raise ShapeError(f"action has shape {arr.shape}, expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(
            "action contains NaN or inf; actions must be finite values in [-1, 1] "
            f"(mapped to gains {space.names})"
        )
    return arr


class GainTuningEnv(gym.Env[np.ndarray, np.ndarray]):
    """One-step gain-tuning episode over a :class:`Problem` (see the module docstring).

    Parameters
    ----------
    problem : str or Problem
        Registry name (``"delta"``, ``"exo"``, ...) or a built problem.
    render_mode : None
        No render modes.
    **options
        The problem's typed options.

    Actions outside ``[-1, 1]`` are clipped to the box (documented, not an error); NaN/inf
    actions raise ``ValueError``.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self, problem: str | Problem, render_mode: str | None = None, **options: Any
    ) -> None:
        if render_mode is not None:
            raise ConfigError(f"pidgym envs have no render modes, got render_mode={render_mode!r}")
        task = build_problem(problem, options)
        self.problem = task
        dim = self.problem.space.dim
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(dim,), dtype=np.float32)
        self.observation_space = self.problem.observation_space
        self._context: Any = None
        self._noise_seed: int = 0
        self._obs: np.ndarray | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._context = self.problem.draw_context(self.np_random, options)
        self._noise_seed = int(self.np_random.integers(0, NOISE_SEED_HIGH))
        self._obs = self.problem.observe(self._context)
        return self._obs.copy(), {"noise_seed": self._noise_seed}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        a = _check_action(self.problem.space, action, self.action_space.shape)
        gains = self.problem.space.from_action(a)[None, :]
        batch = self.problem.evaluate(gains, [self._context], np.array([self._noise_seed]))
        reward = float(-score(batch, self.problem)[0])
        info = batch.info(0)
        info["gains"] = gains[0].copy()
        info["noise_seed"] = self._noise_seed
        return self._obs.copy(), reward, True, False, info


def init_vector_env(
    env: gym.vector.VectorEnv,
    num_envs: Any,
    render_mode: str | None,
    dim: int,
    single_observation_space: gym.Space,
) -> None:
    """Check the vector-env arguments and set ``num_envs``, the single and batched action
    (``Box(-1, 1)^dim``) and observation spaces and unseeded sub-env generators of ``env``:
    the set-up the one-step and the scheduling vector envs share."""
    if render_mode is not None:
        raise ConfigError(f"pidgym envs have no render modes, got render_mode={render_mode!r}")
    if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer):
        raise ConfigError(f"num_envs must be a positive integer, got {num_envs!r}")
    if int(num_envs) < 1:
        raise ConfigError(f"num_envs must be >= 1, got {num_envs}")
    env.num_envs = int(num_envs)
    env.single_action_space = gym.spaces.Box(-1.0, 1.0, shape=(dim,), dtype=np.float32)
    env.single_observation_space = single_observation_space
    env.action_space = gym.vector.utils.batch_space(env.single_action_space, env.num_envs)
    env.observation_space = gym.vector.utils.batch_space(single_observation_space, env.num_envs)
    env._rngs = [seeding.np_random(None)[0] for _ in range(env.num_envs)]


class GainTuningVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` one-step episodes simulated in one batched call (see module docstring)."""

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        *,
        problem: str | Problem,
        render_mode: str | None = None,
        **options: Any,
    ) -> None:
        options.pop("max_episode_steps", None)  # gymnasium passes the spec's; episodes are 1 step
        self.problem = build_problem(problem, options)
        init_vector_env(
            self, num_envs, render_mode, self.problem.space.dim, self.problem.observation_space
        )
        self._contexts: list[Any] = [None] * self.num_envs
        self._noise_seeds = np.zeros(self.num_envs, dtype=np.int64)
        self._obs: np.ndarray | None = None

    def _reset_one(self, i: int, options: Mapping[str, Any] | None) -> None:
        self._contexts[i] = self.problem.draw_context(self._rngs[i], options)
        self._noise_seeds[i] = int(self._rngs[i].integers(0, NOISE_SEED_HIGH))

    def _observe_all(self) -> np.ndarray:
        return np.stack([self.problem.observe(c) for c in self._contexts]).astype(np.float32)

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self._rngs = sub_env_rngs(seed, self.num_envs)
        for i in range(self.num_envs):
            self._reset_one(i, options)
        self._obs = self._observe_all()
        return self._obs.copy(), {"noise_seed": self._noise_seeds.copy()}

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        a = _check_action(self.problem.space, actions, (self.num_envs, self.problem.space.dim))
        gains = self.problem.space.from_action(a)
        batch = self.problem.evaluate(gains, list(self._contexts), self._noise_seeds.copy())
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
        rewards = -score(batch, self.problem)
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
