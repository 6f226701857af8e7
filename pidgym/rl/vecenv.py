"""An SB3 ``VecEnv`` over pidgym's native batched vector envs (one-step and scheduling).

:class:`BatchedGainVecEnv` turns a :class:`pidgym.envs.gain_env.GainTuningVectorEnv` or a
:class:`pidgym.envs.schedule_env.ScheduleVectorEnv` (what ``gym.make_vec(env_id,
num_envs=N, vectorization_mode="vector_entry_point")`` returns) into a stable-baselines3
:class:`~stable_baselines3.common.vec_env.VecEnv`, so SB3 collects ``N`` episodes per batched
simulation call instead of ``N`` separate ones.

Conventions for the one-step envs (one step = one whole closed-loop episode):

* every step ends every episode: ``dones`` is all ``True``, ``infos[i]["terminal_observation"]``
  holds the observation the gains were chosen for, the returned observations are already
  those of the next episodes (Gymnasium's SAME_STEP autoreset, which is SB3's convention);
* ``seed(s)`` makes the next ``reset`` seed sub-env ``i`` with ``s + i`` (as SB3 and the
  native env do), so row ``i`` equals a single env reset with ``seed = s + i`` and stepped
  with the same actions;
* the training reward is a documented, monotone transform of the episode's score
  (:func:`pidgym.problems.score`, minus the env's reward; the episode cost unless the problem
  minimises a metric) (:data:`REWARDS`); ``infos[i]["cost"]`` and
  ``infos[i]["episode"]["r"] = -cost`` always hold that untransformed score, so logs stay in
  its units;
* :attr:`BatchedGainVecEnv.n_episodes` counts every simulated episode (the budget unit) and
  :attr:`BatchedGainVecEnv.trace` records ``(episodes so far, best cost so far, batch mean
  cost)`` after every step, with the best gains seen in :attr:`BatchedGainVecEnv.best_gains`.

Scheduling envs (``K`` = :attr:`BatchedGainVecEnv.steps_per_episode` segments per episode,
all rows end together): the same adapter, with

* the transform ``f`` of :data:`REWARDS` applied to the running episode cost ``J_k`` (the
  native env's rewards telescope, ``J_k = −Σ_{j≤k} r_j``): the training reward is
  ``f(J_0)`` at the first step and ``f(J_k) − f(J_{k−1})`` after it, so an episode's rewards
  sum to ``f(episode cost)`` — with ``neg_cost`` they are the env's own rewards;
* ``dones`` true only at the last segment (then ``terminal_observation``, ``cost``,
  ``episode`` as above, with ``"l": K``); the next episodes start in the same step from the
  native env's continuing sub-env streams (fresh task draws and noise seeds);
* :attr:`BatchedGainVecEnv.n_episodes` counts completed episodes, and
  :attr:`BatchedGainVecEnv.best_gains` is the best episode's gain schedule ``(K, dim)``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from pidgym.envs.gain_env import GainTuningVectorEnv
from pidgym.envs.schedule_env import ScheduleVectorEnv
from pidgym.errors import ConfigError

REWARDS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "neg_cost": lambda c: -c,
    "neg_log_cost": lambda c: -np.log(c + 1e-12),
}
"""Training-reward transforms of the episode cost ``c >= 0``.

