"""Multi-step gain-scheduling envs over any problem that supports segments.

An episode is the problem's trajectory split into segments (:mod:`pidgym.envs.segmenter`;
the Delta robot: one per waypoint move, the exoskeleton: fixed periods). At each segment
boundary the agent observes the task state and sets the gains of the next segment: the
action is the one-step env's ``Box(-1, 1)^dim`` mapped by the same ``SearchSpace``
(``problem.space.from_action``). The compiled simulator advances one segment per step with
its whole state carried (plant, controller integrators and filters, the episode's noise).

Reward: ``r_k = −(J_{0..k} − J_{0..k−1})`` with ``J_{0..k}`` the episode cost of the
trajectory simulated so far (``J_{0..−1} = 0``), so the rewards of an episode sum to
−(its episode cost), up to rounding — the problem's score (:func:`pidgym.problems.score`;
scheduling requires ``objective="cost"``); the last step has ``terminated=True`` and
``info["episode_cost"]`` (exactly the one-step env's cost when the gains are the same in
every segment, for the same options and seed). A diverged run stops; its remaining steps
give reward 0 and the observation's diverged flag is set.

``reset(seed)`` draws the problem's context and noise seed exactly as the one-step env does
(:class:`pidgym.envs.gain_env.GainTuningEnv`), then the segmenter's extra task draws.
:class:`ScheduleVectorEnv` runs ``num_envs`` episodes in one batched call per segment
(sub-env ``i`` seeded ``seed + i``; autoreset ``SAME_STEP``, all sub-envs have the same
number of segments so they end together). Env ids: docs/scheduling.md.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

from pidgym.envs.gain_env import (
    _check_action,
    _stack_infos,
    build_problem,
    init_vector_env,
    sub_env_rngs,
)
from pidgym.envs.registration import SEGMENTER_CLASSES
from pidgym.envs.segmenter import Segmenter
from pidgym.errors import ConfigError
from pidgym.problems import Problem
from pidgym.problems.heldout import NOISE_SEED_HIGH

SEGMENTERS = SEGMENTER_CLASSES
"""Problem family -> ``"module:Segmenter class"``
(:func:`pidgym.envs.registration.register_segmenter`)."""


def segmenter_class(family: str) -> type[Segmenter]:
    """The :class:`Segmenter` subclass of a problem family."""
    target = SEGMENTERS.get(family)
    if target is None:
        raise ConfigError(
            f"problems of family {family!r} do not support segments; families with a "
            f"segmenter: {sorted(SEGMENTERS)}"
        )
    mod, cls = target.split(":")
    return getattr(importlib.import_module(mod), cls)


def split_options(problem: str | Problem, options: dict[str, Any]) -> tuple[Problem, Segmenter]:
    """Build ``(problem, segmenter)``: the segmenter's own options (its ``OPTIONS``) go to
    it, the others to the problem."""
    from pidgym.problems.registry import problem_info

    family = problem.family if isinstance(problem, Problem) else problem_info(problem).family
    cls = segmenter_class(family)
    mine = set(cls.OPTIONS.options)
    task = build_problem(problem, {k: v for k, v in options.items() if k not in mine})
    if task.objective != "cost":
        raise ConfigError(
            f"scheduling envs reward the episode cost segment by segment, but this problem "
            f"minimises {task.objective!r}; use objective='cost'"
        )
    return task, cls(task, **{k: v for k, v in options.items() if k in mine})


class ScheduleEnv(gym.Env[np.ndarray, np.ndarray]):
    """Multi-step gain-scheduling episode over a problem (module docstring).

    Parameters
    ----------
    problem : str or Problem
        Registry name or a built problem whose family has a segmenter.
    render_mode : None
        No render modes.
    **options
        The problem's typed options plus the segmenter's (e.g. ``segment``, ``pick_place``).
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self, problem: str | Problem, render_mode: str | None = None, **options: Any
    ) -> None:
        if render_mode is not None:
            raise ConfigError(f"pidgym envs have no render modes, got render_mode={render_mode!r}")
        self.problem, self.segmenter = split_options(problem, options)
        dim = self.problem.space.dim
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(dim,), dtype=np.float32)
        self.observation_space = self.segmenter.observation_space
        self._episodes: Any = None
        self._context: Any = None
        self._noise_seed = 0
        self._cost = 0.0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._context = self.problem.draw_context(self.np_random, options)
        self._noise_seed = int(self.np_random.integers(0, NOISE_SEED_HIGH))
        task = self.segmenter.draw_task(self.np_random, self._context)
        self._episodes = self.segmenter.start([self._context], np.array([self._noise_seed]), [task])
        self._cost = 0.0
        obs = self._episodes.observe()[0]
        return obs, {"noise_seed": self._noise_seed, "n_segments": self._episodes.n_segments}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        ep = self._episodes
        if ep is None or ep.done:
            raise RuntimeError("call reset() before step()")
        a = _check_action(self.problem.space, action, self.action_space.shape)
        gains = self.problem.space.from_action(a)[None, :]
        k = ep.segment
        ep.advance(gains)
        cost = float(ep.cost_so_far()[0])
        reward = -(cost - self._cost)
        self._cost = cost
        info: dict[str, Any] = {"segment": k, "cost_so_far": cost, "gains": gains[0].copy()}
        info["noise_seed"] = self._noise_seed
        terminated = ep.done
        if terminated:
            info.update(ep.final_info(0))
        return ep.observe()[0], float(reward), bool(terminated), False, info


class ScheduleVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` scheduling episodes, one batched simulator call per segment."""

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        *,
        problem: str | Problem,
        render_mode: str | None = None,
        **options: Any,
    ) -> None:
        options.pop("max_episode_steps", None)
        self.problem, self.segmenter = split_options(problem, options)
        init_vector_env(
            self, num_envs, render_mode, self.problem.space.dim, self.segmenter.observation_space
        )
        self._episodes: Any = None
        self._noise_seeds = np.zeros(self.num_envs, dtype=np.int64)
        self._cost = np.zeros(self.num_envs)

    @property
    def n_segments(self) -> int:
        """Segments (= steps) of every episode of this env (all rows have the same number;
        starts an episode batch first if none was started)."""
        if self._episodes is None:
            self._start(None)
        return int(self._episodes.n_segments)

    def scheduling_variable(self) -> np.ndarray:
        """The known task variable of the next segment of every row ``(num_envs,)``
        (:meth:`pidgym.envs.segmenter.SegmentedEpisodes.scheduling_variable`)."""
        if self._episodes is None:
            raise RuntimeError("call reset() before scheduling_variable()")
        return self._episodes.scheduling_variable()

    def boundary_times(self) -> np.ndarray | None:
        """Segment boundaries ``(n_segments + 1,)`` s of the current episodes, or ``None``."""
        if self._episodes is None:
            self._start(None)
        return self._episodes.boundary_times()

    def _start(self, options: dict[str, Any] | None) -> np.ndarray:
        contexts, tasks = [], []
        for i, rng in enumerate(self._rngs):
            ctx = self.problem.draw_context(rng, options)
            self._noise_seeds[i] = int(rng.integers(0, NOISE_SEED_HIGH))
            contexts.append(ctx)
            tasks.append(self.segmenter.draw_task(rng, ctx))
        self._episodes = self.segmenter.start(contexts, self._noise_seeds.copy(), tasks)
        self._cost = np.zeros(self.num_envs)
        return self._episodes.observe()

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self._rngs = sub_env_rngs(seed, self.num_envs)
        obs = self._start(options)
        return obs, {"noise_seed": self._noise_seeds.copy()}

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        ep = self._episodes
        if ep is None:
            raise RuntimeError("call reset() before step()")
        a = _check_action(self.problem.space, actions, (self.num_envs, self.problem.space.dim))
        gains = self.problem.space.from_action(a)
        ep.advance(gains)
        cost = np.asarray(ep.cost_so_far(), dtype=np.float64)
        rewards = -(cost - self._cost)
        self._cost = cost
        n = self.num_envs
        obs = ep.observe()
        infos: dict[str, Any] = {}
        done = ep.done
        if done:
            rows = [ep.final_info(i) for i in range(n)]
            for i in range(n):
                rows[i]["gains"] = gains[i].copy()
                rows[i]["noise_seed"] = int(self._noise_seeds[i])
            infos = {
                "final_obs": obs,
                "_final_obs": np.ones(n, dtype=bool),
                "final_info": _stack_infos(rows, n),
                "_final_info": np.ones(n, dtype=bool),
            }
            obs = self._start(None)
        terminations = np.full(n, done, dtype=bool)
        return obs.copy(), rewards, terminations, np.zeros(n, dtype=bool), infos