``neg_cost`` is the env's own reward. ``neg_log_cost`` (the default for training) is
``-log(c + 1e-12)``: the same ordering of gain sets, but a diverged run's penalty (one to
two times the problem's ``divergence_penalty``, orders of magnitude above the cost of working
gains) no longer dominates the value function's regression targets and the policy
gradient. Evaluation always uses the untransformed cost.
"""


class BatchedGainVecEnv(VecEnv):
    """SB3 ``VecEnv`` adapter over one native :class:`GainTuningVectorEnv` (module docstring).

    Parameters
    ----------
    venv : GainTuningVectorEnv or ScheduleVectorEnv
        The native batched env (its ``num_envs`` becomes this adapter's).
    reward : {"neg_cost", "neg_log_cost"}
        Training reward transform (:data:`REWARDS`).
    """

    def __init__(
        self, venv: GainTuningVectorEnv | ScheduleVectorEnv, reward: str = "neg_log_cost"
    ) -> None:
        base = getattr(venv, "unwrapped", venv)
        if not isinstance(base, GainTuningVectorEnv | ScheduleVectorEnv):
            raise ConfigError(
                f"expected a pidgym GainTuningVectorEnv or ScheduleVectorEnv (gym.make_vec(..., "
                f"vectorization_mode='vector_entry_point')), got {type(venv).__name__}"
            )
        if reward not in REWARDS:
            raise ConfigError(f"unknown reward {reward!r}; valid: {sorted(REWARDS)}")
        self.venv = base
        self.reward_name = reward
        self._reward = REWARDS[reward]
        self.render_mode = None
        super().__init__(base.num_envs, base.single_observation_space, base.single_action_space)
        self._actions: np.ndarray | None = None
        self.n_episodes = 0
        self.best_cost = np.inf
        self.best_gains: np.ndarray | None = None
        self.trace: list[tuple[int, float, float]] = []
        self._t0 = time.perf_counter()
        self.multi_step = isinstance(base, ScheduleVectorEnv)
        self.steps_per_episode = int(base.n_segments) if self.multi_step else 1
        """Env steps per episode (``K`` segments of a scheduling env, 1 otherwise)."""
        self._cost = np.zeros(self.num_envs)  # running episode cost J_k (scheduling envs)
        self._steps: list[np.ndarray] = []  # gains of the segments so far, (num_envs, dim) each

    @property
    def problem(self) -> Any:
        """The :class:`~pidgym.problems.Problem` being simulated."""
        return self.venv.problem

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        seeds = self._seeds
        seed: Sequence[int | None] | None = None if all(s is None for s in seeds) else seeds
        if seed is not None and any(s is None for s in seeds):
            raise ConfigError("either all or none of the sub-env seeds must be set")
        options = self._options[0] if self._options and self._options[0] else None
        obs, info = self.venv.reset(seed=list(seed) if seed is not None else None, options=options)
        noise = info.get("noise_seed")
        self.reset_infos = [
            {"noise_seed": int(noise[i])} if noise is not None else {} for i in range(self.num_envs)
        ]
        self._reset_seeds()
        self._reset_options()
        self._cost = np.zeros(self.num_envs)
        self._steps = []
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        actions = self._actions.reshape(self.num_envs, -1)
        self._actions = None
        if self.multi_step:
            return self._step_schedule(actions)
        obs, r, term, trunc, info = self.venv.step(actions)
        final = info["final_info"]
        cost = -np.asarray(r, dtype=float)  # the env rewards -score (pidgym.problems.score)
        rewards = self._reward(cost).astype(np.float32)
        gains = np.asarray(final["gains"], dtype=float)
        infos = self._episode_end(info, cost, gains, trunc & ~term)
        return obs, rewards, np.logical_or(term, trunc), infos

    def _step_schedule(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """One segment of every episode (module docstring: scheduling envs)."""
        first = not self._steps
        self._steps.append(self.problem.space.from_action(np.clip(actions, -1.0, 1.0)))
        obs, r, term, trunc, info = self.venv.step(actions)
        cost = self._cost - np.asarray(r, dtype=float)
        f_now = self._reward(cost)
        rewards = f_now if first else f_now - self._reward(self._cost)
        self._cost = cost
        dones = np.logical_or(term, trunc)
        if not dones.all():
            if dones.any():  # pragma: no cover - every row has the same segments
                raise RuntimeError("scheduling episodes of one batch must end together")
            return obs, rewards.astype(np.float32), dones, [{} for _ in range(self.num_envs)]
        final = info["final_info"]
        cost = np.asarray(final["episode_cost"], dtype=float)
        schedule = np.stack(self._steps, axis=1)  # (num_envs, K, dim)
        infos = self._episode_end(info, cost, schedule, trunc & ~term)
        self._cost = np.zeros(self.num_envs)
        self._steps = []
        return obs, rewards.astype(np.float32), dones, infos

    def _episode_end(
        self, info: dict[str, Any], cost: np.ndarray, gains: np.ndarray, truncated: np.ndarray
    ) -> list[dict[str, Any]]:
        """Budget count, best-so-far bookkeeping and SB3's per-row end-of-episode infos."""
        final = info["final_info"]
        self.n_episodes += self.num_envs
        i_best = int(np.argmin(cost))
        if cost[i_best] < self.best_cost:
            self.best_cost = float(cost[i_best])
            self.best_gains = np.asarray(gains[i_best], dtype=float).copy()
        self.trace.append((self.n_episodes, self.best_cost, float(np.mean(cost))))
        elapsed = time.perf_counter() - self._t0
        final_obs = info["final_obs"]
        infos: list[dict[str, Any]] = []
        for i in range(self.num_envs):
            infos.append(
                {
                    "cost": float(cost[i]),
                    "diverged": bool(final["diverged"][i]),
                    "gains": np.asarray(gains[i], dtype=float).copy(),
                    "noise_seed": int(final["noise_seed"][i]),
                    "terminal_observation": final_obs[i].copy(),
                    "TimeLimit.truncated": bool(truncated[i]),
                    "episode": {
                        "r": float(-cost[i]),
                        "l": self.steps_per_episode,
                        "t": round(elapsed, 6),
                    },
                }
            )
        return infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.venv, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        method = getattr(self.venv, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: Any = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)


def make_vec_env(
    env_id: str,
    n_envs: int,
    env_kwargs: Mapping[str, Any] | None = None,
    reward: str = "neg_log_cost",
) -> BatchedGainVecEnv:
    """Build the native batched env of ``env_id`` (one-step or scheduling) and wrap it for SB3.

    ``env_kwargs`` go to the env's constructor (e.g. ``randomize=True``, ``waypoints=…``,
    ``pick_place=True``).
    """
    import pidgym  # noqa: F401  registers the environments

    if int(n_envs) < 1:
        raise ConfigError(f"n_envs must be >= 1, got {n_envs}")
    venv = gym.make_vec(
        env_id,
        num_envs=int(n_envs),
        vectorization_mode="vector_entry_point",
        **dict(env_kwargs or {}),
    )
    return BatchedGainVecEnv(venv, reward=reward)
